"""Every class of bad input gets its status and an RFC 9457 problem naming the field and the reason."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from service.config import Settings

from .utils import free_port, short_scenario

PROBLEM = "application/problem+json"


def problem(r, status: int) -> dict:
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith(PROBLEM)
    body = r.json()
    assert body["status"] == status and body["title"] and body["detail"]
    return body


def track(**kw) -> dict:
    return {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22, **kw}


INVALID_SCENARIOS = [
    # (case, body, field named, words of the reason)
    ("unknown field", {**short_scenario(), "colour": "red"}, "colour", "extra"),
    ("misspelt track field", {**short_scenario(), "track": track(amplitude=1)}, "track.amplitude", "extra"),
    ("speed out of range", short_scenario(speed_kmh=900), "speed_kmh", "less than or equal to 400"),
    ("negative speed", short_scenario(speed_kmh=-1), "speed_kmh", "greater than or equal to 5"),
    ("speed not a number", short_scenario(speed_kmh="fast"), "speed_kmh", "number"),
    ("missing track", {"speed_kmh": 200}, "track", "required"),
    ("unknown track type", {"speed_kmh": 200, "track": {"type": "wavy"}}, "track", "harmonic"),
    ("amplitude too large", short_scenario(amplitude_mm=1000), "track.amplitude_mm", "100"),
    ("wavelength and frequency", {**short_scenario(), "track": track(frequency_hz=1.0)}, "track",
     "exactly one of wavelength_m or frequency_hz"),
    ("unknown model", short_scenario(models=["quantum"]), "models.0", "linear"),
    ("model twice", short_scenario(models=["linear", "linear"]), "models", "once"),
    ("unknown vehicle parameter", short_scenario(vehicle={"m_x": 1.0}), "vehicle", "m_x"),
    ("vehicle parameter negative", short_scenario(vehicle={"m_c": -5}), "vehicle", "m_c"),
    ("measured track unsorted", {"speed_kmh": 100, "track": {"type": "measured", "x_m": [0, 2, 1, 3],
                                                             "zeta_mm": [0, 1, 0, 1]}}, "track", "x_m"),
    ("measured lengths differ", {"speed_kmh": 100, "track": {"type": "measured", "x_m": [0, 1, 2, 3],
                                                             "zeta_mm": [0, 1, 0, 1, 0]}}, "track", "differ"),
    # a profile geometry's own reason, named without pydantic's union-branch labels
    ("geometry flanges without room", {**short_scenario(), "contact_geometry": {
        "track_gauge_mm": 1400, "flange_back_spacing_mm": 1390}}, "contact_geometry", "flanges need room"),
    ("geometry profile too short", {**short_scenario(), "contact_geometry": {
        "wheel_profile": {"y_mm": [3, 1, 2], "z_mm": [0, 0, 0]}}}, "contact_geometry.wheel_profile.y_mm",
     "at least 10"),
    ("geometry neither", {**short_scenario(), "contact_geometry": "papr"}, "contact_geometry", "paper"),
]


@pytest.mark.parametrize("case,body,field,reason", INVALID_SCENARIOS, ids=[c[0] for c in INVALID_SCENARIOS])
def test_invalid_scenario_is_422_naming_the_field(client, case, body, field, reason):
    p = problem(client.post("/scenarios", json=body), 422)
    fields = [e["field"] for e in p["errors"]]
    assert field in fields, p
    message = next(e["message"] for e in p["errors"] if e["field"] == field)
    assert reason.lower() in message.lower(), p
    assert field in p["detail"]
    # no location carries a union branch's label, and a geometry object is not told it should be "paper"
    assert not any("literal[" in f or "function-after" in f for f in fields), p
    if isinstance(body.get("contact_geometry"), dict):  # nor is a point table told it is no name, nor no CSV
        assert all(e["type"] not in ("literal_error", "missing") for e in p["errors"]), p


def test_malformed_json_is_400_with_the_position(client):
    p = problem(client.post("/scenarios", content=b'{"speed_kmh": 200,\n "track": }', headers={
        "content-type": "application/json"}), 400)
    assert "malformed JSON at line 2, column 11" in p["detail"], p


def test_nan_is_refused_naming_the_field(client):
    # Python's json (FastAPI's parser) reads NaN; the models refuse it where it stands
    body = b'{"speed_kmh": 100, "track": {"type": "measured", "x_m": [0, 1, 2, 3], "zeta_mm": [0, 1, NaN, 0]}}'
    p = problem(client.post("/scenarios", content=body, headers={"content-type": "application/json"}), 422)
    assert [e["field"] for e in p["errors"]] == ["track.zeta_mm.2"] and "finite" in p["errors"][0]["message"]


def test_invalid_scenario_in_batch_names_its_index(client):
    scenarios = [short_scenario(), short_scenario(speed_kmh=-3)]
    p = problem(client.post("/batches", json={"scenarios": scenarios}), 422)
    assert "scenarios.1.speed_kmh" in [e["field"] for e in p["errors"]]


def test_sweep_of_amplitudes_on_random_track_is_422(client):
    body = {"sweep": {"base": {"speed_kmh": 200, "track": {"type": "random"}}, "amplitudes_mm": [1, 2]}}
    p = problem(client.post("/batches", json=body), 422)
    assert p["errors"][0]["field"] == "sweep" and "amplitudes_mm" in p["errors"][0]["message"]


def test_samples_beyond_limit_is_413(client):
    p = problem(client.post("/scenarios", json=short_scenario(duration_s=3600, sample_rate_hz=1000)), 413)
    assert "duration_s x sample_rate_hz" in p["detail"] and "2000000" in p["detail"]


def test_measured_track_beyond_limit_is_413(client):
    from raildyn_core.schema.scenario import MAX_MEASURED_SAMPLES

    n = MAX_MEASURED_SAMPLES + 1
    body = {"speed_kmh": 100, "duration_s": 10,
            "track": {"type": "measured", "x_m": [0.1 * i for i in range(n)], "zeta_mm": [0.0] * n}}
    p = problem(client.post("/scenarios", json=body), 413)
    assert p["errors"][0]["field"] == "track" and str(MAX_MEASURED_SAMPLES) in p["detail"]


def test_batch_beyond_limit_is_413(client, settings: Settings):
    n = settings.max_batch_size + 1
    p = problem(client.post("/batches", json={"scenarios": [short_scenario(100 + i / 10) for i in range(n)]}), 413)
    assert "scenarios" in p["detail"] and str(settings.max_batch_size) in p["detail"]
    sweep = {"base": short_scenario(), "speeds_kmh": list(range(10, 21)), "amplitudes_mm": [0.1 * i for i in range(10)]}
    problem(client.post("/batches", json={"sweep": sweep}), 413)


UNKNOWN = "0123456789abcdef0123456789abcdef"


@pytest.mark.parametrize("path", [
    f"/scenarios/{UNKNOWN}", "/scenarios/nope/result", "/scenarios/nope/compare",
    "/scenarios/nope/timeseries", "/scenarios/nope/figures/acceleration.png", "/batches/nope",
    "/batches/nope/results", "/batches/nope/report", "/analysis/domain/nope", "/no/such/route",
    f"/batches/{UNKNOWN}", f"/analysis/domain/{UNKNOWN}",
])
def test_unknown_id_is_404(client, path):
    problem(client.get(path), 404)


def test_delete_unknown_is_404(client):
    problem(client.delete("/scenarios/nope"), 404)
    problem(client.delete("/batches/nope"), 404)


@pytest.mark.parametrize("suffix", [":result", ":timeseries", ":figures", ":ids", "*", "/../x", "%20"])
def test_key_like_ids_are_404_and_touch_nothing(client, redis, suffix):
    """Ids name Redis keys: only what the service issues (32 lower-case hex) may reach one."""
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    batch = client.post("/batches", json={"scenarios": [short_scenario()]}).json()
    before = {k: redis.type(k) for k in redis.keys("raildyn:*")}
    for method, path in [("GET", f"/scenarios/{sid}{suffix}"), ("DELETE", f"/scenarios/{sid}{suffix}"),
                         ("GET", f"/batches/{batch['id']}{suffix}"), ("DELETE", f"/batches/{batch['id']}{suffix}"),
                         ("GET", f"/scenarios/{sid.upper()}"), ("GET", f"/scenarios/{sid[:-1]}")]:
        r = client.request(method, path)
        assert r.status_code == 404, (method, path, r.status_code, r.text)
    assert {k: redis.type(k) for k in redis.keys("raildyn:*")} == before
    assert client.get(f"/batches/{batch['id']}").json()["total"] == 1


@pytest.mark.parametrize("method,path,allow", [
    ("PUT", "/scenarios", {"GET", "POST"}), ("PATCH", f"/scenarios/{UNKNOWN}", {"GET", "DELETE"}),
    ("POST", "/health", {"GET"}), ("DELETE", "/analysis/modes", {"GET", "POST"}),
    ("POST", f"/batches/{UNKNOWN}", {"GET", "DELETE"}),
])
def test_405_names_the_allowed_methods(client, method, path, allow):
    r = client.request(method, path)
    problem(r, 405)
    assert set(r.headers["allow"].split(", ")) == allow


def test_body_beyond_limit_is_413_before_parsing(settings):
    settings = settings.model_copy(update={"max_body_bytes": 4096})
    with TestClient(create_app(settings)) as c:
        big = b'{"scenarios": [' + b" " * 5000 + b"]}"  # valid JSON: only its size is wrong
        p = problem(c.post("/batches", content=big, headers={"content-type": "application/json"}), 413)
        assert "4096" in p["detail"]

        def chunks():  # no Content-Length: refused once past the limit
            yield b'{"scenarios": ['
            for _ in range(10):
                yield b" " * 1000
            yield b"]}"

        p = problem(c.post("/batches", content=chunks(), headers={"content-type": "application/json"}), 413)
        assert "4096" in p["detail"]
        assert c.post("/scenarios", json=short_scenario()).status_code == 202  # below it: served


def test_unknown_figure_is_404(client):
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    assert "acceleration" in problem(client.get(f"/scenarios/{sid}/figures/nothing.png"), 404)["detail"]


@pytest.mark.parametrize("path", ["/result", "/compare", "/timeseries", "/figures/acceleration.png"])
def test_not_finished_is_409(client, path):
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]  # no worker: stays queued
    assert "queued" in problem(client.get(f"/scenarios/{sid}{path}"), 409)["detail"]


def test_redis_unreachable_is_503():
    settings = Settings(redis_url=f"redis://127.0.0.1:{free_port()}/0", sweep_interval_s=3600)
    with TestClient(create_app(settings)) as c:
        h = c.get("/health")
        assert h.status_code == 503 and h.json()["redis"] == "unreachable"
        for r in (c.post("/scenarios", json=short_scenario()), c.get(f"/scenarios/{UNKNOWN}"),
                  c.post("/batches", json={"scenarios": [short_scenario()]})):
            p = problem(r, 503)
            assert "Redis" in p["detail"] and r.headers["retry-after"]
