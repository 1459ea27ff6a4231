"""contact_geometry through the service: the analyses answer on a profile pair and say where they
linearised; overrides the geometry replaces are 422s naming them."""

from __future__ import annotations

from .test_errors import problem
from .utils import short_scenario


def test_modes_and_critical_speed_on_s1002_60e1_say_their_amplitude(client, workers):
    workers.start(1)  # both are queued jobs on a profile pair (app.deferred)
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
