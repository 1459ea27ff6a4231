"""A batch runs in chunks (``app.chunking``, ``worker.chunks``): several scenarios per RQ job, each stored as
it finishes, none finished twice when the worker is killed mid-chunk, and a chunk out of its budget fails
only the scenarios it had not finished, saying why."""

from __future__ import annotations

import os
import signal

import pytest
from fastapi.testclient import TestClient
from redis import Redis

from app import chunking
from app.main import create_app
from service.config import Settings
from service.storage import NewTask

from .utils import FAST, Workers, horses, short_scenario, wait_until


def _task(i: int, estimate_s: float) -> NewTask:
    return NewTask("scenario", f"{i:032x}", "{}", "raildyn-batch", 60, estimate_s=estimate_s)


def test_chunks_are_sized_from_the_estimates_and_their_time_out_from_the_sum(monkeypatch):
    monkeypatch.setattr(chunking, "MIN_CHUNKS", 1)
    s = Settings(chunk_target_s=10.0, chunk_max_scenarios=3, job_timeout_factor=2.0, job_timeout_margin_s=10.0)
    # run estimates (beyond each single job's 5 s allowance): 4 + 4 | 4 + 1 + 1 | 20 | 1 (the cap of 3)
    tasks = [_task(i, 5.0 + run) for i, run in enumerate([4, 4, 4, 1, 1, 20, 1])]
    tasks.insert(2, tasks[0])  # a scenario listed twice is one record, in its first place
    out = chunking.assign(tasks, s)
    groups: dict[str, list[int]] = {}
    for i, t in enumerate(out):
        if i != 2:
            groups.setdefault(t.job_id, []).append(int(t.id, 16))
    assert list(groups.values()) == [[0, 1], [2, 3, 4], [5], [6]]
    assert all(j.startswith(chunking.CHUNK_PREFIX) for j in groups)
    assert out[0].timeout_s == 2 * (9 + 9) + 10  # from the sum of the members' estimates
    assert out[6].timeout_s == 2 * 25 + 10 and out[2].job_id == ""
    created = [True] * len(out)
    created[3] = False  # already stored: stays out of its chunk's job
    jobs = chunking.chunk_jobs(out, created)
    assert sorted(len(ids) for _, _, ids in jobs.values()) == [1, 1, 2, 2]
    assert chunking.assign(tasks, s.model_copy(update={"chunk_target_s": 0})) == tasks  # off: one job each


def test_a_small_batch_is_cut_into_enough_chunks_for_every_worker():
    s = Settings(chunk_target_s=5.0)
    out = chunking.assign([_task(i, 5.1) for i in range(64)], s)  # 6.4 s of runs: one chunk by the target
    sizes: dict[str, int] = {}
    for t in out:
        sizes[t.job_id] = sizes.get(t.job_id, 0) + 1
    assert len(sizes) >= chunking.MIN_CHUNKS and max(sizes.values()) <= 64 // chunking.MIN_CHUNKS


def _records(redis: Redis, ids: list[str]) -> list[dict]:
    return [{k.decode(): v.decode() for k, v in redis.hgetall(f"raildyn:scenario:{i}").items()} for i in ids]


def _batch(client: TestClient, scenarios: list[dict]) -> list[str]:
    r = client.post("/batches", json={"scenarios": scenarios})
    assert r.status_code == 202, r.text
    return r.json()["scenario_ids"]


def _rq_jobs(redis: Redis) -> list[bytes]:
    return [k for k in redis.scan_iter("rq:job:*") if k.count(b":") == 2]


@pytest.mark.slow  # a worker, a SIGKILL and the sweep noticing it: about 15 s
def test_a_worker_killed_mid_chunk_finishes_every_scenario_once(redis: Redis, redis_url: str, tmp_path, monkeypatch):
    monkeypatch.setattr(chunking, "MIN_CHUNKS", 1)  # the API in this process: one chunk of all
    settings = Settings(redis_url=redis_url, blob_url=str(tmp_path / "blobs"), chunk_target_s=1000.0,
                        **{**FAST, "orphan_grace_s": 0.0})
    # non-linear runs of a fraction of a second each, twelve in one chunk
    scenarios = [{**short_scenario(speed_kmh=100 + i), "duration_s": 60, "models": ["nonlinear"]} for i in range(12)]
    workers = Workers(settings)
    with TestClient(create_app(settings)) as client:
        ids = _batch(client, scenarios)
        first = _records(redis, ids)
        assert len({r["job_id"] for r in first}) == 1 and first[0]["job_id"].startswith("chunk-")
        assert len(_rq_jobs(redis)) == 1  # one RQ job for the twelve
        try:
            (w,) = workers.start(1)
            # each is stored as it finishes (group commits): some are finished while the chunk still runs
            wait_until(lambda: 2 <= sum(r["status"] == "finished" for r in _records(redis, ids)) < len(ids) - 2,
                       60, 0.02, what="the chunk to be under way")
            workers.kill(w)  # the worker and its work horse, mid-chunk
            before = {i: r for i, r in zip(ids, _records(redis, ids), strict=True) if r["status"] == "finished"}
            workers.start(1)
            wait_until(lambda: all(r["status"] == "finished" for r in _records(redis, ids)), 90, 0.2,
                       what="every scenario to finish")
        finally:
            workers.stop_all()
        after = dict(zip(ids, _records(redis, ids), strict=True))
        for i, rec in before.items():  # finished before the kill: never run again
            assert (after[i]["finished_at"], after[i]["blobs"]) == (rec["finished_at"], rec["blobs"])
            assert after[i]["attempts"] == "1"
        assert any(r["attempts"] == "2" for r in after.values())  # the rest ran under jobs of their own
        store = client.app.state.tasks.store
        store.sweep_blobs(0.0)  # the killed run's staged files and folders go; every stored run stays
        for i in ids:
            assert store.blobs.children(f"scenario/{i}") == [after[i]["blobs"]]
            r = client.get(f"/scenarios/{i}/timeseries", params={"model": "nonlinear", "limit": 3})
            assert r.status_code == 200, r.text


