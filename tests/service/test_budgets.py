"""Work budgets that hold: what a run costs is known at submission (integration steps) and refused beyond
the budget; a job over its time-out fails with that reason while its worker stays usable; a healthy long
job is never taken as lost."""

from __future__ import annotations

import time

import pytest
from fastapi.testclient import TestClient

from app.main import create_app

from .test_errors import problem
from .utils import Workers, poll_status, short_scenario, wait_until

# the fast loop (-m "not slow") leaves these out: job time-outs that must expire: about 15 s
pytestmark = pytest.mark.slow


def long_run(duration_s: float, speed_kmh: float = 100.0) -> dict:
    return {"speed_kmh": speed_kmh, "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22},
            "models": ["nonlinear"], "duration_s": duration_s, "sample_rate_hz": 20}


def test_a_step_far_below_the_automatic_one_is_refused(client, redis):
    # the attack: 1e-6 s over 60 s ran ~136 s and 2.1 GB per attempt
    p = problem(client.post("/scenarios", json=short_scenario(duration_s=60, step_s=1e-6)), 422)
    assert [e["field"] for e in p["errors"]] == ["step_s"]
    assert "automatic step" in p["detail"] and "1e-06" in p["detail"]
    assert not redis.keys("raildyn:scenario:*")


def test_work_beyond_the_budget_is_refused_naming_estimate_and_limit(client, settings):
    # 200 km at 5 km/h: 40 h of track, 0.9e9 RK4 steps at 10 Hz (it was given a 231,632 s time-out)
    body = {"speed_kmh": 5, "track": {"type": "random", "length_m": 200_000}, "sample_rate_hz": 10}
    p = problem(client.post("/scenarios", json=body), 422)
    err = p["errors"][0]
    assert err["field"] == "duration_s" and err["type"] == "work_budget"
    assert f"limit of {settings.max_work_steps} steps" in err["message"]
    estimate = int(err["message"].split("work estimate ")[1].split()[0])
    assert estimate > settings.max_work_steps
    # the estimate is the steps the run takes: samples x substeps of each model
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import estimate_work

    assert estimate == estimate_work(Scenario.model_validate(body)).total_steps
    problem(client.post("/batches", json={"scenarios": [short_scenario(), body]}), 422)


def test_the_time_out_holds_inside_the_compiled_loop_and_the_worker_stays_usable(settings, workers_fast_timeout):
    client, workers = workers_fast_timeout
    (worker,) = workers.start(1)
    sid = client.post("/scenarios", json=long_run(3600)).json()["id"]  # ~10 s of RK4, time-out 2 s
    wait_until(lambda: client.get(f"/scenarios/{sid}").json()["status"] == "started", 60, what="the run")
    t0 = time.monotonic()
    state = poll_status(client, f"/scenarios/{sid}", 60)
    assert state["status"] == "failed", state
    assert state["error"] == "exceeded the job time-out of 2 s", state
    assert state["attempts"] == 1 and "lost" not in state["error"]
    assert time.monotonic() - t0 < 10  # RQ's signal acted on within a chunk, not after the run
    # the same worker process serves the next job
    assert worker.poll() is None
    nxt = client.post("/scenarios", json=short_scenario()).json()["id"]
    assert poll_status(client, f"/scenarios/{nxt}", 60)["status"] == "finished"
    assert worker.poll() is None


def test_a_healthy_long_job_is_not_taken_as_lost(settings, workers):
    # silence allowed 2 s, far less than the run: only RQ's heartbeat (worker process) keeps it alive
    s = settings.model_copy(update={"lost_after_s": 2.0})
    with TestClient(create_app(s)) as client:
        workers.start(1)
        sid = client.post("/scenarios", json=long_run(1200)).json()["id"]
        state = poll_status(client, f"/scenarios/{sid}", 120)
        assert state["status"] == "finished", state
        assert state["attempts"] == 1, state


@pytest.fixture
def workers_fast_timeout(settings):
    # job time-out = ceil(factor x estimate + margin) = 2 s for this run
    s = settings.model_copy(update={"job_timeout_factor": 1e-6, "job_timeout_margin_s": 1.5})
    w = Workers(s)
    with TestClient(create_app(s)) as c:
        yield c, w
    w.stop_all()
