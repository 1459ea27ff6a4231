"""The raildyn command in a fresh process: documents on stdout, exit codes, readable errors."""

import json
import subprocess
import sys

import pytest

from raildyn_core.cli.main import main


def _run(args, stdin=None):
    return subprocess.run([sys.executable, "-m", "raildyn_core", *args], input=stdin, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_run_prints_the_result_document_from_stdin():
    sc = {"speed_kmh": 200, "track": {"type": "harmonic", "amplitude_mm": 0.1, "frequency_hz": 0.78},
          "duration_s": 10}
    p = _run(["run", "-"], json.dumps(sc))
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert set(doc["models"]) == {"linear", "nonlinear"}
    assert doc["validity"]["linear_model_valid"] is True
    assert doc["models"]["linear"]["critical_point"] in ("centre", "front", "rear")
    assert set(doc["compare"]["max_diff_pct"]) == {"centre", "front", "rear"}


@pytest.mark.parametrize("scenario, field", [
    ({"speed_kmh": -5, "track": {"type": "isolated", "amplitude_mm": 1}}, "speed_kmh"),
    ({"speed_kmh": 100, "track": {"type": "harmonic", "amplitude_mm": 1}}, "wavelength_m"),
    ({"speed_kmh": 100, "track": {"type": "isolated", "amplitude_mm": 1}, "vehicle": {"m_x": 1}}, "m_x"),
    ({"speed_kmh": 100, "track": {"type": "isolated", "amplitude_mm": 1}, "vehicle": {"m_c": -1}}, "m_c"),
    ({"speed_kmh": 100, "track": {"type": "measured", "x_m": [0, 2, 1, 3], "zeta_mm": [0, 1, 0, 1]}}, "x_m"),
    ({"speed_kmh": 100, "track": {"type": "isolated", "amplitude_mm": 1}, "colour": "red"}, "colour"),
])
def test_invalid_scenario_exits_2_naming_the_field(scenario, field, tmp_path, capsys):
    f = tmp_path / "s.json"
    f.write_text(json.dumps(scenario))
    assert main(["run", str(f)]) == 2
    err = capsys.readouterr().err
    assert field in err and "invalid" in err


def test_numerical_failure_exits_3_with_the_reason(tmp_path, capsys):
    f = tmp_path / "s.json"
    f.write_text(json.dumps({"speed_kmh": 100, "track": {"type": "isolated", "amplitude_mm": 1}, "step_s": 0.009,
                             "models": ["nonlinear"], "duration_s": 1}))
    assert main(["run", str(f)]) == 3
    assert "stability limit" in capsys.readouterr().err


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_report_writes_a_page_with_its_figures(tmp_path):
    sc = tmp_path / "s.json"
    sc.write_text(json.dumps({"speed_kmh": 100, "track": {"type": "isolated", "amplitude_mm": 2.0}, "duration_s": 4}))
    out = tmp_path / "rep"
    assert main(["report", str(sc), "--out", str(out)]) == 0
    page = (out / "index.html").read_text()
    figs = sorted(p.name for p in (out / "figures").iterdir())
    assert any("acceleration" in f for f in figs) and any("creepage" in f for f in figs)
    for f in figs:
        assert f in page
        assert (out / "figures" / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow  # every table run and figure of the paper: about 11 s
def test_reproduce_report_writes_the_papers_study(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["reproduce", "--report", str(out)]) == 0
    text = capsys.readouterr().out
    assert "86 of 86" in text  # every printed cell, with the 100 km/h 0.46 Hz rows at V / f
    page = (out / "index.html").read_text()
    assert "Table 3" in page and "Table 4" in page and "Fig. 12" in page and "Fig. 16" in page
    names = {p.name for p in (out / "figures").iterdir()}
    assert {"creepage_sweep_100kmh.png", "creepage_sweep_200kmh.png", "root_locus.png"} <= names


@pytest.mark.slow  # the core interpreted, without numba: about 1.5 s
def test_core_runs_with_numba_disabled():
    """The benchmark's plain-Python baseline runs the same code with NUMBA_DISABLE_JIT=1."""
    import os

    sc = {"speed_kmh": 200, "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22},
          "duration_s": 1, "models": ["linear"]}
    p = subprocess.run([sys.executable, "-m", "raildyn_core", "run", "-"], input=json.dumps(sc), capture_output=True,
                       text=True, timeout=300, env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["models"]["linear"]["creepage"]["max"] > 0


def _strict_json(text: str):
    """json.loads that refuses NaN and Infinity, which Python's json accepts but JSON does not have."""
    def refuse(name):
        raise ValueError(f"invalid JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.slow  # a second CLI process: about 1.5 s
def test_run_prints_valid_json_and_echoes_the_scenario():
    # zero amplitude: every acceleration is 0 and the percent differences are undefined, not NaN
    sc = {"speed_kmh": 150, "track": {"type": "harmonic", "amplitude_mm": 0, "frequency_hz": 0.78},
          "duration_s": 2}
    p = _run(["run", "-"], json.dumps(sc))
    assert p.returncode == 0, p.stderr
    assert "NaN" not in p.stdout
    doc = _strict_json(p.stdout)
    assert doc["compare"]["max_diff_pct"] == {"centre": None, "front": None, "rear": None}
    assert doc["speed_kmh"] == 150
    assert doc["track"] == {"type": "harmonic", "amplitude_mm": 0, "wavelength_m": None, "frequency_hz": 0.78}


def test_modes_lists_oscillatory_modes_first_then_overdamped(capsys):
    assert main(["modes", "--speed-kmh", "200"]) == 0
    modes = _strict_json(capsys.readouterr().out)["modes"]
    freqs = [m["frequency_hz"] for m in modes]
    n_osc = sum(1 for f in freqs if f > 0)
    assert 0 < n_osc < len(freqs)
    assert all(f > 0 for f in freqs[:n_osc]) and all(f == 0 for f in freqs[n_osc:])
    assert freqs[:n_osc] == sorted(freqs[:n_osc])
    # the paper's three carbody modes lead the list
    assert [m["label"] for m in modes[:3]] == ["carbody lower sway (yaw-roll)", "carbody yaw",
                                               "carbody upper sway (yaw-roll)"]


@pytest.mark.parametrize("args", [["--help"], ["submit", "--help"], ["run", "--help"]])
def test_help_is_plain_text(args):
    p = _run(args)
    assert p.returncode == 0, p.stderr
    assert "``" not in p.stdout and ":func:" not in p.stdout
    assert "raildyn" in p.stdout


@pytest.mark.parametrize("track, given", [({"amplitude_mm": 1}, "is missing"), ({"type": "sine"}, "is 'sine'")])
def test_missing_or_unknown_track_type_names_the_field_and_the_choices(track, given, tmp_path, capsys):
    f = tmp_path / "s.json"
    f.write_text(json.dumps({"speed_kmh": 100, "track": track}))
    assert main(["run", str(f)]) == 2
    err = capsys.readouterr().err
    assert f"track.type {given}" in err and "harmonic, isolated, random, measured" in err
    assert "discriminator" not in err


def test_unstable_linear_run_is_refused_naming_the_mode(tmp_path, capsys):
    # above the linear critical speed (about 254 km/h, bogie hunting): the linear run only grows
    f = tmp_path / "s.json"
    f.write_text(json.dumps({"speed_kmh": 300, "models": ["linear"], "duration_s": 1,
                             "track": {"type": "harmonic", "amplitude_mm": 0.5, "frequency_hz": 1.0}}))
    assert main(["run", str(f)]) == 3
    err = capsys.readouterr().err
    assert "unstable" in err and "bogie hunting mode" in err and "Hz" in err