@pytest.mark.slow  # a worker, its work horse killed mid-chunk and RQ's retry: about 15 s
def test_the_work_horse_alone_killed_mid_chunk_reruns_only_its_unfinished_scenarios(redis: Redis, redis_url: str,
                                                                                    tmp_path, monkeypatch):
    monkeypatch.setattr(chunking, "MIN_CHUNKS", 1)
    settings = Settings(redis_url=redis_url, blob_url=str(tmp_path / "blobs"), chunk_target_s=1000.0,
                        **{**FAST, "orphan_grace_s": 0.0})
    scenarios = [{**short_scenario(speed_kmh=100 + i), "duration_s": 60, "models": ["nonlinear"]} for i in range(12)]
    workers = Workers(settings)
    with TestClient(create_app(settings)) as client:
        ids = _batch(client, scenarios)
        try:
            (w,) = workers.start(1)
            wait_until(lambda: 2 <= sum(r["status"] == "finished" for r in _records(redis, ids)) < len(ids) - 2,
                       60, 0.02, what="the chunk to be under way")
            (horse,) = horses(w.pid)
            os.kill(horse, signal.SIGKILL)  # the horse only: its worker lives on and RQ retries the chunk
            before = {i: r for i, r in zip(ids, _records(redis, ids), strict=True) if r["status"] == "finished"}
            wait_until(lambda: all(r["status"] == "finished" for r in _records(redis, ids)), 90, 0.2,
                       what="every scenario to finish")
            assert w.poll() is None  # the same worker ran the retry
        finally:
            workers.stop_all()
        after = dict(zip(ids, _records(redis, ids), strict=True))
        for i, rec in before.items():  # finished before the kill: not run again
            assert (after[i]["finished_at"], after[i]["blobs"]) == (rec["finished_at"], rec["blobs"])
        assert all(r["attempts"] == "1" and r["job_id"] == after[ids[0]]["job_id"] for r in after.values())
        assert len(_rq_jobs(redis)) == 1  # the chunk's own job, run again: no job of its own for any scenario
        assert redis.hget(f"rq:job:{after[ids[0]]['job_id']}", "retries_left") == str(settings.job_retries - 1).encode()
        store = client.app.state.tasks.store
        store.sweep_blobs(0.0)  # the killed run's staged files go; one folder per scenario stays, its record's
        for i in ids:
            assert store.blobs.children(f"scenario/{i}") == [after[i]["blobs"]]


@pytest.mark.slow  # a worker and a chunk that runs out of its budget: about 10 s
def test_a_chunk_over_its_budget_fails_only_its_unfinished_scenarios_with_the_reason(redis: Redis, redis_url: str,
                                                                                    tmp_path, monkeypatch):
    monkeypatch.setattr(chunking, "MIN_CHUNKS", 1)
    # six runs of about a second each, one chunk, its time-out a twentieth of its estimates (3 s)
    settings = Settings(redis_url=redis_url, blob_url=str(tmp_path / "blobs"), chunk_target_s=1000.0,
                        job_timeout_factor=0.05, job_timeout_margin_s=0.0, **FAST)
    scenarios = [{**short_scenario(speed_kmh=100 + i), "duration_s": 300, "models": ["nonlinear"]} for i in range(6)]
    workers = Workers(settings)
    with TestClient(create_app(settings)) as client:
        ids = _batch(client, scenarios)
        timeout = int(_records(redis, ids)[0]["timeout_s"])
        assert timeout < 10
        try:
            workers.start(1)
            wait_until(lambda: all(r["status"] in ("finished", "failed") for r in _records(redis, ids)), 60, 0.2,
                       what="the chunk to end")
        finally:
            workers.stop_all()
        recs = _records(redis, ids)
        statuses = [r["status"] for r in recs]
        assert "failed" in statuses and "finished" in statuses[:1], statuses  # the first fits in the budget
        k = statuses.index("failed")
        assert statuses[k:] == ["failed"] * (len(ids) - k)  # run in order: what had not finished fails
        for r in recs[k:]:
            assert r["failure_kind"] == "timeout"
            assert f"job time-out of {timeout} s of its chunk of 6 scenarios" in r["error"]
        assert "ran out while it ran" in recs[k]["error"]
        assert all("ran out before it started" in r["error"] for r in recs[k + 1:])
        for i in ids[:k]:  # the finished ones keep their data
            r = client.get(f"/scenarios/{i}/timeseries", params={"model": "nonlinear", "limit": 2})
            assert r.status_code == 200, r.text
