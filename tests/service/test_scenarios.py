"""A scenario end to end: POST, poll, result, compare, time series, figures, DELETE; deduplication."""

from __future__ import annotations

import csv
import io

import pytest
from redis import Redis
from rq.job import Job

from service.config import Settings
from service.queue import make_queue

from .utils import poll_status, short_scenario, wait_until

POINTS = ("centre", "front", "rear")


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_submit_poll_result_compare_timeseries(client, workers, redis: Redis):
    workers.start(1)
    r = client.post("/scenarios", json=short_scenario())
    assert r.status_code == 202, r.text
    accepted = r.json()
    assert accepted["status"] == "queued" and not accepted["deduplicated"]
    assert r.headers["location"].endswith(f"/scenarios/{accepted['id']}")

    state = poll_status(client, f"/scenarios/{accepted['id']}")
    assert state["status"] == "finished", state
    assert state["progress"] == 1.0 and state["error"] is None
    assert state["scenario"]["speed_kmh"] == 200 and state["scenario"]["models"] == ["linear", "nonlinear"]
    result = state["result"]
    assert set(result["models"]) == {"linear", "nonlinear"}
    for m in result["models"].values():
        assert set(m["acceleration"]) == set(POINTS)
        assert m["critical_point"] in POINTS
        assert len(m["creepage"]["per_wheelset_max"]) == 4
    assert client.get(f"/scenarios/{accepted['id']}/result").json() == result

    cmp = client.get(f"/scenarios/{accepted['id']}/compare").json()
    assert cmp["max_diff_pct"] == result["compare"]["max_diff_pct"]
    for p in POINTS:
        point = cmp["points"][p]
        assert point["linear_max_ms2"] == result["models"]["linear"]["acceleration"][p]["max"]
        assert point["nonlinear_rms_ms2"] == result["models"]["nonlinear"]["acceleration"][p]["rms"]
        lin, non = point["linear_max_ms2"], point["nonlinear_max_ms2"]
        assert abs((lin - non) / non * 100 - point["max_diff_pct"]) < 1e-9

    js = client.get(f"/scenarios/{accepted['id']}/timeseries", params={"model": "nonlinear"}).json()
    cols = js["columns"]
    assert js["samples"] == len(cols["t_s"]) == 2 * 100 + 1
    assert {"t_s", "acc_centre_ms2", "acc_front_ms2", "acc_rear_ms2", "creepage_w1", "creepage_w4"} <= set(cols)
    # the stored series and the summary agree: the max of |acc| over the evaluation window
    start, _ = result["evaluation_window_s"]
    front = [abs(a) for t, a in zip(cols["t_s"], cols["acc_front_ms2"], strict=True) if t >= start - 1e-9]
    assert abs(max(front) - result["models"]["nonlinear"]["acceleration"]["front"]["max"]) < 1e-6

    text = client.get(f"/scenarios/{accepted['id']}/timeseries",
                      params={"model": "linear", "format": "csv", "stride": 10}).text
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == 21 and float(rows[1]["t_s"]) == 0.1
    assert set(cols) == set(rows[0])

    png = client.get(f"/scenarios/{accepted['id']}/figures/acceleration.png")
    assert png.status_code == 200 and png.headers["content-type"] == "image/png"
    assert png.content.startswith(b"\x89PNG")
    assert client.get(f"/scenarios/{accepted['id']}/figures/creepage.svg").text.lstrip().startswith("<")


@pytest.mark.slow  # about 2 s
def test_delete_removes_scenario_and_data(client, workers, redis: Redis):
    workers.start(1)
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    poll_status(client, f"/scenarios/{sid}")
    client.get(f"/scenarios/{sid}/figures/track.png")
    assert redis.keys(f"raildyn:scenario:{sid}*")
    assert client.delete(f"/scenarios/{sid}").status_code == 204
    assert redis.keys(f"raildyn:scenario:{sid}*") == []
    assert not redis.sismember("raildyn:pending", f"scenario:{sid}")
    for path in ("", "/result", "/compare", "/timeseries"):
        assert client.get(f"/scenarios/{sid}{path}").status_code == 404
    assert client.delete(f"/scenarios/{sid}").status_code == 404


