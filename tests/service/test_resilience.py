"""An accepted scenario always ends finished or failed: worker killed mid-job, RQ job lost, Redis restarted."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from redis import Redis
from rq.job import Job

from app.main import create_app
from service.config import Settings
from service.queue import make_queue
from tests.redis_server import RedisServer

from .utils import (
    FAST,
    ROOT,
    Workers,
    horses,
    long_scenario,
    poll_status,
    service_env,
    short_scenario,
    wait_until,
)

# the fast loop (-m "not slow") leaves these out: kills and restarts workers and Redis: about 90 s together
pytestmark = pytest.mark.slow


def _started(client, sid: str) -> bool:
    s = client.get(f"/scenarios/{sid}").json()
    # a run that ended before the test saw it under way cannot be killed mid-job: say so, not time out
    assert s["status"] not in ("finished", "failed"), f"the job ended before it could be killed: {s['status']}"
    return s["status"] == "started" and s["progress"] > 0


def test_worker_killed_mid_job_finishes_after_retry(client, workers, settings: Settings):
    """SIGKILL of a worker and its work horse (a lost machine): the job is taken as lost once silent
    for lost_after_s and run again on another worker."""
    (first,) = workers.start(1)
    sid = client.post("/scenarios", json=long_scenario()).json()["id"]
    wait_until(lambda: _started(client, sid), 120, what="the job to run")
    assert horses(first.pid), "the worker should be running the job in a work horse"
    workers.kill(first)
    workers.start(1)
    state = poll_status(client, f"/scenarios/{sid}", 120)
    assert state["status"] == "finished", state
    # how many attempts it took depends on when the silence was noticed: only the bounds must hold
    assert 1 <= state["attempts"] <= settings.max_attempts, state
    assert state["result"]["models"]["nonlinear"]["acceleration"]["front"]["max"] > 0


def test_work_horse_killed_is_retried_by_rq(client, workers, redis: Redis, settings: Settings):
    """SIGKILL of the work horse only (e.g. the OOM killer): RQ's Retry re-runs the same job."""
    (worker,) = workers.start(1)
    sid = client.post("/scenarios", json=long_scenario()).json()["id"]
    wait_until(lambda: _started(client, sid), 120, what="the job to run")
    job = Job.fetch(f"scenario-{sid}-1", connection=redis, serializer="json")
    assert 0 < job.get_meta()["progress"] < 1  # progress is in the job's meta too
    pids = horses(worker.pid)
    assert pids, "the worker should be running the job in a work horse"
    for pid in pids:
        os.kill(pid, signal.SIGKILL)
    state = poll_status(client, f"/scenarios/{sid}", 120)
    assert state["status"] == "finished", state
    # RQ's Retry re-runs the same job; the API may also have re-enqueued it if it fell silent long enough
    assert 1 <= state["attempts"] <= settings.max_attempts, state
    job.refresh()
    assert job.retries_left == settings.job_retries - 1


def test_lost_rq_job_is_requeued(client, workers, redis: Redis, settings: Settings):
    """The RQ job vanished (e.g. Redis lost its queue): the stored scenario gets a new job."""
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    redis.delete(make_queue(redis, settings.queue).key, f"rq:job:scenario-{sid}-1")
    workers.start(1)
    state = poll_status(client, f"/scenarios/{sid}", 30)
    # the vanished job was replaced at least once, and never beyond the limit
    assert state["status"] == "finished", state
    assert 2 <= state["attempts"] <= settings.max_attempts, state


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
            wait_until(lambda: _started(client, sid), 120, what="the job to run")
            own_redis.crash()
            own_redis.start()
            state = poll_status(client, f"/scenarios/{sid}", 120)
            assert state["status"] == "finished", state
    finally:
        workers.stop_all()


# ---------------------------------------------------------------- workers that outlive Redis


def _worker_process(settings: Settings) -> subprocess.Popen:
    """``python -m worker`` without waiting for it to register (Redis may not be there yet)."""
    return subprocess.Popen([sys.executable, "-m", "worker", "--log-level", "WARNING"], cwd=ROOT,
                            env=service_env(settings), start_new_session=True)


def test_worker_started_before_redis_serves_once_redis_appears():
    server = RedisServer()  # port chosen, not started
    settings = Settings(redis_url=server.url, **FAST)
    proc = _worker_process(settings)
    try:
        time.sleep(4)  # it used to exit after 2 s
        assert proc.poll() is None, "the worker gave up waiting for Redis"
        server.start()
        with TestClient(create_app(settings)) as client:
            sid = client.post("/scenarios", json=short_scenario()).json()["id"]
            assert poll_status(client, f"/scenarios/{sid}", 60)["status"] == "finished"
        assert proc.poll() is None
    finally:
        Workers.kill(proc)
        server.stop()


