"""Batches: 50 scenarios finishing with a correct table (JSON and CSV), sweeps, the HTML report."""

from __future__ import annotations

import csv
import io
import itertools

import pytest

from app.table import COLUMN_NAMES

from .utils import poll_status, short_scenario

# the fast loop (-m "not slow") leaves these out: batches of up to 50 real runs: about 50 s
pytestmark = pytest.mark.slow

# all below the linear critical speed (254 km/h), above which a linear run is refused
SPEEDS = [60, 80, 100, 120, 140, 160, 180, 200, 220, 240]
AMPLITUDES = [0.1, 0.2, 0.3, 0.4, 0.5]


def test_batch_of_50_finishes_with_correct_table(client, workers):
    scenarios = [short_scenario(v, a, models=["linear"]) for v, a in itertools.product(SPEEDS, AMPLITUDES)]
    r = client.post("/batches", json={"title": "fifty", "scenarios": scenarios})
    assert r.status_code == 202, r.text
    accepted = r.json()
    assert accepted["total"] == accepted["new"] == 50 and len(set(accepted["scenario_ids"])) == 50
    assert r.headers["location"].endswith(f"/batches/{accepted['id']}")

    workers.start(2)
    state = poll_status(client, f"/batches/{accepted['id']}?include_results=false", 120, until=("finished",))
    assert (state["total"], state["finished"], state["failed"], state["progress"]) == (50, 50, 0, 1.0)
    assert state["results"] is None

    rows = client.get(f"/batches/{accepted['id']}").json()["results"]
    assert [r["index"] for r in rows] == list(range(50))
    assert [r["scenario_id"] for r in rows] == accepted["scenario_ids"]
    for row, (v, a) in zip(rows, itertools.product(SPEEDS, AMPLITUDES), strict=True):
        assert (row["speed_kmh"], row["amplitude_mm"], row["status"]) == (v, a, "finished")
        assert abs(row["frequency_hz"] - v / 3.6 / 71.22) < 1e-12
    # each row carries its scenario's own stored result
    for row in rows[::7]:
        result = client.get(f"/scenarios/{row['scenario_id']}/result").json()
        for p in ("centre", "front", "rear"):
            assert row[f"linear_{p}_max_ms2"] == result["models"]["linear"]["acceleration"][p]["max"]
            assert row[f"linear_{p}_rms_ms2"] == result["models"]["linear"]["acceleration"][p]["rms"]
        assert row["linear_critical_point"] == result["models"]["linear"]["critical_point"]
        assert row["linear_model_valid"] == result["validity"]["linear_model_valid"]
        assert row["nonlinear_centre_max_ms2"] is None and row["max_diff_pct_centre"] is None
    # the linear model is linear in the amplitude: rows of one speed scale with it
    by_speed = {v: [r for r in rows if r["speed_kmh"] == v] for v in SPEEDS}
    for group in by_speed.values():
        ratios = [r["linear_front_rms_ms2"] / r["amplitude_mm"] for r in group]
        assert max(ratios) / min(ratios) - 1 < 1e-6

    text = client.get(f"/batches/{accepted['id']}/results", params={"format": "csv"}).text
    table = list(csv.DictReader(io.StringIO(text)))
    assert text.splitlines()[0].split(",") == COLUMN_NAMES
    assert len(table) == 50
    assert [float(t["linear_rear_max_ms2"]) for t in table] == [r["linear_rear_max_ms2"] for r in rows]
    assert client.get(f"/batches/{accepted['id']}/results").json() == rows


def test_sweep_expands_into_the_product_and_shares_stored_scenarios(client, workers):
    base = short_scenario()
    single = client.post("/scenarios", json=short_scenario(100, 0.1)).json()
    r = client.post("/batches", json={"sweep": {"base": base, "speeds_kmh": [100, 200],
                                                "amplitudes_mm": [0.1, 0.5, 1.0]}})
    assert r.status_code == 202, r.text
    accepted = r.json()
    assert accepted["total"] == 6 and accepted["new"] == 5  # (100 km/h, 0.1 mm) was stored already
    assert accepted["scenario_ids"][0] == single["id"]
    again = client.post("/batches", json={"sweep": {"base": base, "speeds_kmh": [100, 200],
                                                    "amplitudes_mm": [0.1, 0.5, 1.0]}}).json()
    assert again["id"] == accepted["id"] and again["new"] == 0
    figure = f"/batches/{accepted['id']}/figures/sweep"
    assert "needs two" in client.get(figure + ".png").json()["detail"]  # nothing finished yet: 409

    workers.start(1)
    poll_status(client, f"/batches/{accepted['id']}?include_results=false", 60, until=("finished",))
    rows = client.get(f"/batches/{accepted['id']}/results").json()
    assert [(r["speed_kmh"], r["amplitude_mm"]) for r in rows] == [
        (100, 0.1), (100, 0.5), (100, 1.0), (200, 0.1), (200, 0.5), (200, 1.0)]
    assert all(r["status"] == "finished" and r["max_diff_pct_front"] is not None for r in rows)

    report = client.get(f"/batches/{accepted['id']}/report")
    assert report.status_code == 200 and report.headers["content-type"].startswith("text/html")
    assert "<table" in report.text and rows[0]["scenario_id"] in report.text
    # no title given: the report names what ran, the id goes under it; the sweep figure, the settings
    assert "<title>6 scenarios, 100-200 km/h, harmonic track</title>" in report.text
    assert f"batch {accepted['id']}" in report.text and "Run settings" in report.text
    assert "validity boundary" in report.text and report.text.count('src="data:image/png') == 1
    png, svg = client.get(figure + ".png"), client.get(figure + ".svg")
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
    assert svg.headers["content-type"] == "image/svg+xml" and b"<svg" in svg.content
    assert client.get(f"/batches/{accepted['id']}/figures/other.png").status_code == 422


