"""Stored tracks (issue 26): POST /tracks, per-key records, scenarios by track_id, refusals, DELETE 409."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient
from redis import Redis

from .conftest import KEY_A, KEY_B
from .test_errors import problem
from .test_owners import As

GAUGE = 1435.0


def recording(length_m: float = 400.0, step_m: float = 0.5, amp_mm: float = 1.0, lam_m: float = 40.0) -> str:
    """Chainage in km, each rail's lateral position in mm (centreline +- half the gauge)."""
    x = np.arange(0.0, length_m + 1e-9, step_m)
    z = amp_mm * np.cos(2 * np.pi * x / lam_m)
    rows = [f"{a / 1000:.7f};{b + GAUGE / 2:.5f};{b - GAUGE / 2:.5f}" for a, b in zip(x, z, strict=True)]
    return "km;left_mm;right_mm\n" + "\n".join(rows) + "\n"


def upload_body(text: str, **kw) -> dict:
    return {"name": "km 12", "csv": text, "delimiter": ";", "chainage_column": "km", "chainage_unit": "km",
            "alignment_columns": ["left_mm", "right_mm"], "alignment_unit": "mm"} | kw


def track_keys(redis: Redis) -> set[bytes]:
    return set(redis.scan_iter(match="*track*"))


def test_upload_dedup_per_key_get_list(keyed: TestClient):
    a, b = As(keyed, KEY_A), As(keyed, KEY_B)
    r = a.post("/tracks", json=upload_body(recording()))
    assert r.status_code == 201, r.text
    doc = r.json()
    assert doc["length_m"] == pytest.approx(400.0) and doc["step_m"] == pytest.approx(0.5)
    assert doc["quality"]["section_m"] == 200.0 and len(doc["quality"]["sections"]) == 2
    assert not doc["deduplicated"]
    again = a.post("/tracks", json=upload_body(recording(), name="renamed"))
    assert again.status_code == 201 and again.json()["id"] == doc["id"] and again.json()["deduplicated"]
    other = b.post("/tracks", json=upload_body(recording()))
    assert other.json()["id"] != doc["id"]  # two keys, two records
    assert problem(b.get(f"/tracks/{doc['id']}"), 404)
    got = a.get(f"/tracks/{doc['id']}?samples=true").json()
    assert got["samples"] == len(got["track"]["x_m"]) == 801
    assert [t["id"] for t in a.get("/tracks").json()["tracks"]] == [doc["id"]]
    # a 40 m wave of 1 mm lies outside D1 (3-25 m): QN1 at every speed
    v = a.get(f"/tracks/{doc['id']}?speed_kmh=250").json()["verdict"]
    assert v["quality"] == "QN1" and len(v["per_section"]) == 2


def test_scenario_by_track_id_is_the_inline_scenario_and_delete_waits(keyed: TestClient, redis: Redis):
    a = As(keyed, KEY_A)
    doc = a.post("/tracks", json=upload_body(recording())).json()
    samples = a.get(f"/tracks/{doc['id']}?samples=true").json()["track"]
    base = {"speed_kmh": 120, "models": ["linear"], "duration_s": 3, "sample_rate_hz": 100}
    by_id = a.post("/scenarios", json=base | {"track": {"type": "measured", "track_id": doc["id"]}})
    assert by_id.status_code == 202, by_id.text
    inline = a.post("/scenarios", json=base | {"track": samples})
    assert inline.json()["id"] == by_id.json()["id"] and inline.json()["deduplicated"]  # one computation
    # the record keeps the reference, not the 801 samples
    request = redis.hget(f"raildyn:scenario:{by_id.json()['id']}", "request")
    assert request is not None and len(request) < 1000 and doc["id"].encode() in request and b"x_m" not in request
    assert a.get(f"/scenarios/{by_id.json()['id']}").json()["scenario"]["track"] == {
        "type": "measured", "track_id": doc["id"]}
    # no worker runs here: the scenario stays queued, so the track cannot go
    r = a.delete(f"/tracks/{doc['id']}")
    assert "queued or running" in problem(r, 409)["detail"]
    assert a.delete(f"/scenarios/{by_id.json()['id']}").status_code == 204
    assert a.delete(f"/tracks/{doc['id']}").status_code == 204
    assert problem(a.get(f"/tracks/{doc['id']}"), 404)
    # a batch refers to the track by id; an unknown id names the scenario's field
    doc = a.post("/tracks", json=upload_body(recording())).json()
    r = a.post("/batches", json={"scenarios": [base | {"track": {"type": "measured", "track_id": doc["id"]}}] * 2})
    assert r.status_code == 202, r.text
    harmonic = base | {"track": {"type": "harmonic", "amplitude_mm": 1.0, "wavelength_m": 40.0}}
    unknown = base | {"track": {"type": "measured", "track_id": "ab" * 16}}
    r = a.post("/batches", json={"scenarios": [harmonic, unknown]})
    assert problem(r, 422)["errors"][0]["field"] == "scenarios.1.track.track_id"


