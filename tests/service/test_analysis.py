"""The vehicle and the linear-model analyses: direct calls (vehicle, modes), the critical speed from a
cache a job fills, and the applicability domain as a job."""

from __future__ import annotations

import math

import pytest
from redis import Redis

from .utils import poll_status


def test_default_vehicle_has_units_and_derived_quantities(client):
    body = client.get("/vehicle/default").json()
    assert body["parameters"]["m_c"] == {"value": 34000.0, "unit": "kg"}
    assert body["parameters"]["k_yc"]["unit"] == "N/m"
    assert body["derived"]["gamma_e"] == body["parameters"]["gamma_e"]["value"]
    assert body["derived"]["Q_w_n"] > 0


def test_vehicle_overrides_change_derived_quantities(client):
    base = client.get("/vehicle/default").json()["derived"]["kinematic_wavelength_m"]
    body = client.post("/vehicle", json={"vehicle": {"gamma_e": 4 * 0.1237}}).json()
    assert body["parameters"]["gamma_e"]["value"] == 4 * 0.1237
    assert math.isclose(body["derived"]["kinematic_wavelength_m"], base / 2)  # Klingel: 1 / sqrt(gamma_e)
    r = client.post("/vehicle", json={"vehicle": {"not_a_symbol": 1}})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "vehicle"
    assert "not_a_symbol" in r.json()["errors"][0]["message"]


def test_modes_include_the_carbody_modes(client):
    body = client.get("/analysis/modes", params={"speed_kmh": 200}).json()
    assert body["speed_kmh"] == 200
    labels = [m["label"] for m in body["modes"]]
    assert sum("carbody" in label for label in labels) >= 3, labels
    assert all(m["frequency_hz"] >= 0 for m in body["modes"])
    posted = client.post("/analysis/modes", json={"speed_kmh": 200}).json()
    assert posted == body
    assert client.get("/analysis/modes", params={"speed_kmh": 0}).status_code == 422


def test_critical_speed_is_cached_per_vehicle(client, redis: Redis, workers):
    workers.start(1)  # a miss is computed by a queued job (service.deferred)
    first = client.get("/analysis/critical-speed").json()
    assert 100 < first["critical_speed_kmh"] < 600
    assert redis.keys("raildyn:cache:critical-speed:*")
    assert client.post("/analysis/critical-speed", json={}).json() == first
    stiffer = client.post("/analysis/critical-speed", json={"vehicle": {"gamma_e": 0.2}}).json()
    assert stiffer["critical_speed_kmh"] != first["critical_speed_kmh"]
    assert len(redis.keys("raildyn:cache:critical-speed:*")) == 2


@pytest.mark.slow  # about 2 s
def test_domain_runs_as_a_job(client, workers):
    request = {"speeds_kmh": [200], "track": {"type": "harmonic", "frequencies_hz": [0.78]}}
    r = client.post("/analysis/domain", json=request)
    assert r.status_code == 202, r.text
    accepted = r.json()
    assert r.headers["location"].endswith(f"/analysis/domain/{accepted['id']}")
    assert client.post("/analysis/domain", json=request).json()["deduplicated"]
    workers.start(1)
    state = poll_status(client, f"/analysis/domain/{accepted['id']}", 120)
    assert state["status"] == "finished", state
    (row,) = state["result"]["rows"]
    assert row["speed_kmh"] == 200 and row["frequency_hz"] == 0.78
    assert row["max_valid_amplitude_mm"] > 0
    assert client.delete(f"/analysis/domain/{accepted['id']}").status_code == 204
    assert client.get(f"/analysis/domain/{accepted['id']}").status_code == 404


def test_invalid_domain_request_is_422(client):
    r = client.post("/analysis/domain", json={"speeds_kmh": [], "track": {"type": "harmonic"}})
    assert r.status_code == 422
    assert "speeds_kmh" in [e["field"] for e in r.json()["errors"]]
