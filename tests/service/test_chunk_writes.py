"""What a chunk writes (``worker.chunks``): the result and PSD documents a single job would store, split from the
model without a JSON round trip, and the metrics of its runs counted in the round trips that finish them."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient
from redis import Redis

from app import chunking
from app.main import create_app
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate
from service.config import Settings
from service.storage.records import split_psd, split_psd_of

from .test_metrics import _blob_bytes_on_disk, scrape, value
from .utils import FAST, Workers, short_scenario, wait_until


def test_the_result_split_from_the_model_is_the_split_of_its_json():
    result = simulate(Scenario.model_validate({**short_scenario(), "models": ["linear", "nonlinear"]})).result
    assert all(m.psd is not None for m in result.models.values())
    bare, psd = split_psd_of(result)
    old_bare, old_psd = split_psd(result.model_dump_json())
    assert json.loads(bare) == json.loads(old_bare)  # the same numbers, each model's psd null
    assert psd is not None and json.loads(psd) == old_psd
    assert all(m.psd is not None for m in result.models.values())  # the result itself is left whole
    for m in result.models.values():
        m.psd = None
    assert split_psd_of(result) == (result.model_dump_json(), None)


@pytest.mark.slow  # a worker and a chunk of eight short runs: a few seconds
def test_a_chunk_counts_its_runs_and_bytes_and_serves_what_the_library_computes(redis: Redis, redis_url: str,
                                                                                tmp_path, monkeypatch):
    monkeypatch.setattr(chunking, "MIN_CHUNKS", 1)  # the API in this process: one chunk of all
    settings = Settings(redis_url=redis_url, blob_url=str(tmp_path / "blobs"), chunk_target_s=1000.0, **FAST)
    scenarios = [short_scenario(speed_kmh=150 + 5 * i) for i in range(8)]
    workers = Workers(settings)
    with TestClient(create_app(settings)) as client:
        r = client.post("/batches", json={"scenarios": scenarios})
        assert r.status_code == 202, r.text
        ids = r.json()["scenario_ids"]
        assert len({redis.hget(f"raildyn:scenario:{i}", "job_id") for i in ids}) == 1  # one chunk
        try:
            workers.start(1)
            wait_until(lambda: all(client.get(f"/scenarios/{i}").json()["status"] == "finished" for i in ids), 60,
                       0.2, what="the chunk to finish")
        finally:
            workers.stop_all()
        m = scrape(client)
        assert value(m, "raildyn_jobs_started_total", kind="scenario") == len(ids)
        assert value(m, "raildyn_blob_bytes_written_total") == _blob_bytes_on_disk(settings.blob_url) > 0
        for sid, sc in zip(ids[:2], scenarios, strict=False):
            lib = simulate(Scenario.model_validate(sc)).result
            served = client.get(f"/scenarios/{sid}/psd").json()
            assert served == {name: json.loads(m.psd.model_dump_json()) for name, m in lib.models.items()}
            doc = client.get(f"/scenarios/{sid}").json()["result"]
            for name, model in lib.models.items():
                assert doc["models"][name]["acceleration"] == json.loads(model.model_dump_json())["acceleration"]
