"""Sensitivities over HTTP (synchronous, from a cache a job fills) and the figure of a finished domain analysis."""

from __future__ import annotations

import pytest
from redis import Redis

from .utils import poll_status


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_sensitivity_is_served_ranked_and_cached(client, redis: Redis, workers):
    workers.start(1)  # a miss is computed by a queued job (service.deferred)
    r = client.get("/analysis/sensitivity", params={"speed_kmh": 160})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["speed_kmh"] == 160 and 250 < body["critical_speed_kmh"] < 260
    e = [abs(row["critical_speed_elasticity"]) for row in body["rows"]]
    assert e == sorted(e, reverse=True) and body["rows"][0]["parameter"] == "a_b"
    assert body["comfort"]["a_wd_rms_ms2"] > 0 and body["comfort_ranking"]
    assert len(redis.keys("raildyn:cache:sensitivity:*")) == 1
    assert client.post("/analysis/sensitivity", json={"speed_kmh": 160}).json() == body  # same cache entry
    assert len(redis.keys("raildyn:cache:sensitivity:*")) == 1
    # a stiffer primary lateral suspension raises the critical speed (elasticity of k_yb > 0)
    stiff = client.post("/analysis/sensitivity", json={"vehicle": {"k_yb": 3.0e6}, "speed_kmh": 160}).json()
    assert stiff["critical_speed_kmh"] > body["critical_speed_kmh"]


def test_sensitivity_refuses_bad_input_naming_the_field(client):
    r = client.post("/analysis/sensitivity", json={"vehicle": {"no_such": 1.0}})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "vehicle"
    r = client.post("/analysis/sensitivity", json={"speed_kmh": -1})
    assert r.status_code == 422 and "speed_kmh" in r.json()["errors"][0]["field"]
    assert client.get("/analysis/sensitivity", params={"speed_kmh": 1e4}).status_code == 422
    assert client.post("/analysis/sensitivity", json={"colour": "red"}).status_code == 422


@pytest.mark.slow  # about 2 s
def test_tornado_figure(client, workers):
    workers.start(1)
    r = client.get("/analysis/sensitivity/tornado.png")
    assert r.status_code == 200 and r.headers["content-type"] == "image/png" and r.content[:4] == b"\x89PNG"
    r = client.post("/analysis/sensitivity/tornado.svg", json={"vehicle": {"k_yb": 3.0e6}})
    assert r.status_code == 200 and r.headers["content-type"].startswith("image/svg+xml") and b"<svg" in r.content
    assert client.get("/analysis/sensitivity/tornado.gif").status_code == 422


@pytest.mark.slow  # a domain analysis run by a worker: about 2 s
def test_domain_figure_of_a_finished_analysis(client, workers):
    request = {"speeds_kmh": [100, 200], "track": {"type": "harmonic", "wavelengths_m": [40.0]}, "model": "linear"}
    accepted = client.post("/analysis/domain", json=request).json()
    path = f"/analysis/domain/{accepted['id']}"
    assert client.get(f"{path}/figure.png").status_code == 409  # queued, no worker yet
    workers.start(1)
    state = poll_status(client, path, 120)
    assert state["status"] == "finished", state
    row = state["result"]["rows"][0]
    # the rows carry their physical context and the UIC 518 comparison
    assert row["secondary_stroke_at_limit_mm"] > 0 and row["uic518_qn1_limit_mm"] == 8.0
    assert isinstance(row["valid_for_qn1"], bool)
    for fmt, media in (("png", "image/png"), ("svg", "image/svg+xml")):
        r = client.get(f"{path}/figure.{fmt}")
        assert r.status_code == 200 and r.headers["content-type"].startswith(media)
    assert client.get("/analysis/domain/nope/figure.png").status_code == 404
