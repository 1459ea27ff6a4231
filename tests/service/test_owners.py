"""Owners (issue 21, item 2) and the atomic per-key cap (item 5).

Every scenario, batch and domain analysis belongs to the keys that submitted it: another key gets 404 on
GET, DELETE and every sub-resource, as for an id that does not exist, and never sees it listed. Identical
requests of two keys share one computation (one record, one job) but not one claim: one key's DELETE
leaves the other's result and blobs. The per-key cap is checked and reserved in one Lua script, so 50
concurrent submissions against a real uvicorn never take more than the cap, and every reservation is
given back when its run ends.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from redis import Redis

from app.main import create_app
from app.quota import Quota
from service.config import Settings

from .conftest import KEY_A, KEY_B
from .test_errors import problem
from .utils import LiveServer, poll_status, short_scenario, wait_until

OTHER_ID = "0123456789abcdef0123456789abcdef"  # an id nobody issued
DOMAIN = {"speeds_kmh": [100], "track": {"type": "harmonic", "frequencies_hz": [0.78]}, "duration_s": 4}


def auth(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


class As:
    """A client that sends one key (``poll_status`` calls ``.get``)."""

    def __init__(self, client: TestClient | httpx.Client, key: str) -> None:
        self.client, self.headers = client, auth(key)

    def get(self, path: str, **kw) -> httpx.Response:
        return self.client.get(path, headers=self.headers, **kw)

    def post(self, path: str, **kw) -> httpx.Response:
        return self.client.post(path, headers=self.headers, **kw)

    def delete(self, path: str) -> httpx.Response:
        return self.client.delete(path, headers=self.headers)


def assert_hidden(other: As, path: str, object_id: str) -> None:
    """``other`` gets exactly the 404 an id nobody issued gets: nothing says the object exists."""
    r = other.get(path)
    unknown = other.get(path.replace(object_id, OTHER_ID))
    assert problem(r, 404)["detail"] == problem(unknown, 404)["detail"].replace(OTHER_ID, object_id), path


def listed(client: As, path: str) -> list[str]:
    r = client.get(path)
    assert r.status_code == 200, r.text
    return r.json()["ids"]


def test_another_key_cannot_see_delete_or_list_a_scenario(keyed):
    a, b = As(keyed, KEY_A), As(keyed, KEY_B)
    r = a.post("/scenarios", json=short_scenario(171))
    assert r.status_code == 202, r.text
    sid = r.json()["id"]
    for sub in ("", "/result", "/compare", "/psd", "/timeseries", "/figures/acceleration.png"):
        assert_hidden(b, f"/scenarios/{sid}{sub}", sid)
    assert sid in listed(a, "/scenarios") and sid not in listed(b, "/scenarios")
    problem(b.delete(f"/scenarios/{sid}"), 404)
    assert a.get(f"/scenarios/{sid}").status_code == 200  # B's DELETE took nothing
    assert a.delete(f"/scenarios/{sid}").status_code == 204
    problem(a.get(f"/scenarios/{sid}"), 404)
    assert sid not in listed(a, "/scenarios")


def test_another_key_cannot_see_delete_or_list_a_batch(keyed):
    a, b = As(keyed, KEY_A), As(keyed, KEY_B)
    r = a.post("/batches", json={"title": "A's", "scenarios": [short_scenario(172), short_scenario(173)]})
    assert r.status_code == 202, r.text
    bid = r.json()["id"]
    for sub in ("", "/results", "/report", "/ensemble"):
        assert_hidden(b, f"/batches/{bid}{sub}", bid)
    for sid in r.json()["scenario_ids"]:  # nor its scenarios
        assert_hidden(b, f"/scenarios/{sid}", sid)
    assert bid in listed(a, "/batches") and listed(b, "/batches") == []
    problem(b.delete(f"/batches/{bid}"), 404)
    assert a.get(f"/batches/{bid}").json()["total"] == 2
    assert a.delete(f"/batches/{bid}").status_code == 204
    problem(a.get(f"/batches/{bid}"), 404)


def test_another_key_cannot_see_delete_or_list_an_analysis(keyed):
    a, b = As(keyed, KEY_A), As(keyed, KEY_B)
    r = a.post("/analysis/domain", json=DOMAIN)
    assert r.status_code == 202, r.text
    aid = r.json()["id"]
    for sub in ("", "/figure.png"):
        assert_hidden(b, f"/analysis/domain/{aid}{sub}", aid)
    assert aid in listed(a, "/analysis/domain") and listed(b, "/analysis/domain") == []
    problem(b.delete(f"/analysis/domain/{aid}"), 404)
    assert a.get(f"/analysis/domain/{aid}").status_code == 200
    assert a.delete(f"/analysis/domain/{aid}").status_code == 204
    problem(a.get(f"/analysis/domain/{aid}"), 404)


def _jobs(redis: Redis) -> list[bytes]:
    return sorted(k for k in redis.scan_iter("rq:job:*") if k.count(b":") == 2)


def test_two_keys_share_one_computation_and_one_delete_leaves_the_other(keyed, keyed_settings, workers,
                                                                         redis):
    a, b = As(keyed, KEY_A), As(keyed, KEY_B)
    sc = short_scenario(174)
    ra, rb = a.post("/scenarios", json=sc), b.post("/scenarios", json=sc)
    sid = ra.json()["id"]
    assert rb.json()["id"] == sid and (ra.json()["deduplicated"], rb.json()["deduplicated"]) == (False, True)
    assert _jobs(redis) == [f"rq:job:scenario-{sid}-1".encode()]  # one job for both
    # the same for a batch of both: one batch record, claimed by each
    ba = a.post("/batches", json={"scenarios": [sc]}).json()["id"]
    assert b.post("/batches", json={"scenarios": [sc]}).json()["id"] == ba
    workers.start(1)
    done_a, done_b = poll_status(a, f"/scenarios/{sid}", 60), poll_status(b, f"/scenarios/{sid}", 60)
    assert done_a["status"] == "finished" and done_a["result"] == done_b["result"]
    assert _jobs(redis) == [f"rq:job:scenario-{sid}-1".encode()]  # still one: nothing ran twice

    blobs = Path(keyed.app.state.tasks.store.blobs.url) / "scenario" / sid
    assert any(blobs.rglob("*.npz"))
    assert b.delete(f"/scenarios/{sid}").status_code == 204
    problem(b.get(f"/scenarios/{sid}"), 404)
    assert sid not in listed(b, "/scenarios")
    after = a.get(f"/scenarios/{sid}")
    assert after.status_code == 200 and after.json()["result"] == done_a["result"]
    assert a.get(f"/scenarios/{sid}/timeseries").status_code == 200 and any(blobs.rglob("*.npz"))
    # B submits it again: a claim on the same finished run, nothing queued
    again = b.post("/scenarios", json=sc).json()
    assert (again["id"], again["status"], again["deduplicated"]) == (sid, "finished", True)
    assert b.delete(f"/scenarios/{sid}").status_code == 204

    # B's batch DELETE leaves A's batch; A's DELETE of the last claim removes run and blobs
    assert b.delete(f"/batches/{ba}").status_code == 204
    assert a.get(f"/batches/{ba}").json()["finished"] == 1
    assert a.delete(f"/scenarios/{sid}").status_code == 204
    problem(a.get(f"/scenarios/{sid}"), 404)
    assert not blobs.exists() or not any(blobs.rglob("*"))
    assert redis.exists(f"{keyed_settings.key_prefix}:scenario:{sid}") == 0
    assert not list(redis.scan_iter(f"{keyed_settings.key_prefix}:scenario:{sid}*"))


def test_without_keys_there_is_one_owner(client):
    r = client.post("/scenarios", json=short_scenario(175))
    sid = r.json()["id"]
    assert client.get(f"/scenarios/{sid}").status_code == 200
    assert client.get("/scenarios").json()["ids"] == [sid]
    assert client.delete(f"/scenarios/{sid}").status_code == 204


def test_a_record_from_before_owners_stays_served(keyed, keyed_settings, redis):
    """Records stored before owners existed have no owners set: their ids still answer, for every key."""
    a, b = As(keyed, KEY_A), As(keyed, KEY_B)
    sid = a.post("/scenarios", json=short_scenario(176)).json()["id"]
    redis.delete(f"{keyed_settings.key_prefix}:scenario:{sid}:owners")  # as an older version stored it
    assert a.get(f"/scenarios/{sid}").status_code == 200 and b.get(f"/scenarios/{sid}").status_code == 200
    assert b.delete(f"/scenarios/{sid}").status_code == 204
    problem(a.get(f"/scenarios/{sid}"), 404)


# ---------------------------------------------------------------- the cap under concurrency

CAP = 20
N = 50


def _race(url: str, make_body, path: str) -> list[int]:
    """``N`` submissions of key A at once (one thread and connection each, released together)."""
    codes: list[int] = [0] * N
    start = threading.Barrier(N)

    def one(i: int) -> None:
        with httpx.Client(base_url=url, headers=auth(KEY_A), timeout=60) as c:
            start.wait()
            codes[i] = c.post(path, json=make_body(i)).status_code

    threads = [threading.Thread(target=one, args=(i,)) for i in range(N)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return codes


def _unfinished(redis: Redis, prefix: str) -> int:
    return int(redis.scard(f"{prefix}:pending"))


@pytest.fixture
def capped(keyed_settings: Settings) -> Iterator[tuple[str, Settings]]:
    s = keyed_settings.model_copy(update={"max_queued_per_key": CAP})
    server = LiveServer(s, "--workers", "2")  # two processes: the check must hold across them too
    yield server.url, s
    server.stop()


@pytest.mark.slow  # two uvicorn processes, workers and 90 runs: about a minute on a loaded machine
def test_fifty_concurrent_submissions_never_pass_the_cap(capped, redis, workers):
    url, s = capped
    prefix = s.key_prefix
    quota, owner = Quota(redis, prefix, CAP, 1), _owner(KEY_A)

    def batches(base: float):
        return lambda i: {"scenarios": [short_scenario(base + 0.1 * (10 * i + j)) for j in range(10)]}

    # 50 single scenarios at once, no worker running: exactly the cap is taken, the rest are 429
    codes = _race(url, lambda i: short_scenario(100 + i), "/scenarios")
    assert sorted(set(codes)) == [202, 429] and codes.count(202) == CAP, codes
    assert _unfinished(redis, prefix) == CAP and quota.held(owner) == CAP

    # 50 batches of 10 at once against a full cap: none taken; the other key is not affected
    assert _race(url, batches(200), "/batches") == [429] * N
    with httpx.Client(base_url=url, timeout=30) as c:
        assert c.post("/scenarios", json=short_scenario(150.5), headers=auth(KEY_B)).status_code == 202

    # the runs end: every reservation is given back
    (worker,) = workers.start(1)
    wait_until(lambda: _unfinished(redis, prefix) == 0, 120, 0.2, "every accepted scenario to finish")
    assert quota.held(owner) == 0 and quota.held(_owner(KEY_B)) == 0
    workers.kill(worker)

    # 50 batches of 10 at once against an empty cap, no worker: two batches, 20 scenarios, exactly
    codes = _race(url, batches(100.05), "/batches")  # distinct from all above
    assert codes.count(202) == CAP // 10 and set(codes) == {202, 429}, codes
    assert _unfinished(redis, prefix) == CAP and quota.held(owner) == CAP
    workers.start(1)
    wait_until(lambda: _unfinished(redis, prefix) == 0, 120, 0.2, "the accepted batches to finish")
    assert quota.held(owner) == 0


def _owner(key: str) -> str:
    from app.api.deps import owner_of

    return owner_of(key)


def test_a_delete_gives_the_reservation_back_and_a_shared_task_costs_each_key(keyed_settings):
    s = keyed_settings.model_copy(update={"max_queued_per_key": 1})
    with TestClient(create_app(s)) as c:
        a, b = As(c, KEY_A), As(c, KEY_B)
        sid = a.post("/scenarios", json=short_scenario(177)).json()["id"]
        assert b.post("/scenarios", json=short_scenario(177)).status_code == 202  # B waits on it too
        assert a.post("/scenarios", json=short_scenario(177)).status_code == 202  # already A's: free
        for k in (a, b):
            problem(k.post("/scenarios", json=short_scenario(178)), 429)
        assert b.delete(f"/scenarios/{sid}").status_code == 204  # B's claim and reservation go, A's stay
        assert b.post("/scenarios", json=short_scenario(178)).status_code == 202
        problem(a.post("/scenarios", json=short_scenario(179)), 429)
        assert a.get(f"/scenarios/{sid}").json()["status"] == "queued"
        assert a.delete(f"/scenarios/{sid}").status_code == 204
        assert a.post("/scenarios", json=short_scenario(179)).status_code == 202


def test_the_cap_counts_planned_work_too(keyed_settings, redis, workers):
    """The same Lua step checks the planned integration steps of a key's unfinished tasks: three scenarios
    of which two fit a steps cap are taken two, the third is 429 naming the steps limit (the other key is
    not affected), and the planned work is given back when the runs end."""
    from app.tasks import scenario_task
    from raildyn_core.schema.scenario import Scenario

    runs = [short_scenario(181, amplitude_mm=a) for a in (0.5, 0.6, 0.7)]
    steps = [scenario_task(Scenario(**r), keyed_settings.queue, keyed_settings).planned_steps for r in runs]
    assert min(steps) > 0
    s = keyed_settings.model_copy(update={"max_queued_steps_per_key": steps[0] + steps[1] + steps[2] // 2})
    quota, owner = Quota(redis, s.key_prefix, 10, 1), _owner(KEY_A)
    with TestClient(create_app(s)) as c:
        a, b = As(c, KEY_A), As(c, KEY_B)
        assert [a.post("/scenarios", json=r).status_code for r in runs[:2]] == [202, 202]
        assert quota.held_steps(owner) == steps[0] + steps[1]
        detail = problem(a.post("/scenarios", json=runs[2]), 429)["detail"]
        assert "RAILDYN_MAX_QUEUED_STEPS_PER_KEY" in detail and str(steps[2]) in detail, detail
        assert quota.held(owner) == 2  # the refusal took nothing
        assert b.post("/scenarios", json=runs[2]).status_code == 202
        (worker,) = workers.start(1)
        wait_until(lambda: _unfinished(redis, s.key_prefix) == 0, 120, 0.2, "the accepted runs to finish")
        assert quota.held_steps(owner) == 0 and quota.held(owner) == 0
        workers.kill(worker)
        assert a.post("/scenarios", json=runs[2]).status_code == 202  # finished meanwhile (B's): costs nothing
        assert quota.held_steps(owner) == 0
        new = runs[0] | {"sample_rate_hz": 50}
        assert a.post("/scenarios", json=new).status_code == 202  # a new run: its work counts again
        assert quota.held_steps(owner) == scenario_task(Scenario(**new), s.queue, s).planned_steps