def test_deleted_scenario_shows_in_its_batch(client):
    accepted = client.post("/batches", json={"scenarios": [short_scenario(100), short_scenario(120)]}).json()
    assert client.delete(f"/scenarios/{accepted['scenario_ids'][0]}").status_code == 204
    state = client.get(f"/batches/{accepted['id']}").json()
    assert (state["deleted"], state["queued"], state["status"]) == (1, 1, "started")
    assert [r["status"] for r in state["results"]] == ["deleted", "queued"]
    assert client.delete(f"/batches/{accepted['id']}").status_code == 204
    assert client.get(f"/batches/{accepted['id']}").status_code == 404


def test_batch_rows_are_paged_and_the_table_streams(client, workers):
    scenarios = [short_scenario(60 + 2 * i, models=["linear"]) for i in range(30)]
    accepted = client.post("/batches", json={"scenarios": scenarios}).json()
    workers.start(2)
    poll_status(client, f"/batches/{accepted['id']}?include_results=false", 120, until=("finished",))

    whole = client.get(f"/batches/{accepted['id']}").json()  # default page: the first 100 rows
    assert (whole["offset"], whole["limit"], len(whole["results"])) == (0, 100, 30)
    pages = []
    for offset in range(0, 30, 7):
        page = client.get(f"/batches/{accepted['id']}", params={"offset": offset, "limit": 7}).json()
        # counts are over the whole batch, whatever the page
        assert (page["total"], page["finished"], page["offset"], page["limit"]) == (30, 30, offset, 7)
        pages += page["results"]
    assert pages == whole["results"]
    assert [r["index"] for r in pages] == list(range(30))
    beyond = client.get(f"/batches/{accepted['id']}", params={"offset": 40}).json()
    assert beyond["results"] == [] and beyond["total"] == 30
    for bad in ({"limit": 0}, {"limit": 1001}, {"offset": -1}):
        assert client.get(f"/batches/{accepted['id']}", params=bad).status_code == 422

    with client.stream("GET", f"/batches/{accepted['id']}/results", params={"format": "csv"}) as r:
        assert r.status_code == 200 and "content-length" not in r.headers  # streamed, not built whole
        text = "".join(r.iter_text())
    table = list(csv.DictReader(io.StringIO(text)))
    assert [t["scenario_id"] for t in table] == accepted["scenario_ids"]
    assert [float(t["linear_front_max_ms2"]) for t in table] == [r["linear_front_max_ms2"] for r in pages]
    assert client.get(f"/batches/{accepted['id']}/results").json() == pages


def test_streamed_table_crosses_chunk_boundaries_in_order(client, monkeypatch):
    from app.api.routes import batches

    monkeypatch.setattr(batches, "CHUNK", 3)  # 10 queued rows in chunks of 3
    accepted = client.post("/batches", json={"scenarios": [short_scenario(100 + i) for i in range(10)]}).json()
    rows = client.get(f"/batches/{accepted['id']}/results").json()
    assert [r["index"] for r in rows] == list(range(10)) and {r["status"] for r in rows} == {"queued"}
    text = client.get(f"/batches/{accepted['id']}/results", params={"format": "csv"}).text
    assert [t["scenario_id"] for t in csv.DictReader(io.StringIO(text))] == accepted["scenario_ids"]


@pytest.mark.parametrize("path, field", [("/batches", "offset"), ("/batches", "limit"), ("/scenarios", "offset"),
                                         ("/batches/{batch}", "offset"), ("/batches/{batch}", "limit"),
                                         ("/scenarios/{scenario}/timeseries", "stride"),
                                         ("/scenarios/{scenario}/timeseries", "max_points")])
def test_an_integer_query_takes_digits_only_and_keeps_its_bounds(client, path, field):
    # the document says integer; pydantic's lax int would take "0.0", " 3 " and "1_000" (schemathesis sent
    # offset=0.0 to GET /batches and was answered 200). No worker: the objects only need to exist.
    accepted = client.post("/batches", json={"scenarios": [short_scenario(100)]}).json()
    path = path.format(batch=accepted["id"], scenario=accepted["scenario_ids"][0])
    for text in ("1.0", "0.0", " 3 ", "1_000", "2e0"):
        r = client.get(path, params={field: text})
        assert r.status_code == 422, (path, field, text)
        assert [e["field"] for e in r.json()["errors"]] == [field]
        assert "whole number" in r.json()["errors"][0]["message"]
    # the bounds are the document's minimum, still held after the digits rule
    low = client.get(path, params={field: "-1" if field == "offset" else "0"})
    assert low.status_code == 422 and [e["field"] for e in low.json()["errors"]] == [field]
    # one value: a repeated parameter is refused, not read as its last value
    twice = client.get(path, params=[(field, "1"), (field, "2")])
    assert twice.status_code == 422 and [e["field"] for e in twice.json()["errors"]] == [field]
    if "timeseries" not in path:  # the run has not finished: its series is a 409 with any valid query
        assert client.get(path, params={field: "7"}).status_code == 200
