"""The failure fields where the routes build them: a batch's table rows and a domain analysis's status."""

from __future__ import annotations

import csv
import io

import pytest

from service.storage import FailureKind

from .utils import poll_status, short_scenario

WHEEL_LIFT = {"speed_kmh": 200, "track": {"type": "isolated", "amplitude_mm": 25.0}, "models": ["nonlinear"],
              "duration_s": 2, "sample_rate_hz": 100}


@pytest.mark.slow  # a worker and two runs: about 3 s
def test_a_batch_row_names_the_kind_of_its_failure(client, workers):
    workers.start(1)
    r = client.post("/batches", json={"scenarios": [short_scenario(), WHEEL_LIFT]})
    assert r.status_code == 202, r.text
    bid = r.json()["id"]
    state = poll_status(client, f"/batches/{bid}", 120)
    assert (state["finished"], state["failed"]) == (1, 1), state
    ok, failed = state["results"]
    assert (ok["failure_kind"], ok["error"]) == (None, None)
    assert failed["failure_kind"] == "wheel_lift" and "wheel unloaded" in failed["error"]
    assert [row["failure_kind"] for row in client.get(f"/batches/{bid}/results").json()] == [None, "wheel_lift"]
    rows = list(csv.DictReader(io.StringIO(client.get(f"/batches/{bid}/results", params={"format": "csv"}).text)))
    assert [row["failure_kind"] for row in rows] == ["", "wheel_lift"]


def test_a_failed_domain_analysis_has_the_fields(client):
    request = {"speeds_kmh": [200], "track": {"type": "harmonic", "frequencies_hz": [0.78]}}
    aid = client.post("/analysis/domain", json=request).json()["id"]
    store = client.app.state.tasks.store
    assert store.fail("domain", aid, "exceeded the job time-out of 9 s", failure_kind=FailureKind.TIMEOUT)
    state = client.get(f"/analysis/domain/{aid}").json()
    assert (state["status"], state["failure_kind"], state["failure_t_s"]) == ("failed", "timeout", None)
