"""An accepted scenario always ends finished or failed: worker killed mid-job, RQ job lost, Redis restarted."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from redis import Redis
from redis_server import RedisServer
from rq.job import Job

from app.core.config import Settings
from app.main import create_app
from app.tasks import make_queue

from .utils import FAST, Workers, horses, long_scenario, poll_status, short_scenario, wait_until


def _started(client, sid: str) -> bool:
    s = client.get(f"/scenarios/{sid}").json()
    return s["status"] == "started" and s["progress"] > 0


def test_worker_killed_mid_job_finishes_after_retry(client, workers):
    """SIGKILL of a worker and its work horse (a lost machine): the job is taken as lost once silent
    for lost_after_s and run again on another worker."""
    (first,) = workers.start(1)
    sid = client.post("/scenarios", json=long_scenario()).json()["id"]
    wait_until(lambda: _started(client, sid), 60, what="the job to run")
    assert horses(first.pid), "the worker should be running the job in a work horse"
    workers.kill(first)
    workers.start(1)
    state = poll_status(client, f"/scenarios/{sid}", 120)
    assert state["status"] == "finished", state
    assert state["attempts"] == 2
    assert state["result"]["models"]["nonlinear"]["acceleration"]["front"]["max"] > 0


def test_work_horse_killed_is_retried_by_rq(client, workers, redis: Redis, settings: Settings):
    """SIGKILL of the work horse only (e.g. the OOM killer): RQ's Retry re-runs the same job."""
    (worker,) = workers.start(1)
    sid = client.post("/scenarios", json=long_scenario()).json()["id"]
    wait_until(lambda: _started(client, sid), 60, what="the job to run")
    job = Job.fetch(f"scenario-{sid}-1", connection=redis, serializer="json")
    assert 0 < job.get_meta()["progress"] < 1  # progress is in the job's meta too
    pids = horses(worker.pid)
    assert pids, "the worker should be running the job in a work horse"
    for pid in pids:
        os.kill(pid, signal.SIGKILL)
    state = poll_status(client, f"/scenarios/{sid}", 120)
    assert state["status"] == "finished", state
    assert state["attempts"] == 1  # the same job, retried by RQ
    job.refresh()
    assert job.retries_left == settings.job_retries - 1


def test_lost_rq_job_is_requeued(client, workers, redis: Redis, settings: Settings):
    """The RQ job vanished (e.g. Redis lost its queue): the stored scenario gets a new job."""
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    redis.delete(make_queue(redis, settings.queue).key, f"rq:job:scenario-{sid}-1")
    workers.start(1)
    state = poll_status(client, f"/scenarios/{sid}", 30)
    assert state["status"] == "finished" and state["attempts"] == 2


def test_job_lost_too_often_fails_with_reason(client, redis: Redis, settings: Settings):
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    for attempt in range(1, settings.max_attempts + 1):
        wait_until(lambda a=attempt: redis.exists(f"rq:job:scenario-{sid}-{a}"), 10, what=f"job {attempt}")
        redis.delete(make_queue(redis, settings.queue).key, f"rq:job:scenario-{sid}-{attempt}")
    state = poll_status(client, f"/scenarios/{sid}", 30)
    assert state["status"] == "failed" and "lost 3 times" in state["error"]


@pytest.fixture
def own_redis() -> Iterator[RedisServer]:
    server = RedisServer(persistent=True)
    server.start()
    yield server
    server.stop()


def test_redis_restart_loses_no_accepted_scenario(own_redis: RedisServer):
    settings = Settings(redis_url=f"redis://127.0.0.1:{own_redis.port}/0", **FAST)
    workers = Workers(settings)
    try:
        with TestClient(create_app(settings)) as client:
            ids = [client.post("/scenarios", json=short_scenario(100 + i)).json()["id"] for i in range(5)]
            batch = client.post("/batches", json={"scenarios": [short_scenario(150 + i) for i in range(5)]}).json()
            assert all(client.get(f"/scenarios/{i}").json()["status"] == "queued" for i in ids)

            own_redis.crash()  # everything accepted so far was answered 202, so it must survive
            assert client.get(f"/scenarios/{ids[0]}").status_code == 503
            own_redis.start()

            workers.start(2)
            for sid in ids + batch["scenario_ids"]:
                assert poll_status(client, f"/scenarios/{sid}", 60)["status"] == "finished"
            state = client.get(f"/batches/{batch['id']}?include_results=false").json()
            assert (state["status"], state["finished"]) == ("finished", 5)
    finally:
        workers.stop_all()


def test_redis_restart_mid_job_still_finishes(own_redis: RedisServer):
    settings = Settings(redis_url=f"redis://127.0.0.1:{own_redis.port}/0", **FAST)
    workers = Workers(settings)
    try:
        with TestClient(create_app(settings)) as client:
            workers.start(1)
            sid = client.post("/scenarios", json=long_scenario()).json()["id"]
            wait_until(lambda: _started(client, sid), 60, what="the job to run")
            own_redis.crash()
            own_redis.start()
            state = poll_status(client, f"/scenarios/{sid}", 120)
            assert state["status"] == "finished", state
    finally:
        workers.stop_all()