def test_redis_down_mid_job_same_worker_finishes_it(own_redis: RedisServer):
    """An outage of several seconds under a running job: the worker (RQ's loop quits on the error)
    reconnects by itself, and the interrupted job is run again rather than left started or queued."""
    settings = Settings(redis_url=own_redis.url, **FAST)
    workers = Workers(settings)
    try:
        with TestClient(create_app(settings)) as client:
            (worker,) = workers.start(1)
            sid = client.post("/scenarios", json=long_scenario()).json()["id"]
            wait_until(lambda: _started(client, sid), 120, what="the job to run")
            own_redis.crash()
            time.sleep(5)
            own_redis.start()
            state = poll_status(client, f"/scenarios/{sid}", 120)
            assert state["status"] == "finished", state
            assert worker.poll() is None, "the worker process should have survived the outage"
            nxt = client.post("/scenarios", json=short_scenario()).json()["id"]
            assert poll_status(client, f"/scenarios/{nxt}", 60)["status"] == "finished"
            assert worker.poll() is None and len(workers.procs) == 1
    finally:
        workers.stop_all()


def test_hung_redis_health_answers_fast_and_requests_time_out(own_redis: RedisServer):
    settings = Settings(redis_url=own_redis.url, redis_timeout_s=1.0, **FAST)
    workers = Workers(settings)
    try:
        with TestClient(create_app(settings)) as client:
            (worker,) = workers.start(1)
            assert client.get("/health").json()["workers"] == 1
            os.kill(own_redis.proc.pid, signal.SIGSTOP)
            try:
                t0 = time.monotonic()
                h = client.get("/health")
                assert time.monotonic() - t0 < 2.0 and h.status_code == 503, h.text
                t0 = time.monotonic()
                r = client.get("/scenarios/0123456789abcdef0123456789abcdef")
                assert r.status_code == 503 and time.monotonic() - t0 < 4.0, r.text
            finally:
                os.kill(own_redis.proc.pid, signal.SIGCONT)
            sid = client.post("/scenarios", json=short_scenario()).json()["id"]
            assert poll_status(client, f"/scenarios/{sid}", 60)["status"] == "finished"
            assert worker.poll() is None
    finally:
        workers.stop_all()


def test_health_counts_live_workers_only(client, settings: Settings):
    s = settings.model_copy(update={"worker_ttl_s": 16})  # idle workers beat every second
    workers = Workers(s)
    try:
        first, _ = workers.start(2)
        wait_until(lambda: client.get("/health").json()["workers"] == 2, 20, what="2 live workers")
        workers.kill(first)  # SIGKILL: it cannot deregister
        # its key expires worker_ttl_s after its last beat; the bound leaves room for a loaded machine
        wait_until(lambda: client.get("/health").json()["workers"] == 1, s.worker_ttl_s + 30,
                   what="the dead worker to drop out")
    finally:
        workers.stop_all()


@pytest.mark.slow
def test_redis_hung_under_a_job_longer_than_the_socket_timeout(own_redis: RedisServer):
    """SIGSTOP for longer than RQ's socket timeout (worker_ttl - 5 = 11 s here) while a job runs: RQ's
    loop ends on the time-out, the worker reconnects once Redis answers again, and the job finishes."""
    settings = Settings(redis_url=own_redis.url, worker_ttl_s=16, **FAST)
    workers = Workers(settings)
    try:
        with TestClient(create_app(settings)) as client:
            (worker,) = workers.start(1)
            sid = client.post("/scenarios", json=long_scenario()).json()["id"]
            wait_until(lambda: _started(client, sid), 120, what="the job to run")
            os.kill(own_redis.proc.pid, signal.SIGSTOP)
            try:
                time.sleep(15)
            finally:
                os.kill(own_redis.proc.pid, signal.SIGCONT)
            state = poll_status(client, f"/scenarios/{sid}", 120)
            assert state["status"] == "finished", state
            assert worker.poll() is None
            nxt = client.post("/scenarios", json=short_scenario()).json()["id"]
            assert poll_status(client, f"/scenarios/{nxt}", 60)["status"] == "finished"
    finally:
        workers.stop_all()


def test_serve_starts_again_a_worker_that_dies(redis: Redis, redis_url: str):
    from rq import Worker

    from .utils import free_port

    env = dict(service_env(Settings(redis_url=redis_url)), PY=sys.executable, RAILDYN_PORT=str(free_port()),
               RAILDYN_WORKERS="1", RAILDYN_API_WORKERS="1")
    proc = subprocess.Popen(["bash", "scripts/serve"], cwd=ROOT, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        def pids() -> set[int]:
            return {w.pid for w in Worker.all(connection=redis) if w.pid}

        first = wait_until(pids, 90, what="serve's worker to register")
        os.kill(next(iter(first)), signal.SIGKILL)  # as the OOM killer would
        wait_until(lambda: pids() - first, 90, what="serve to start another worker")
        assert proc.poll() is None, "serve should keep running"
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
