"""The blob store over the S3 protocol, end to end: moto's standalone S3 server on a free port (this
module's own), the API and real workers with ``RAILDYN_BLOB_URL=s3://bucket/prefix`` and the standard
``AWS_ENDPOINT_URL`` / ``AWS_ACCESS_KEY_ID`` / ``AWS_SECRET_ACCESS_KEY``. A scenario and a batch finish,
their time series, figures and report come back from the bucket, the objects are where ``service.storage``
says, DELETE and the orphan sweep remove them; the server paused (SIGSTOP) mid-batch fails nothing."""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient
from prometheus_client.parser import text_string_to_metric_families

from app.main import create_app
from service.config import Settings
from tests.s3_server import S3Server

from .utils import FAST, Workers, poll_status, short_scenario, wait_until

pytestmark = pytest.mark.slow  # an S3 server, workers and runs: about 50 s on a loaded machine


@pytest.fixture(scope="module")
def s3() -> Iterator[S3Server]:
    pytest.importorskip("s3fs")
    server = S3Server()
    server.start()
    saved = {k: os.environ.get(k) for k in server.env}
    os.environ.update(server.env)  # the API here and the workers (they inherit the environment)
    yield server
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    server.stop()


@pytest.fixture
def s3_settings(s3: S3Server, redis, redis_url: str) -> Settings:
    prefix = f"deploy-{uuid.uuid4().hex[:8]}"  # each test its own prefix in the one bucket
    return Settings(redis_url=redis_url, blob_url=f"s3://{s3.bucket}/{prefix}", max_batch_size=100, **FAST)


def _prefix(settings: Settings) -> str:
    """The deployment's folder in the bucket: the URL's prefix, then its namespace (service.deployment)."""
    from redis import Redis

    from service.deployment import deployment_identity

    namespace = deployment_identity(Redis.from_url(settings.redis_url), settings.key_prefix)["namespace"]
    return settings.blob_url.split("/", 3)[3] + "/" + (namespace + "/" if namespace else "")


def _blob_bytes_written(c: TestClient) -> float:
    for family in text_string_to_metric_families(c.get("/metrics").text):
        for s in family.samples:
            if s.name == "raildyn_blob_bytes_written_total":
                return s.value
    raise AssertionError("no raildyn_blob_bytes_written_total")


def test_a_scenario_and_a_batch_through_s3_and_their_removal(s3, s3_settings):
    w = Workers(s3_settings)
    try:
        with TestClient(create_app(s3_settings)) as c:
            prefix = _prefix(s3_settings)
            w.start(1)
            sid = c.post("/scenarios", json=short_scenario()).json()["id"]
            assert poll_status(c, f"/scenarios/{sid}", 120)["status"] == "finished"
            series = c.get(f"/scenarios/{sid}/timeseries", params={"model": "linear"}).json()
            t = np.asarray(series["columns"]["t_s"])  # 2 s at 100 Hz, read back from the bucket
            assert len(t) == 201 and t[-1] == pytest.approx(2.0)
            png = c.get(f"/scenarios/{sid}/figures/compare.png")
            assert png.status_code == 200 and png.content.startswith(b"\x89PNG")
            assert c.get(f"/scenarios/{sid}/psd").status_code == 200
            mine = s3.objects(f"{prefix}scenario/{sid}/")
            names = {k[len(prefix):].split("/", 3)[3] for k in mine}  # past prefix, scenario/{id}/{token}/
            assert {"timeseries/linear.npz", "timeseries/nonlinear.npz", "psd.json"} <= names
            assert any(n.startswith("figures/compare") for n in names)

            batch = c.post("/batches", json={"title": "s3", "scenarios": [
                short_scenario(v, models=["linear"]) for v in (120, 160, 200)]}).json()
            state = poll_status(c, f"/batches/{batch['id']}?include_results=false", 120, until=("finished",))
            assert (state["finished"], state["failed"]) == (3, 0)
            report = c.get(f"/batches/{batch['id']}/report")
            assert report.status_code == 200 and "<html" in report.text.lower()
            reports = s3.objects(f"{prefix}batch/{batch['id']}/")
            assert len(reports) == 1 and next(iter(reports)).rsplit("/", 1)[1].startswith("report-")
            # every byte counted as written is in the bucket (nothing was removed yet)
            runs = {k: n for k, n in s3.objects(prefix).items() if not k.endswith("/deployment.json")}  # its label
            assert _blob_bytes_written(c) == sum(runs.values()) > 0

            assert c.delete(f"/scenarios/{sid}").status_code == 204
            assert s3.objects(f"{prefix}scenario/{sid}/") == {}
            assert all(s3.objects(f"{prefix}scenario/{i}/") for i in batch["scenario_ids"])  # untouched
            assert c.delete(f"/batches/{batch['id']}").status_code == 204
            assert s3.objects(f"{prefix}batch/") == {}  # its report went with it
            # an orphan run folder (a worker killed between its writes and its finish) and the report of a
            # batch that is gone (an API killed mid-delete) go with the sweep, once older than the grace
            ghost = f"{prefix}scenario/{'e' * 32}/{int((time.time() - 7200) * 1000):x}-0123456789ab/psd.json"
            ghost_report = f"{prefix}batch/{'f' * 32}/report-3-0-0.html"
            for key in (ghost, ghost_report):
                s3.client().put_object(Bucket=s3.bucket, Key=key, Body=b"{}")
            store = c.app.state.tasks.store  # type: ignore[attr-defined]
            assert store.sweep_blobs(3600.0) == 2
            left = s3.objects(prefix)
            assert ghost not in left and not any("/batch/" in f"/{k}" for k in left)
            rel = {k[len(prefix):] for k in left} - {"deployment.json"}  # the deployment's label stays
            assert {k.split("/")[1] for k in rel} == set(batch["scenario_ids"])  # the batch's runs stay
    finally:
        w.stop_all()


def test_the_store_paused_mid_batch_fails_nothing(s3, s3_settings):
    # runs of about 0.5 s each (the non-linear model over 600 s of track): a batch of milliseconds-long runs
    # could finish whole between the poll that saw two finished and the pause (it did, in CI)
    n = 8
    w = Workers(s3_settings)
    try:
        with TestClient(create_app(s3_settings)) as c:
            batch = c.post("/batches", json={"title": "paused", "scenarios": [
                short_scenario(60 + 10 * i, models=["linear", "nonlinear"], duration_s=600, sample_rate_hz=10)
                for i in range(n)]}).json()
            w.start(2)
            path = f"/batches/{batch['id']}?include_results=false"
            wait_until(lambda: c.get(path).json()["finished"] >= 2, 120, what="two scenarios finished")
            s3.pause()
            try:
                paused_at = c.get(path).json()
                assert paused_at["finished"] < n  # the pause is mid-batch: runs are left to store
                time.sleep(5.0)
            finally:
                s3.resume()
            state = poll_status(c, path, 180, until=("finished",))
            assert (state["finished"], state["failed"]) == (n, 0), state
            # each run's data is whole in the bucket and comes back
            for sid in batch["scenario_ids"]:
                r = c.get(f"/scenarios/{sid}/timeseries", params={"model": "linear"})
                assert r.status_code == 200 and r.json()["total_samples"] == 6001
    finally:
        w.stop_all()