def test_delete_queued_scenario_drops_its_job(client, redis: Redis, settings: Settings):
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    assert make_queue(redis, settings.queue).count == 1
    assert client.delete(f"/scenarios/{sid}").status_code == 204
    assert make_queue(redis, settings.queue).count == 0


@pytest.mark.slow  # about 2 s
def test_same_scenario_twice_runs_once(client, workers, redis: Redis, settings: Settings):
    first = client.post("/scenarios", json=short_scenario()).json()
    # the same scenario, with defaults spelt out and keys in another order: the same normalised JSON
    same = {"sample_rate_hz": 100, "duration_s": 2.0, "models": ["linear", "nonlinear"], "vehicle": {},
            "track": {"wavelength_m": 71.22, "amplitude_mm": 0.5, "type": "harmonic"}, "speed_kmh": 200.0}
    second = client.post("/scenarios", json=same).json()
    assert second["id"] == first["id"] and second["deduplicated"]
    assert make_queue(redis, settings.queue).count == 1  # one job for both

    workers.start(1)
    done = poll_status(client, f"/scenarios/{first['id']}")
    assert done["status"] == "finished" and done["attempts"] == 1
    third = client.post("/scenarios", json=short_scenario())
    assert third.status_code == 202
    assert third.json() == {"id": first["id"], "status": "finished", "deduplicated": True}
    assert make_queue(redis, settings.queue).count == 0  # nothing new to run
    job = Job.fetch(f"scenario-{first['id']}-1", connection=redis, serializer="json")
    wait_until(lambda: job.get_status() == "finished", 10, what="RQ to record the job's end")
    assert job.return_value() == {"scenario_id": first["id"], "outcome": "finished"}
    assert not redis.exists(f"rq:job:scenario-{first['id']}-2")


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_models_run_alone_and_compare_needs_both(client, workers):
    workers.start(1)
    sid = client.post("/scenarios", json=short_scenario(models=["linear"])).json()["id"]
    state = poll_status(client, f"/scenarios/{sid}")
    assert state["status"] == "finished" and list(state["result"]["models"]) == ["linear"]
    r = client.get(f"/scenarios/{sid}/compare")
    assert r.status_code == 409 and "nonlinear" in r.json()["detail"]
    r = client.get(f"/scenarios/{sid}/timeseries", params={"model": "nonlinear"})
    assert r.status_code == 409 and "nonlinear" in r.json()["detail"]


@pytest.mark.slow  # every figure rendered by a worker: about 6 s
def test_every_figure_endpoint_returns_a_valid_image_of_the_expected_size(client, workers):
    import struct
    import xml.etree.ElementTree as ET

    from raildyn_core.report import figures
    workers.start(1)
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    poll_status(client, f"/scenarios/{sid}")
    n_models = len(short_scenario().get("models", ["linear", "nonlinear"]))
    for name in figures.FIGURE_NAMES:
        w_in, h_in = figures.SIZE_IN[name](n_models)
        png = client.get(f"/scenarios/{sid}/figures/{name}.png")
        assert png.status_code == 200 and png.headers["content-type"] == "image/png", name
        assert png.content[:8] == b"\x89PNG\r\n\x1a\n" and png.content[12:16] == b"IHDR"
        assert struct.unpack(">II", png.content[16:24]) == (round(w_in * figures.DPI), round(h_in * figures.DPI))
        svg = client.get(f"/scenarios/{sid}/figures/{name}.svg")
        assert svg.status_code == 200 and svg.headers["content-type"].startswith("image/svg+xml"), name
        root = ET.fromstring(svg.content)
        assert root.tag.endswith("svg") and root.get("width", "").startswith(f"{w_in * 72:g}"), root.get("width")
