"""``raildyn submit`` (app.client.main) against uvicorn on loopback with a real worker."""

from __future__ import annotations

import csv
import json

import pytest

from app import client as submit
from app.table import COLUMN_NAMES

from .utils import short_scenario

# the fast loop (-m "not slow") leaves these out: the client against a live server and workers: about 20 s
pytestmark = pytest.mark.slow


def test_sweep_file_waits_and_writes_csv(live_server, workers, tmp_path, capsys):
    workers.start(1)
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps({"title": "sweep", "base": short_scenario(), "speeds_kmh": [100, 200],
                                "amplitudes_mm": [0.1, 0.2, 0.5]}))
    out = tmp_path / "results.csv"
    assert submit.main([str(path), "--url", live_server, "--wait", "--poll", "0.1", "--out", str(out)]) == 0
    with out.open() as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    assert reader.fieldnames == COLUMN_NAMES
    assert [(float(r["speed_kmh"]), float(r["amplitude_mm"])) for r in rows] == [
        (100, 0.1), (100, 0.2), (100, 0.5), (200, 0.1), (200, 0.2), (200, 0.5)]
    assert all(r["status"] == "finished" and float(r["nonlinear_front_max_ms2"]) > 0 for r in rows)
    assert "6/6 done" in capsys.readouterr().err  # the progress bar


def test_single_scenario_waits_and_writes_json(live_server, workers, tmp_path):
    workers.start(1)
    path = tmp_path / "one.json"
    path.write_text(json.dumps(short_scenario(models=["linear"])))
    out = tmp_path / "one.json.out.json"
    assert submit.main([str(path), "--url", live_server, "--wait", "--poll", "0.1", "--out", str(out)]) == 0
    (row,) = json.loads(out.read_text())
    assert row["status"] == "finished" and row["linear_front_max_ms2"] > 0


def test_without_wait_prints_the_ids(live_server, tmp_path, capsys):
    path = tmp_path / "list.json"
    path.write_text(json.dumps([short_scenario(100), short_scenario(120)]))
    assert submit.main([str(path), "--url", live_server]) == 0
    accepted = json.loads(capsys.readouterr().out)
    assert accepted["total"] == 2 and len(accepted["scenario_ids"]) == 2


def test_refused_request_exits_2_naming_the_field(live_server, tmp_path, capsys):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(short_scenario(speed_kmh=1000)))
    assert submit.main([str(path), "--url", live_server]) == 2
    err = capsys.readouterr().err
    assert "422" in err and "speed_kmh" in err


def test_unreachable_service_exits_3(tmp_path, capsys):
    path = tmp_path / "one.json"
    path.write_text(json.dumps(short_scenario()))
    assert submit.main([str(path), "--url", "http://127.0.0.1:9"]) == 3
    assert submit.main([str(tmp_path / "missing.json")]) == 2
