"""contact_geometry through the service: the analyses answer on a profile pair and say where they
linearised; overrides the geometry replaces are 422s naming them."""

from __future__ import annotations

from .test_errors import problem
from .utils import poll_status, short_scenario


def test_modes_and_critical_speed_on_s1002_60e1_say_their_amplitude(client, workers):
    workers.start(1)  # both are queued jobs on a profile pair (service.deferred)
    r = client.post("/analysis/critical-speed", json={"contact_geometry": {"linearisation_amplitude_mm": 2.0}})
    assert r.status_code == 200, r.text
    doc = r.json()
    assert doc["linearisation"]["linearisation_amplitude_mm"] == 2.0
    paper = client.get("/analysis/critical-speed").json()
    assert "linearisation" not in paper or paper["linearisation"] is None
    assert doc["critical_speed_kmh"] != paper["critical_speed_kmh"]  # another geometry, another answer
    r = client.post("/analysis/modes", json={"speed_kmh": 150.0, "contact_geometry": {}})
    assert r.status_code == 200, r.text
    assert r.json()["linearisation"]["linearisation_amplitude_mm"] == 3.0


def test_overrides_with_a_profile_geometry_are_a_422_naming_them(client, workers):
    workers.start(1)  # the core refuses the override in the job; the route serves its 422
    p = problem(client.post("/analysis/critical-speed",
                            json={"vehicle": {"gamma_e": 0.2}, "contact_geometry": {}}), 422)
    assert "gamma_e" in p["detail"]
    body = short_scenario(models=["linear"], contact_geometry={}, vehicle={"rho_r": 0.25})
    p = problem(client.post("/scenarios", json=body), 422)
    assert "rho_r" in p["detail"] and "contact_geometry" in p["detail"]


def test_sensitivity_on_s1002_60e1_adds_the_geometry_and_refuses_replaced_overrides(client, workers):
    workers.start(1)  # a miss is computed by a queued job (service.deferred)
    r = client.post("/analysis/sensitivity", json={"contact_geometry": {}})
    assert r.status_code == 200, r.text
    doc = r.json()
    rows = {row["parameter"]: row for row in doc["rows"]}
    assert rows["contact_geometry.track_gauge_mm"]["critical_speed_derivative"] > 0  # wider: lower conicity
    assert "gamma_e" not in rows and doc["linearisation"]["linearisation_amplitude_mm"] == 3.0
    paper = client.post("/analysis/sensitivity", json={}).json()
    assert "gamma_e" in {row["parameter"] for row in paper["rows"]} and "linearisation" not in paper
    p = problem(client.post("/analysis/sensitivity", json={"vehicle": {"gamma_e": 0.2}, "contact_geometry": {}}),
                422)
    assert "gamma_e" in p["detail"] and [e["field"] for e in p["errors"]] == ["vehicle"]


def test_domain_on_s1002_60e1_runs_as_a_job_and_refuses_replaced_overrides(client, workers):
    request = {"speeds_kmh": [100], "track": {"type": "harmonic", "frequencies_hz": [0.78]}, "model": "linear",
               "contact_geometry": {"linearisation_amplitude_mm": 2.0}}
    p = problem(client.post("/analysis/domain", json={**request, "vehicle": {"sigma": 0.01}}), 422)
    assert "sigma" in p["detail"] and "vehicle" in [e["field"] for e in p["errors"]]
    r = client.post("/analysis/domain", json=request)
    assert r.status_code == 202, r.text
    workers.start(1)
    state = poll_status(client, f"/analysis/domain/{r.json()['id']}", 120)
    assert state["status"] == "finished", state
    (row,) = state["result"]["rows"]
    assert row["linearisation_amplitude_mm"] == 2.0 and row["max_valid_amplitude_mm"] > 0
    assert state["result"]["linearisation"]["linearisation_amplitude_mm"] == 2.0
    assert state["request"]["contact_geometry"]["linearisation_amplitude_mm"] == 2.0