@pytest.mark.parametrize("edit, status, where", [
    (lambda t: t.replace(t.splitlines()[5], "0.0020000;abc;1"), 422, "row 6, column 'left_mm'"),
    (lambda t: t.replace(t.splitlines()[7], "0.0030000;1;nan"), 422, "row 8, column 'right_mm'"),
    (lambda t: t.replace(t.splitlines()[9], t.splitlines()[4]), 422, "row 10, column 'km'"),
    (lambda t: t.replace("right_mm", "r_mm", 1), 422, "column 'right_mm'"),
])
def test_refused_uploads_name_row_and_column_and_store_nothing(keyed, redis, edit, status, where):
    a = As(keyed, KEY_A)
    assert a.post("/tracks", json=upload_body(recording())).status_code == 201
    before = track_keys(redis)
    r = a.post("/tracks", json=upload_body(edit(recording())))
    assert where in problem(r, status)["detail"]
    assert track_keys(redis) == before


def test_unknown_unit_422_and_too_large_413(keyed, redis, monkeypatch):
    a = As(keyed, KEY_A)
    r = a.post("/tracks", json=upload_body(recording(), chainage_unit="mile"))
    assert any("chainage_unit" in e["field"] for e in problem(r, 422)["errors"])
    import raildyn_core.track.recording as rec

    monkeypatch.setattr(rec, "MAX_CSV_BYTES", 1000)
    assert "exceeds the limit" in problem(a.post("/tracks", json=upload_body(recording())), 413)["detail"]
    assert track_keys(redis) == set()


def test_file_upload_is_the_same_track(keyed, redis, monkeypatch):
    """POST /track-files (multipart: Swagger's file picker) with the mapping as form fields: the same
    track as the JSON upload, the same refusals, nothing stored when refused."""
    a = As(keyed, KEY_A)
    text = recording()
    form = {"name": "km 12", "delimiter": ";", "chainage_column": "km", "chainage_unit": "km",
            "alignment_columns": ["left_mm", "right_mm"], "alignment_unit": "mm"}
    by_json = a.post("/tracks", json=upload_body(text)).json()
    r = a.post("/track-files", data=form, files={"file": ("km12.csv", ("\ufeff" + text).encode(), "text/csv")})
    assert r.status_code == 201, r.text
    assert r.json()["id"] == by_json["id"] and r.json()["deduplicated"]  # byte-order mark ignored
    assert r.json()["quality"] == by_json["quality"]
    before = track_keys(redis)
    bad = text.replace(text.splitlines()[5], "0.0020000;abc;1")
    r = a.post("/track-files", data=form, files={"file": ("bad.csv", bad.encode(), "text/csv")})
    assert "row 6, column 'left_mm'" in problem(r, 422)["detail"]
    r = a.post("/track-files", data=form | {"chainage_unit": "mile"}, files={"file": ("x.csv", text.encode())})
    assert any("chainage_unit" in e["field"] for e in problem(r, 422)["errors"])
    r = a.post("/track-files", data=form | {"chainage_colum": "km"}, files={"file": ("x.csv", text.encode())})
    assert "chainage_colum" in problem(r, 422)["errors"][0]["field"]
    r = a.post("/track-files", data=form, files={"file": ("x.csv", b"km;left_mm\n\xff\xfe")})
    assert "UTF-8" in problem(r, 422)["detail"]
    import raildyn_core.track.recording as rec

    monkeypatch.setattr(rec, "MAX_CSV_BYTES", 1000)
    r = a.post("/track-files", data=form, files={"file": ("x.csv", text.encode())})
    assert "exceeds the limit" in problem(r, 413)["detail"]
    assert track_keys(redis) == before


