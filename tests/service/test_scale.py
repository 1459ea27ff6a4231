"""Results at scale, end to end on real Redis, real workers and a real blob directory: bulk data out of
Redis (bytes per finished default scenario), light and cached status documents, PSD endpoint, blobs that
survive restarts and go with DELETE, a worker killed while writing, time-series retention."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
from fastapi.testclient import TestClient
from redis import Redis

from app.main import create_app
from service.config import Settings
from service.deployment import open_deployment_store
from service.storage import Storage, job_id_for

from .utils import ROOT, poll_status, service_env, short_scenario, wait_until

# the fast loop (-m "not slow") leaves these out: restarts and retention over real runs: about 15 s
pytestmark = pytest.mark.slow

#: Redis bytes a finished default scenario may keep (issue 8); measured, not estimated.
MAX_REDIS_BYTES_PER_SCENARIO = 100_000


def default_scenario(speed_kmh: float) -> dict:
    """The service's default run: harmonic track, default duration (30 s), both models, 200 Hz."""
    return {"speed_kmh": speed_kmh, "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22}}


def _redis_bytes(redis: Redis) -> int:
    return sum(redis.memory_usage(k, samples=0) or 0 for k in redis.scan_iter(count=1000))


def _run_batch(client, speeds: list[float]) -> None:
    accepted = client.post("/batches", json={"scenarios": [default_scenario(v) for v in speeds]}).json()
    poll_status(client, f"/batches/{accepted['id']}?include_results=false", 120, until=("finished",))
    for sid in accepted["scenario_ids"]:
        state = client.get(f"/scenarios/{sid}").json()  # a poll also stores the status document
        assert state["status"] == "finished" and state["scenario"]["sample_rate_hz"] == 200
        assert state["result"]["evaluation_window_s"][1] >= 29.9  # the default 30 s run


def test_redis_holds_at_most_100_kB_per_finished_default_scenario(client, workers, redis: Redis,
                                                                   settings: Settings):
    workers.start(2)
    # a first batch brings the connections, scripts and queues that any number of scenarios share
    _run_batch(client, [90, 95])
    keys0, mem0 = _redis_bytes(redis), redis.info("memory")["used_memory"]
    speeds = [100, 120, 140, 160, 180, 200, 220, 240]
    _run_batch(client, speeds)
    per_key = (_redis_bytes(redis) - keys0) / len(speeds)
    per_info = (redis.info("memory")["used_memory"] - mem0) / len(speeds)
    # every key counted: record, result, status document, indexes, the batch, RQ's finished job
    assert per_key <= MAX_REDIS_BYTES_PER_SCENARIO, f"{per_key:.0f} bytes per scenario by MEMORY USAGE"
    assert per_info <= MAX_REDIS_BYTES_PER_SCENARIO, f"{per_info:.0f} bytes per scenario by INFO used_memory"
    # the bulk went to the blob store: two time series of 6001 samples per scenario
    blobs = open_deployment_store(redis, settings.key_prefix, settings.blob_url)
    assert blobs.size("scenario") / (len(speeds) + 2) > 10 * per_key
    print(f"Redis per finished default scenario: {per_key / 1000:.1f} kB (MEMORY USAGE), "
          f"{per_info / 1000:.1f} kB (used_memory); blobs {blobs.size('scenario') / (len(speeds) + 2) / 1000:.0f} kB")


def test_status_is_light_cached_and_psd_has_its_own_endpoint(client, workers, redis: Redis):
    workers.start(1)
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    state = poll_status(client, f"/scenarios/{sid}")
    assert all(m["psd"] is None for m in state["result"]["models"].values())
    assert client.get(f"/scenarios/{sid}/result").json() == state["result"]
    psd = client.get(f"/scenarios/{sid}/psd").json()
    assert set(psd) == {"linear", "nonlinear"}
    for p in psd.values():
        assert len(p["frequency_hz"]) == len(p["psd"]["front"]) > 10
        assert all(v >= 0 for v in p["psd"]["centre"])
    # the finished document is kept serialised, in Redis and in this process
    assert redis.exists(f"raildyn:scenario:{sid}:doc")
    store = client.app.state.tasks.store
    assert store.doc_cache.get(f"scenario:{sid}") == client.get(f"/scenarios/{sid}").content
    assert client.delete(f"/scenarios/{sid}").status_code == 204
    assert store.doc_cache.get(f"scenario:{sid}") is None
    assert client.get(f"/scenarios/{sid}").status_code == 404


def test_a_delete_through_another_api_process_evicts_the_cached_document(client, workers, settings: Settings):
    workers.start(1)
    sid = client.post("/scenarios", json=short_scenario(150)).json()["id"]
    poll_status(client, f"/scenarios/{sid}")
    client.get(f"/scenarios/{sid}")
    store = client.app.state.tasks.store
    assert store.doc_cache.get(f"scenario:{sid}") is not None
    with TestClient(create_app(settings)) as other:
        assert other.delete(f"/scenarios/{sid}").status_code == 204
    wait_until(lambda: store.doc_cache.get(f"scenario:{sid}") is None, 5, 0.01, what="the eviction message")
    assert client.get(f"/scenarios/{sid}").status_code == 404


def test_time_series_and_figures_survive_an_api_and_worker_restart_and_delete_leaves_no_blob(
        settings: Settings, workers, redis: Redis):
    with TestClient(create_app(settings)) as client:
        (worker,) = workers.start(1)
        sid = client.post("/scenarios", json=short_scenario()).json()["id"]
        poll_status(client, f"/scenarios/{sid}")
        series = client.get(f"/scenarios/{sid}/timeseries", params={"model": "nonlinear"}).json()
        png = client.get(f"/scenarios/{sid}/figures/acceleration.png").content
        psd = client.get(f"/scenarios/{sid}/psd").json()
    workers.kill(worker)  # the worker machine goes away
    blobs = open_deployment_store(redis, settings.key_prefix, settings.blob_url)
    folder = f"scenario/{sid}/{redis.hget(f'raildyn:scenario:{sid}', 'blobs').decode()}"
    assert blobs.children(folder) == ["figures", "psd.json", "timeseries"]
    assert redis.hget(f"raildyn:scenario:{sid}:timeseries", "nonlinear") is None  # nothing bulk in Redis

    with TestClient(create_app(settings)) as client:
        workers.start(1)
        assert client.get(f"/scenarios/{sid}/timeseries", params={"model": "nonlinear"}).json() == series
        assert client.get(f"/scenarios/{sid}/figures/acceleration.png").content == png
        assert client.get(f"/scenarios/{sid}/psd").json() == psd
        assert client.delete(f"/scenarios/{sid}").status_code == 204
        assert blobs.children("scenario") == [] and blobs.size() == blobs.size("deployment.json")  # its label only
        assert client.get(f"/scenarios/{sid}/timeseries").status_code == 404


KILLED_WRITER = """
import sys
from redis import Redis
from service.storage import Storage
store = Storage(Redis.from_url(sys.argv[1]))
print("writing", flush=True)
store.finish("scenario", sys.argv[2], sys.argv[3], '{"models": {}}', {"linear": b"x" * 400_000_000})
"""


def test_a_worker_killed_while_writing_leaves_no_finished_record_and_the_sweep_cleans_up(
        client, redis: Redis, settings: Settings):
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    store: Storage = client.app.state.tasks.store
    job = job_id_for("scenario", sid, 1)
    assert store.claim("scenario", sid, job)[0] == "ok"
    # Storage.finish as a worker runs it, killed during its 400 MB write
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, settings.redis_url, sid, job], cwd=ROOT,
                            env=service_env(settings), stdout=subprocess.PIPE)
    assert proc.stdout.readline().strip() == b"writing"
    blobs = open_deployment_store(redis, settings.key_prefix, settings.blob_url)
    wait_until(lambda: os.listdir(os.path.join(blobs.url, ".tmp")), 30, 0.005, what="the write to start")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)

    assert client.get(f"/scenarios/{sid}").json()["status"] == "started"
    assert client.get(f"/scenarios/{sid}/timeseries").status_code == 409  # no partial series is served
    assert store.sweep_blobs(grace_s=0) >= 1
    assert blobs.size() == blobs.size("deployment.json") and blobs.children("scenario") == []  # its label only


def test_retention_answers_410_for_series_and_figures_and_keeps_the_result(client, workers):
    workers.start(1)
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    poll_status(client, f"/scenarios/{sid}")
    store: Storage = client.app.state.tasks.store
    assert store.drop_timeseries(older_than_s=0) == 1
    for path in ("/timeseries", "/figures/track.png"):
        r = client.get(f"/scenarios/{sid}{path}")
        assert r.status_code == 410 and "RAILDYN_TIMESERIES_RETENTION_DAYS" in r.json()["detail"]
    assert client.get(f"/scenarios/{sid}/result").status_code == 200
    assert client.get(f"/scenarios/{sid}/compare").status_code == 200
    assert set(client.get(f"/scenarios/{sid}/psd").json()) == {"linear", "nonlinear"}
