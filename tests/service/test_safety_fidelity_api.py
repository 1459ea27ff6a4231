"""Wheel-rail forces and automatic fidelity through the service: result, compare, time series, table."""

from __future__ import annotations

import pytest

from .utils import poll_status, short_scenario


@pytest.mark.slow  # about 2 s
def test_auto_scenario_and_safety_in_compare_timeseries_and_batch_table(client, workers):
    workers.start(1)
    auto = client.post("/scenarios", json=short_scenario(models=["auto"]))
    both = client.post("/scenarios", json=short_scenario(amplitude_mm=0.6))
    assert auto.status_code == both.status_code == 202, auto.text
    a = poll_status(client, f"/scenarios/{auto.json()['id']}")
    assert a["status"] == "finished", a
    fid = a["result"]["fidelity"]
    assert fid["requested"] == "auto" and fid["used"] == "linear"  # 0.5 mm at 200 km/h: far inside
    assert list(a["result"]["models"]) == ["linear"]

    b = poll_status(client, f"/scenarios/{both.json()['id']}")
    cmp = client.get(f"/scenarios/{both.json()['id']}/compare").json()
    for m in ("linear", "nonlinear"):
        s = cmp["safety"][m]
        assert s == b["result"]["models"][m]["safety"]
        assert s["y_q"]["limit"] == 0.8 and s["within_limits"] and s["q_kn"]["min"] < s["q_kn"]["static"]
    cols = client.get(f"/scenarios/{both.json()['id']}/timeseries", params={"model": "nonlinear"}).json()["columns"]
    start = b["result"]["evaluation_window_s"][0]
    q = [v for k in cols if k.startswith("q_w") for t, v in zip(cols["t_s"], cols[k], strict=True)
         if t >= start - 1e-9]
    assert len(q) == 8 * 101 and min(q) == b["result"]["models"]["nonlinear"]["safety"]["q_kn"]["min"]

    bad = client.post("/scenarios", json=short_scenario(models=["auto", "linear"]))
    assert bad.status_code == 422 and "auto" in bad.text

    batch = client.post("/batches", json={"scenarios": [short_scenario(models=["auto"])]})
    assert batch.status_code == 202, batch.text
    done = poll_status(client, f"/batches/{batch.json()['id']}")
    row = done["results"][0]
    assert row["fidelity_used"] == "linear" and row["linear_y_q_max"] > 0 and row["nonlinear_y_q_max"] is None
