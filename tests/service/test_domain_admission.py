"""A domain analysis is admitted on the work of the runs it will make, as a scenario is (app.tasks)."""

from __future__ import annotations

from .test_errors import problem

DOMAIN = {"speeds_kmh": [100.0], "track": {"type": "harmonic", "frequencies_hz": [1.0]}}


def test_a_domain_whose_runs_exceed_the_work_budget_is_refused(client, redis, settings):
    # each parameter in its range, but a near-massless wheelset yaw asks for an absurdly small RK4 step
    p = problem(client.post("/analysis/domain", json={**DOMAIN, "vehicle": {"J_yw": 1e-12}}), 422)
    err = p["errors"][0]
    assert err["field"] == "vehicle" and err["type"] == "work_budget"
    assert f"limit of {settings.max_work_steps} steps" in err["message"]
    assert int(err["message"].split("takes ")[1].split()[0]) > settings.max_work_steps
    assert not redis.keys("raildyn:domain:*")


def test_a_vehicle_without_a_meaningful_linear_model_is_refused(client):
    p = problem(client.post("/analysis/domain", json={**DOMAIN, "vehicle": {"b_b": 1e300}}), 422)
    assert p["errors"][0]["field"] == "vehicle" and "no meaningful linear model" in p["errors"][0]["message"]


def test_an_ordinary_domain_is_accepted(client, redis):
    assert client.post("/analysis/domain", json=DOMAIN).status_code == 202
    assert redis.keys("raildyn:domain:*")  # the pattern the refusals above find empty
