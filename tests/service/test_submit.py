"""``raildyn submit`` names what it submitted, and a batch of stored results is not called queued."""

from __future__ import annotations

import json
import subprocess
import sys

import httpx
import pytest

from app import client as submit

from .utils import short_scenario

# the fast loop (-m "not slow") leaves these out: raildyn submit against a live server and workers: about 11 s
pytestmark = pytest.mark.slow


def _sweep_file(tmp_path):
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps({"title": "named", "base": short_scenario(models=["linear"]),
                                "speeds_kmh": [100, 200], "amplitudes_mm": [0.1, 0.2]}))
    return path


def test_wait_with_out_names_the_batch_and_its_report(live_server, workers, tmp_path, capsys):
    workers.start(1)
    out = tmp_path / "results.csv"
    assert submit.main([str(_sweep_file(tmp_path)), "--url", live_server, "--wait", "--poll", "0.1",
                        "--out", str(out)]) == 0
    err = capsys.readouterr().err
    line = next(s for s in err.splitlines() if s.startswith("batch "))
    batch_id = line.split()[1].rstrip(":")
    assert len(batch_id) == 32 and "4 scenarios" in line
    report = f"{live_server}/batches/{batch_id}/report"
    assert report in line
    page = httpx.get(report, timeout=30)
    assert page.status_code == 200 and "named" in page.text


def test_resubmitted_finished_sweep_is_not_queued(live_server, workers, tmp_path, capsys):
    workers.start(1)
    path = _sweep_file(tmp_path)
    assert submit.main([str(path), "--url", live_server, "--wait", "--poll", "0.1"]) == 0
    capsys.readouterr()
    # every scenario is stored and finished: the second submission reuses all of them
    assert submit.main([str(path), "--url", live_server]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["new"] == 0 and again["total"] == 4
    assert again["status"] == "finished"


def test_a_new_batch_is_queued(live_server, tmp_path, capsys):
    # no worker: nothing can have started
    assert submit.main([str(_sweep_file(tmp_path)), "--url", live_server]) == 0
    accepted = json.loads(capsys.readouterr().out)
    assert accepted["new"] == 4 and accepted["status"] == "queued"


def test_raildyn_submit_command_posts_the_batch(live_server, tmp_path):
    # the installed command, not app.client called directly: "raildyn submit" must hand its arguments on
    path = tmp_path / "cli_sweep.json"
    path.write_text(json.dumps({"title": "from the command", "base": short_scenario(models=["linear"]),
                                "speeds_kmh": [110, 210], "amplitudes_mm": [0.15]}))
    p = subprocess.run([sys.executable, "-m", "raildyn_core", "submit", str(path), "--url", live_server],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    accepted = json.loads(p.stdout)
    assert accepted["total"] == 2
    batch = httpx.get(f"{live_server}/batches/{accepted['id']}", timeout=30).json()
    assert batch["title"] == "from the command" and batch["total"] == 2


def test_missing_track_type_is_refused_naming_the_field_and_the_choices(live_server, tmp_path, capsys):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"speed_kmh": 100, "track": {"amplitude_mm": 1, "wavelength_m": 50}}))
    assert submit.main([str(path), "--url", live_server]) == 2
    err = capsys.readouterr().err
    assert "422" in err and "track.type is missing" in err and "harmonic, isolated, random, measured" in err
    assert "discriminator" not in err