@pytest.mark.slow  # a worker and three short runs: about 15 s
def test_the_worker_reads_the_stored_track_and_reports_its_class_at_the_speed(keyed, redis, workers):
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import simulate

    from .utils import poll_status

    a = As(keyed, KEY_A)
    # 7 mm at 8 m (mid-D1, 3-25 m): QN1 at 120 km/h (UIC 518: 8 mm up to 120 km/h), QN2 above (6 / 8 mm)
    doc = a.post("/tracks", json=upload_body(recording(amp_mm=7.0, lam_m=8.0))).json()
    samples = a.get(f"/tracks/{doc['id']}?samples=true").json()["track"]
    base = {"speed_kmh": 120, "models": ["linear"], "duration_s": 3, "sample_rate_hz": 100}
    sid = a.post("/scenarios", json=base | {"track": {"type": "measured", "track_id": doc["id"]}}).json()["id"]
    workers.start(1)
    state = poll_status(a, f"/scenarios/{sid}")
    assert state["status"] == "finished", state["error"]
    result = state["result"]
    assert result["track"] == {"type": "measured", "track_id": doc["id"]}  # the reference, not the samples
    # the same numbers as the samples inline, run here
    inline = simulate(Scenario.model_validate(base | {"track": samples})).result
    assert result["models"]["linear"]["acceleration"] == inline.models["linear"].model_dump(mode="json")["acceleration"]
    # the UIC 518 class at the scenario's speed: the stored track's verdict at 120 km/h
    verdict = a.get(f"/tracks/{doc['id']}?speed_kmh=120").json()["verdict"]
    assert result["track_quality"]["quality"] == verdict["quality"] == "QN1"
    tq = result["track_quality"]
    assert tq["per_section"] == verdict["per_section"] and tq["speed_kmh"] == 120
    assert inline.track_quality is not None and tq == inline.track_quality.model_dump(mode="json")
    # a track lost while a scenario waits: the run fails saying so; the same upload again runs it
    redis.delete(f"raildyn:track:{doc['id']}")
    sid2 = a.post("/scenarios", json=base | {"speed_kmh": 125, "track": {"type": "measured", "track_id": doc["id"]}})
    assert problem(sid2, 422)  # unknown now: refused at admission, nothing queued
    workers.stop_all()
    again = a.post("/tracks", json=upload_body(recording(amp_mm=7.0, lam_m=8.0))).json()
    assert again["id"] == doc["id"]
    sid3 = a.post("/scenarios", json=base | {"speed_kmh": 125, "track": {"type": "measured", "track_id": doc["id"]}})
    redis.delete(f"raildyn:track:{doc['id']}")  # gone before a worker picks the run up
    workers.start(1)
    failed = poll_status(a, f"/scenarios/{sid3.json()['id']}")
    assert failed["status"] == "failed" and "is gone" in failed["error"] and failed["failure_kind"] == "failed"
    a.post("/tracks", json=upload_body(recording(amp_mm=7.0, lam_m=8.0)))
    rerun = a.post("/scenarios", json=base | {"speed_kmh": 125, "track": {"type": "measured", "track_id": doc["id"]}})
    assert rerun.status_code == 202 and not rerun.json()["deduplicated"]  # a stored failure runs again
    done = poll_status(a, f"/scenarios/{sid3.json()['id']}")
    assert done["status"] == "finished" and done["result"]["track_quality"]["quality"] == "QN2"  # at 125 km/h
