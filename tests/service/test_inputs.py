"""Inputs checked at the door: what would fail later (or encode as a non-finite number) is refused with a
422 naming the field, before anything is stored or queued."""

from __future__ import annotations

import pytest

from raildyn_core.schema.scenario import MIN_WAVELENGTH_M

from .test_errors import problem
from .utils import short_scenario


def fields(p: dict) -> list[str]:
    return [e["field"] for e in p["errors"]]


@pytest.mark.parametrize("track,field", [
    ({"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 5e-324}, "track.wavelength_m"),
    ({"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 0.1}, "track.wavelength_m"),  # 556 Hz at 200 km/h
    ({"type": "harmonic", "amplitude_mm": 0.5, "frequency_hz": 5e-324}, "track.frequency_hz"),
])
def test_harmonic_track_beyond_physical_range_is_422(client, redis, track, field):
    body = {**short_scenario(), "track": track}
    p = problem(client.post("/scenarios", json=body), 422)
    assert fields(p) == [field], p
    p = problem(client.post("/batches", json={"scenarios": [short_scenario(), body]}), 422)
    assert fields(p) == [f"scenarios.1.{field}"], p
    assert redis.keys("raildyn:*") == [b"raildyn:deployment"]  # nothing stored (the identity: service.deployment)


def test_harmonic_track_at_its_limits_is_served_with_finite_numbers(client):
    # the shortest wavelength the schema allows (46 Hz at 200 km/h): accepted, and the batch table encodes
    # its frequency
    body = {**short_scenario(), "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": MIN_WAVELENGTH_M}}
    r = client.post("/batches", json={"scenarios": [body]})
    assert r.status_code == 202, r.text
    assert client.get(f"/batches/{r.json()['id']}").status_code == 200


@pytest.mark.parametrize("raw,field", [
    (b'{"speed_kmh": Infinity, "track": {"type": "isolated", "amplitude_mm": 1}}', "speed_kmh"),
    (b'{"speed_kmh": 100, "track": {"type": "isolated", "amplitude_mm": NaN}}', "track.amplitude_mm"),
    (b'{"speed_kmh": 100, "track": {"type": "measured", "x_m": [0, 1, 2, Infinity], "zeta_mm": [0, 1, 0, 1]}}',
     "track.x_m.3"),
    (b'{"speed_kmh": 100, "track": {"type": "measured", "x_m": [0, 1, 2, 3], "zeta_mm": [0, 1, 0, 1e300]}}',
     "track.zeta_mm.3"),
])
def test_non_finite_or_unphysical_samples_are_422(client, raw, field):
    p = problem(client.post("/scenarios", content=raw, headers={"content-type": "application/json"}), 422)
    assert field in fields(p), p


def test_sample_rate_must_exceed_the_comfort_filters_band(client):
    p = problem(client.post("/scenarios", json=short_scenario(sample_rate_hz=8)), 422)
    assert fields(p) == ["sample_rate_hz"] and "8" in p["errors"][0]["message"]
    assert client.post("/scenarios", json=short_scenario(sample_rate_hz=10)).status_code == 202


@pytest.mark.parametrize("speeds,field", [([1e-320], "speeds_kmh.0"), ([100, 4.9], "speeds_kmh.1"),
                                          ([100, 401], "speeds_kmh.1")])
def test_domain_speeds_have_the_scenario_bounds(client, speeds, field):
    body = {"speeds_kmh": speeds, "track": {"type": "harmonic", "frequencies_hz": [1.0]}}
    p = problem(client.post("/analysis/domain", json=body), 422)
    assert fields(p) == [field], p


def test_domain_wavelengths_beyond_range_are_422(client):
    body = {"speeds_kmh": [100], "track": {"type": "harmonic", "wavelengths_m": [50, 5e-324]}}
    p = problem(client.post("/analysis/domain", json=body), 422)
    # the field bound (raildyn_core.schema.scenario.MIN_WAVELENGTH_M) names the item
    assert fields(p) == ["track.wavelengths_m.1"] and f"{MIN_WAVELENGTH_M:g}" in p["detail"], p


def test_linear_run_above_the_critical_speed_is_refused_at_submission(client, redis, workers):
    workers.start(1)  # the critical speed on a miss is a queued job's (service.deferred)
    vcr = client.get("/analysis/critical-speed").json()["critical_speed_kmh"]
    above = min(400.0, vcr + 20)
    for models in (["linear"], ["linear", "nonlinear"]):
        p = problem(client.post("/scenarios", json=short_scenario(above, models=models)), 422)
        assert fields(p) == ["models"], p
        assert f"{vcr:.1f} km/h" in p["detail"] and '"models": ["nonlinear"]' in p["detail"], p
    assert not redis.keys("raildyn:scenario:*")
    # the non-linear model alone is what can run there, and just below it the linear one is accepted
    assert client.post("/scenarios", json=short_scenario(above, models=["nonlinear"])).status_code == 202
    assert client.post("/scenarios", json=short_scenario(vcr - 5, models=["linear"])).status_code == 202


def test_a_refusal_at_submission_names_the_batch_scenario(client):
    bad = short_scenario(duration_s=60, step_s=1e-6)
    p = problem(client.post("/batches", json={"scenarios": [short_scenario(), bad]}), 422)
    assert fields(p) == ["scenarios.1.step_s"], p


@pytest.mark.parametrize("url, unknown", [("/analysis/modes?speed_kmh=150&sped_kmh=3", "sped_kmh"),
                                          ("/scenarios?limit=5&limt=5", "limt")])
def test_an_undeclared_query_parameter_is_422_naming_it(client, url, unknown):
    # ignored, a misspelt speed_kmh would answer for the default speed without a word
    p = problem(client.get(url), 422)
    assert [e["field"] for e in p["errors"]] == [unknown] and unknown in p["detail"]
    assert client.get(url.split("&")[0]).status_code == 200  # the same request without it
