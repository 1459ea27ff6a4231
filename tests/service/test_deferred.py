"""No request thread computes on a cache miss (issue 22, item 5; service.deferred): a queued job fills the
cache while the request waits up to RAILDYN_SYNC_WAIT_S; past that a 503 with Retry-After, and the same
request answers 200, the core's own answer, once the job is done. Real redis-server, real workers."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import httpx
import pytest
from fastapi.testclient import TestClient
from redis import Redis
from rq import Queue

from app.api.routes.sensitivity import SensitivityPublic
from app.main import create_app
from app.models import CriticalSpeedPublic
from service.config import Settings

from .test_errors import problem
from .utils import LiveServer, Workers, wait_until

#: a vehicle no earlier test caches: the entry is filled here or not at all
VEHICLE = {"k_yb": 2.7e6, "c_yc": 2.9e4}
WAIT_S = 0.5


@pytest.fixture
def impatient(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings.model_copy(update={"sync_wait_s": WAIT_S}))) as c:
        yield c


def _queued(redis: Redis, settings: Settings) -> list[str]:
    return Queue(settings.sync_queue, connection=redis).job_ids


def test_a_miss_without_a_worker_is_a_503_in_time_and_the_same_request_answers_200_after_the_job(
        impatient, redis: Redis, settings: Settings, workers: Workers):
    from raildyn_core.analysis import critical_speed

    body = {"vehicle": VEHICLE}
    t0 = time.monotonic()
    r = impatient.post("/analysis/critical-speed", json=body)
    elapsed = time.monotonic() - t0
    p = problem(r, 503)
    assert WAIT_S <= elapsed < WAIT_S + 1.5, elapsed
    assert int(r.headers["retry-after"]) >= 1 and "queued job" in p["detail"]
    # the request thread did not compute: nothing cached, and one job waits for a worker
    assert redis.keys("raildyn:cache:critical-speed:*") == []
    assert len(_queued(redis, settings)) == 1
    workers.start(1)
    r = wait_until(lambda: (x := impatient.post("/analysis/critical-speed", json=body)).status_code == 200 and x,
                   60, 0.2, "the job to fill the cache")
    # the direct call's answer, exactly, as the route serves it
    assert r.json() == CriticalSpeedPublic.model_validate(critical_speed(VEHICLE)).model_dump(mode="json")
    assert _queued(redis, settings) == []


def test_identical_concurrent_misses_share_one_job(settings: Settings, redis: Redis):
    server = LiveServer(settings.model_copy(update={"sync_wait_s": 1.0}))
    try:
        body = {"vehicle": VEHICLE, "speed_kmh": 150}
        answers: list[httpx.Response] = []

        def ask() -> None:
            answers.append(httpx.post(server.url + "/analysis/sensitivity", json=body, timeout=30))

        threads = [threading.Thread(target=ask) for _ in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert [a.status_code for a in answers] == [503] * 3
        assert len(_queued(redis, settings)) == 1  # one job for the three
    finally:
        server.stop()


def test_a_request_the_core_refuses_is_the_same_422_after_the_job_ran(impatient, workers: Workers):
    # each parameter valid, but the profile pair gives gamma_e: the core refuses, naming the override
    workers.start(1)
    body = {"vehicle": {"gamma_e": 0.2}, "contact_geometry": {}}
    r = wait_until(lambda: (x := impatient.post("/analysis/critical-speed", json=body)).status_code != 503 and x,
                   60, 0.2, "the job to run")
    p = problem(r, 422)
    assert p["errors"][0]["field"] == "vehicle" and "gamma_e" in p["detail"]
    problem(impatient.post("/analysis/critical-speed", json=body), 422)  # stored: no new job, no 503


@pytest.mark.slow  # a sensitivity in a worker: about 2 s
def test_with_a_worker_a_miss_answers_200_the_direct_answer(client, workers: Workers, redis: Redis):
    from raildyn_core.analysis.sensitivity import sensitivity

    workers.start(1)
    r = client.post("/analysis/sensitivity", json={"vehicle": VEHICLE, "speed_kmh": 150})
    assert r.status_code == 200, r.text
    direct = sensitivity(VEHICLE, 150.0)
    direct.pop("wall_time_s")
    assert r.json() == SensitivityPublic.model_validate(direct).model_dump(mode="json")
    assert redis.keys("raildyn:deferred:*") == []  # the claim went with the job
    (entry,) = redis.keys("raildyn:cache:sensitivity:*")
    assert redis.ttl(entry) == -1  # kept for good, as before; a stochastic answer for a day
    r = client.post("/analysis/stochastic", json={"speed_kmh": 150, "track": {"type": "random", "quality": "QN1"}})
    assert r.status_code == 200, r.text
    (entry,) = redis.keys("raildyn:cache:stochastic:*")
    assert 0 < redis.ttl(entry) <= 86_400
