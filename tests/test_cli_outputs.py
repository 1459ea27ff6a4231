"""``raildyn run --save DIR`` writes the files it promises (a subprocess, a 2 s run), ``raildyn modes
--format table`` lists the JSON's modes, and every entry point shares one numba cache location."""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.io import loadmat

from raildyn_core.cli.main import main
from raildyn_core.report.figure_names import FIGURE_NAMES

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = {"speed_kmh": 200, "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22},
            "duration_s": 2, "sample_rate_hz": 100}


@pytest.mark.slow  # a subprocess and six figures: several seconds
def test_run_save_writes_result_series_and_figures(tmp_path):
    f = tmp_path / "s.json"
    f.write_text(json.dumps(SCENARIO))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "raildyn_core", "run", str(f), "--save", str(out)],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    printed = json.loads(p.stdout)
    assert json.loads((out / "result.json").read_text()) == printed  # the same document as printed
    names = {x.name for x in out.iterdir()}
    assert {"result.json", "timeseries.csv", "timeseries.mat", "compare.png"} <= names
    assert {f"{n}.png" for n in FIGURE_NAMES} <= names
    for n in names - {"result.json", "timeseries.csv", "timeseries.mat"}:
        assert (out / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.DictReader(io.StringIO((out / "timeseries.csv").read_text())))
    assert len(rows) == 2 * 100 + 1 and float(rows[-1]["t_s"]) == pytest.approx(2.0)
    mat = loadmat(out / "timeseries.mat", simplify_cells=True)
    np.testing.assert_array_equal(mat["nonlinear_acc_front_ms2"], [float(r["nonlinear_acc_front_ms2"]) for r in rows])
    # the series and the summary agree: the max of |acc| over the evaluation window
    start = printed["evaluation_window_s"][0]
    sel = mat["t_s"] >= start - 1e-9
    for m in ("linear", "nonlinear"):
        peak = np.abs(mat[f"{m}_acc_rear_ms2"][sel]).max()
        assert peak == pytest.approx(printed["models"][m]["acceleration"]["rear"]["max"], rel=1e-6)


def test_run_save_refuses_a_bad_figure_format(tmp_path, capsys):
    f = tmp_path / "s.json"
    f.write_text(json.dumps(SCENARIO))
    with pytest.raises(SystemExit) as e:
        main(["run", str(f), "--save", str(tmp_path / "o"), "--figure-format", "jpg"])
    assert e.value.code == 2 and "figure-format" in capsys.readouterr().err


def test_modes_table_lists_every_mode_of_the_json(capsys):
    assert main(["modes", "--speed-kmh", "200"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert main(["modes", "--speed-kmh", "200", "--format", "table"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [ln for ln in lines if ln[:3].strip().isdigit()]
    assert len(rows) == len(doc["modes"]) and len(lines) < 40  # not 400 lines of JSON
    for row, mode in zip(rows, doc["modes"], strict=True):
        assert float(row.split()[1]) == pytest.approx(mode["frequency_hz"], abs=1e-4)
        assert row.rstrip().endswith(mode["label"])
    assert "stable" in lines[0]


def _cache_dir(env: dict[str, str]) -> str:
    code = "import os, raildyn_core; print(os.environ['NUMBA_CACHE_DIR'])"
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=ROOT,
                          check=True, timeout=120).stdout.strip()


def test_plain_command_uses_the_cache_the_scripts_fill():
    """scripts/test and scripts/serve set NUMBA_CACHE_DIR=$PWD/.numba_cache; a command started without it
    (``.venv/bin/raildyn run``) must land in the same directory, or it compiles every kernel again."""
    assert 'NUMBA_CACHE_DIR=${NUMBA_CACHE_DIR:-$PWD/.numba_cache}' in (ROOT / "scripts" / "test").read_text()
    base = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "RAILDYN_NUMBA_CACHE_BASE")}
    base["PYTHONPATH"] = str(ROOT)
    plain = _cache_dir(base)
    scripted = _cache_dir({**base, "NUMBA_CACHE_DIR": str(ROOT / ".numba_cache")})
    assert plain == scripted and Path(plain).parent == ROOT / ".numba_cache"


@pytest.mark.slow  # two runs and their figures: several seconds
def test_report_shows_the_compare_figure_when_both_models_ran(tmp_path):
    f = tmp_path / "s.json"
    f.write_text(json.dumps([SCENARIO, {**SCENARIO, "models": ["nonlinear"]}]))
    out = tmp_path / "rep"
    assert main(["report", str(f), "--out", str(out)]) == 0
    figs = sorted(p.name for p in (out / "figures").iterdir())
    assert sum("compare" in n for n in figs) == 1  # the run with both models only
    page = (out / "index.html").read_text()
    assert all(n in page for n in figs)
