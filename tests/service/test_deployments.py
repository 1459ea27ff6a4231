"""Two deployments on one blob store: each keeps its blobs in its own namespace, and neither's orphan sweep
touches the other's (issue 24 item 5; ``service.deployment``)."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from redis import Redis

from app.main import create_app
from service.config import Settings
from service.deployment import DeploymentBlobs, DeploymentConflict, deployment_identity, open_deployment_store
from service.storage import Storage
from tests.redis_server import RedisServer

from .utils import FAST, Workers, poll_status, short_scenario


@pytest.fixture
def second_redis() -> Iterator[str]:
    server = RedisServer()
    server.start()
    yield server.url
    server.stop()


@pytest.mark.slow  # two Redis servers, two workers: about 10 s
def test_two_deployments_on_one_store_keep_all_their_data_through_both_sweeps(redis: Redis, redis_url: str,
                                                                             second_redis: str, tmp_path):
    shared = str(tmp_path / "shared-blobs")  # as two clones on one machine share the default folder
    # every sweep with no grace at all: anything a deployment's own Redis does not name would go at once
    settings = [Settings(redis_url=url, blob_url=shared, **{**FAST, "orphan_grace_s": 0.0})
                for url in (redis_url, second_redis)]
    clients = [TestClient(create_app(s)) for s in settings]
    workers = [Workers(s) for s in settings]
    try:
        ids = []
        for i, (c, w) in enumerate(zip(clients, workers, strict=True)):
            c.__enter__()
            # different scenarios, and one that both run (the same id in both Redis: same fingerprint)
            for sc in (short_scenario(speed_kmh=150 + 10 * i), short_scenario(speed_kmh=120)):
                r = c.post("/scenarios", json=sc)
                assert r.status_code == 202, r.text
                ids.append((c, r.json()["id"]))
            w.start(1, "--burst", wait=False)
        for c, sid in ids:
            assert poll_status(c, f"/scenarios/{sid}")["status"] == "finished"
        stores = [c.app.state.tasks.store for c in clients]
        assert stores[0].blobs.url != stores[1].blobs.url  # two namespaces of the one folder
        for store in stores * 2:  # both sweeps, twice
            store.sweep_blobs(0.0)
        for c, sid in ids:
            for model in ("linear", "nonlinear"):
                r = c.get(f"/scenarios/{sid}/timeseries", params={"model": model, "format": "csv"})
                assert r.status_code == 200, (sid, model, r.text)
                assert len(r.text.splitlines()) > 100  # 2 s at 100 Hz, whole
            assert c.get(f"/scenarios/{sid}/psd").status_code == 200
        # and a sweep still removes a deployment's own orphans
        orphan = "scenario/" + "f" * 32 + "/1-000000000000/psd.json"
        stores[0].blobs.put(orphan, b"{}")
        assert stores[0].sweep_blobs(0.0) >= 1 and stores[0].blobs.get(orphan) is None
    finally:
        for c in clients:
            c.__exit__(None, None, None)
        for w in workers:
            w.stop_all()


def test_identity_is_made_once_and_shared_by_every_process(redis: Redis, tmp_path):
    a = open_deployment_store(redis, "raildyn", str(tmp_path))
    b = open_deployment_store(Redis.from_url(f"redis://127.0.0.1:{redis.connection_pool.connection_kwargs['port']}/0"),
                              "raildyn", str(tmp_path))
    assert a.url == b.url and a.url.startswith(str(tmp_path / "deployments"))
    owner = json.loads(a.get("deployment.json") or b"")
    assert owner["id"] == deployment_identity(redis, "raildyn")["id"] and "password" not in json.dumps(owner)
    # another key prefix on the same Redis is another deployment
    assert open_deployment_store(redis, "other", str(tmp_path)).url != a.url


def test_records_from_before_identities_keep_their_place_and_a_second_claimant_is_refused(
        redis: Redis, second_redis: str, tmp_path):
    old = [redis, Redis.from_url(second_redis)]
    for conn in old:  # both Redis hold a finished record from before deployments had an identity
        conn.hset("raildyn:scenario:" + "a" * 32, mapping={"status": "finished", "blobs": "1-000000000000"})
    # a record without blobs is no sign of the old layout (records are made before any blob is written)
    fresh_records = Redis.from_url(second_redis)
    fresh_records.hset("young:scenario:" + "c" * 32, mapping={"status": "queued"})
    assert open_deployment_store(fresh_records, "young", str(tmp_path)).url != str(tmp_path)
    first = open_deployment_store(old[0], "raildyn", str(tmp_path))
    assert first.url == str(tmp_path)  # its records' blobs stay where they are
    assert open_deployment_store(old[0], "raildyn", str(tmp_path)).url == first.url  # its own claim
    with pytest.raises(DeploymentConflict, match="RAILDYN_BLOB_URL"):
        open_deployment_store(old[1], "raildyn", str(tmp_path))
    # the top-level deployment's sweep never enters the namespaces of the others
    fresh = open_deployment_store(Redis.from_url(second_redis), "fresh", str(tmp_path))
    fresh.put("scenario/" + "b" * 32 + "/1-000000000000/psd.json", b"{}")
    Storage(old[0], blobs=first).sweep_blobs(0.0)
    assert fresh.get("scenario/" + "b" * 32 + "/1-000000000000/psd.json") == b"{}"


def test_a_flushed_redis_gets_the_running_identity_back_and_every_process_follows_the_stored_one(
        redis: Redis, tmp_path, monkeypatch):
    monkeypatch.setattr(DeploymentBlobs, "RECHECK_S", 0.0)
    api, worker = DeploymentBlobs(redis, "raildyn", str(tmp_path)), DeploymentBlobs(redis, "raildyn", str(tmp_path))
    first = api.url
    redis.flushdb()  # under the running service
    assert api.url == first and worker.url == first  # the API re-asserts before the worker makes a new one
    redis.delete("raildyn:deployment")
    other = DeploymentBlobs(redis, "raildyn", str(tmp_path)).url  # a new job comes first: a new identity...
    assert other != first and api.url == other and worker.url == other  # ...which the others follow
