"""The API's answer to the core's error kinds on a synchronous route (/analysis/stochastic)."""

from __future__ import annotations

from raildyn_core.errors import NonFiniteError

BASE = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1", "length_m": 4500}}


def test_a_numerical_failure_is_a_500_problem_not_a_422(client, monkeypatch):
    import raildyn_core.analysis.stochastic as spectral

    def fails(_scenario):
        raise NonFiniteError("the spectral integral is not finite", t_s=None)

    monkeypatch.setattr(spectral, "stochastic", fails)
    r = client.post("/analysis/stochastic", json=BASE)
    assert r.status_code == 500, r.text
    body = r.json()
    assert r.headers["content-type"].startswith("application/problem+json")
    assert body["status"] == 500 and "non_finite" in body["detail"] and "spectral integral" in body["detail"]


def test_a_speed_above_the_critical_speed_stays_a_422_naming_the_field(client):
    r = client.post("/analysis/stochastic", json={**BASE, "speed_kmh": 300})
    assert r.status_code == 422 and "unstable" in r.text
    assert r.json()["errors"][0]["field"] == "speed_kmh"
