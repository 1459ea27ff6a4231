"""The API's answer to the core's error kinds on a synchronous route (/analysis/stochastic), and a failed
job's kind and time (``failure_kind``, ``failure_t_s``) beside its message."""

from __future__ import annotations

import re

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from raildyn_core.analysis.stochastic import StochasticRequest
from raildyn_core.errors import NonFiniteError
from raildyn_core.schema.scenario import fingerprint
from service.deferred import fill

from .utils import Workers, poll_status

BASE = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1", "length_m": 4500}}


def test_a_numerical_failure_is_a_500_problem_not_a_422(client, monkeypatch, settings):
    import raildyn_core.analysis.stochastic as spectral

    def fails(_scenario):
        raise NonFiniteError("the spectral integral is not finite", t_s=None)

    # the job's work (what worker.analyses runs) done here, where the core can be made to fail
    monkeypatch.setattr(spectral, "stochastic", fails)
    request = StochasticRequest.model_validate(BASE)
    store = client.app.state.tasks.store
    key = fingerprint(request.model_dump(mode="json"))
    assert fill(store, "stochastic", key, request.model_dump_json()) == "failed"
    r = client.post("/analysis/stochastic", json=BASE)
    assert r.status_code == 500, r.text
    body = r.json()
    assert r.headers["content-type"].startswith("application/problem+json")
    assert body["status"] == 500 and "non_finite" in body["detail"] and "spectral integral" in body["detail"]


def test_a_speed_above_the_critical_speed_stays_a_422_naming_the_field(client, workers):
    workers.start(1)  # the core refuses the speed in the job; the route serves its 422
    r = client.post("/analysis/stochastic", json={**BASE, "speed_kmh": 300})
    assert r.status_code == 422 and "unstable" in r.text
    assert r.json()["errors"][0]["field"] == "speed_kmh"


# ---------------------------------------------------------------- failures of a worker's run


@pytest.mark.slow  # a worker started: about 2 s
def test_a_numerical_failure_in_a_worker_stores_its_kind_and_time_beside_the_message(client, workers):
    # a 25 mm isolated defect at 200 km/h unloads a wheel (tests/test_simulate.py) within 0.3 s
    workers.start(1)
    body = {"speed_kmh": 200, "track": {"type": "isolated", "amplitude_mm": 25.0}, "models": ["nonlinear"],
            "duration_s": 2, "sample_rate_hz": 100}
    r = client.post("/scenarios", json=body)
    assert r.status_code == 202, r.text
    sid = r.json()["id"]
    state = poll_status(client, f"/scenarios/{sid}", 120)
    assert state["status"] == "failed", state
    assert state["failure_kind"] == "wheel_lift", state
    # the message is unchanged and names the same time, to its printed millisecond
    assert state["error"].startswith("non-linear model failed at t = ") and "wheel unloaded" in state["error"]
    printed = float(re.search(r"at t = ([0-9.]+) s", state["error"]).group(1))
    assert 0 < state["failure_t_s"] < 2 and state["failure_t_s"] == pytest.approx(printed, abs=5e-4)
    again = client.get(f"/scenarios/{sid}").json()  # the cached document says the same
    assert (again["failure_kind"], again["failure_t_s"]) == ("wheel_lift", state["failure_t_s"])


@pytest.mark.slow  # a job time-out that must expire: about 5 s
def test_a_job_over_its_time_out_reports_the_kind_timeout_without_a_time(settings):
    # job time-out = ceil(factor x estimate + margin) = 2 s for this run of ~10 s (tests/service/test_budgets.py)
    s = settings.model_copy(update={"job_timeout_factor": 1e-6, "job_timeout_margin_s": 1.5})
    w = Workers(s)
    try:
        with TestClient(create_app(s)) as c:
            w.start(1)
            body = {"speed_kmh": 100, "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22},
                    "models": ["nonlinear"], "duration_s": 3600, "sample_rate_hz": 20}
            sid = c.post("/scenarios", json=body).json()["id"]
            state = poll_status(c, f"/scenarios/{sid}", 60)
    finally:
        w.stop_all()
    assert state["status"] == "failed" and state["error"] == "exceeded the job time-out of 2 s", state
    assert (state["failure_kind"], state["failure_t_s"]) == ("timeout", None)
