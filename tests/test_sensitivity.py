"""Sensitivities (analysis.sensitivity): analytic derivatives against finite differences of the real thing."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from raildyn_core.analysis import critical_speed
from raildyn_core.analysis.sensitivity import qn1_scale, sensitivity, spectral_comfort
from raildyn_core.post.comfort import wd_weighted
from raildyn_core.post.spectra import sample_rate_hz
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate
from raildyn_core.vehicle import DEFAULT_VEHICLE, PARAMETER_NAMES

SPEED = 200.0


@pytest.fixture(scope="module")
def sens() -> dict:
    return sensitivity(None, SPEED)


def _v_cr(overrides: dict) -> float:
    return critical_speed(overrides)["critical_speed_kmh"]


def _rows(s: dict) -> dict[str, dict]:
    return {r["parameter"]: r for r in s["rows"]}


def test_one_row_per_parameter_ranked_by_critical_speed_elasticity(sens):
    assert sorted(r["parameter"] for r in sens["rows"]) == sorted(PARAMETER_NAMES)
    e = [abs(r["critical_speed_elasticity"]) for r in sens["rows"] if r["critical_speed_elasticity"] is not None]
    assert e == sorted(e, reverse=True)
    assert sens["critical_speed_kmh"] == pytest.approx(_v_cr({}), abs=1e-9)


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_critical_speed_elasticities_match_central_differences_of_the_search(sens):
    # 1 % central differences of critical_speed (brentq to 1e-3 km/h): the search tolerance adds at most
    # 1e-3 / (0.02 x 254) = 2e-4 to an elasticity and the O(h^2) truncation about 1e-4 relative, so the two
    # must agree far better than the 20 %: 1 % relative (or 1e-3 absolute) is asked here.
    v0 = sens["critical_speed_kmh"]
    top = [r for r in sens["rows"] if r["critical_speed_elasticity"] is not None][:6]
    for r in top:
        p, h = r["value"], 0.01
        fd = (_v_cr({r["parameter"]: p * (1 + h)}) - _v_cr({r["parameter"]: p * (1 - h)})) / (2 * h * v0)
        assert r["critical_speed_elasticity"] == pytest.approx(fd, rel=0.01, abs=1e-3), r["parameter"]


def test_parameters_outside_the_linear_model_have_no_effect_on_the_critical_speed(sens):
    # flange stiffness and clearance, friction (Polach) are non-linear-model parameters; h_ref only places
    # the output points: none enters the state matrix, so their critical-speed elasticity is exactly 0
    rows = _rows(sens)
    for name in ("k_yr", "sigma", "mu", "h_ref"):
        assert rows[name]["critical_speed_elasticity"] == 0.0, name
    # h_ref moves the floor points, so it changes the comfort (reference points 1.2 m below the centre)
    assert abs(rows["h_ref"]["comfort_elasticity"]) > 0.01


def test_zero_wheel_load_is_taken_at_the_derived_load():
    s = sensitivity(None, SPEED)
    row = _rows(s)["Q_w"]
    assert row["value"] == pytest.approx(DEFAULT_VEHICLE.wheel_load)
    assert "derived" in row["note"] or "means" in row["note"]
    q, h = row["value"], 0.01
    fd = (_v_cr({"Q_w": q * (1 + h)}) - _v_cr({"Q_w": q * (1 - h)})) / (2 * h * s["critical_speed_kmh"])
    assert row["critical_speed_elasticity"] == pytest.approx(fd, rel=0.02, abs=1e-3)


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_zero_valued_parameter_gets_a_derivative_and_no_elasticity():
    s = sensitivity({"h_b2": 0.0}, SPEED)
    row = _rows(s)["h_b2"]
    assert row["critical_speed_elasticity"] is None and row["comfort_elasticity"] is None
    assert row["value"] == 0.0 and "zero" in row["note"]
    # forward difference of the search over 0.05 m (h_b2 cannot be negative); V_cr is smooth in h_b2
    fd = (_v_cr({"h_b2": 0.05}) - s["critical_speed_kmh"]) / 0.05
    assert row["critical_speed_derivative"] == pytest.approx(fd, rel=0.05)
    # ranked after every parameter that has an elasticity
    assert all(r["critical_speed_elasticity"] is None for r in s["rows"][s["rows"].index(row):])


def _simulated_rms(overrides: dict) -> np.ndarray:
    """Wd-weighted r.m.s. per point of a linear run on the seeded QN1 track (after the filter's start-up)."""
    sc = Scenario(speed_kmh=SPEED, track={"type": "random", "quality": "QN1", "seed": 0}, models=["linear"],
                  vehicle=overrides)
    ts = simulate(sc).timeseries["linear"]
    w = wd_weighted(ts.acc, sample_rate_hz(ts.t_s))
    sl = ts.t_s >= 10.0
    return np.sqrt(np.mean(w[:, sl] ** 2, axis=1))


def test_spectral_comfort_matches_a_time_domain_run_of_the_same_track():
    # the seeded track's components sample the same spectrum with the same K: its 50 s mean square is the
    # spectral integral up to the finite record (measured 2.5 %); 6 % allows for the discrete sampling
    K = qn1_scale(SPEED, 0)
    spec = spectral_comfort(DEFAULT_VEHICLE, SPEED, K)
    np.testing.assert_allclose(spec["rms"], _simulated_rms({}), rtol=0.06)


@pytest.mark.slow
def test_comfort_elasticities_match_finite_differences_of_time_domain_runs(sens):
    # +-5 % of each of the three parameters that move the comfort most, each a linear run on the same seeded
    # QN1 track; the 20 % (measured: 9 % for a_c, which also moves the wheelsets along the track)
    point = ["centre", "front", "rear"].index(sens["comfort"]["point"])
    rows = _rows(sens)
    for name in sens["comfort_ranking"][:3]:
        p, h = rows[name]["value"], 0.05
        plus = _simulated_rms({name: p * (1 + h)})[point]
        minus = _simulated_rms({name: p * (1 - h)})[point]
        base = _simulated_rms({})[point]
        fd = (plus - minus) / (2 * h * base)
        assert rows[name]["comfort_elasticity"] == pytest.approx(fd, rel=0.2), name


def test_comfort_is_null_above_the_critical_speed_and_bad_speed_is_refused():
    s = sensitivity(None, 300.0)
    assert s["comfort"] is None and all(r["comfort_elasticity"] is None for r in s["rows"])
    assert "critical speed" in s["note"]
    assert s["rows"][0]["critical_speed_elasticity"] is not None
    with pytest.raises(ValueError, match="speed_kmh"):
        sensitivity(None, -5.0)
    with pytest.raises(ValueError, match="no_such"):
        sensitivity({"no_such": 1.0})
    # a denormal value (outside the plausible range, so only a library caller's Vehicle can carry it)
    # passes the structural checks but no relative step survives rounding: refused by name
    with pytest.raises(ValueError, match="vehicle.sigma = .* too small"):
        sensitivity(replace(DEFAULT_VEHICLE, sigma=5e-324))


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_tornado_figure_is_an_image_of_the_promised_size(sens):
    from raildyn_core.report.figures_analysis import render_tornado

    png = render_tornado(sens, "png")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert (w, h) == (1400, 650)  # stated here, not read from the code's table: 14 x 6.5 in at 100 dpi
    svg = render_tornado(sens, "svg").decode()
    # the largest critical-speed elasticity is drawn and labelled
    assert "<svg" in svg and sens["rows"][0]["parameter"] in svg
    with pytest.raises(ValueError, match="format"):
        render_tornado(sens, "gif")


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_cli_sensitivity_prints_the_contract_document_and_writes_the_figure(tmp_path, capsys):
    import json

    from raildyn_core.cli.main import main

    vehicle = tmp_path / "v.json"
    vehicle.write_text(json.dumps({"k_yb": 3.0e6}))
    fig = tmp_path / "tornado.svg"
    assert main(["sensitivity", "--vehicle", str(vehicle), "--speed-kmh", "160", "--figure", str(fig)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["critical_speed_kmh"] == pytest.approx(_v_cr({"k_yb": 3.0e6}), abs=1e-9)
    row = _rows(doc)["k_yb"]
    assert row["value"] == 3.0e6 and row["unit"] == "N/m" and row["critical_speed_elasticity"] > 0
    assert doc["speed_kmh"] == 160 and fig.read_bytes().startswith(b"<?xml")
    assert main(["sensitivity", "--figure", str(tmp_path / "t.gif")]) == 2
    assert "png or .svg" in capsys.readouterr().err


def test_cli_domain_figure(tmp_path, capsys):
    import json

    from raildyn_core.cli.main import main

    req = tmp_path / "d.json"
    req.write_text(json.dumps({"speeds_kmh": [100], "track": {"type": "harmonic", "frequencies_hz": [2.0]},
                               "model": "linear"}))
    fig = tmp_path / "domain.png"
    assert main(["domain", str(req), "--figure", str(fig)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["rows"][0]["uic518_qn1_limit_mm"] == 8.0
    assert fig.read_bytes()[:4] == b"\x89PNG"
    assert main(["domain", str(req), "--figure", str(tmp_path / "d.jpg")]) == 2  # refused before any run
    assert "png or .svg" in capsys.readouterr().err


def test_lowest_speed_has_no_sperling_band_and_says_so():
    # at 5 km/h the shortest wave, 3 m, passes at 0.46 Hz: nothing in Sperling's 0.5-30 Hz, so Wz = 0 and its
    # elasticity is undefined (null), while the Wd comfort still has one
    import json

    s = sensitivity(None, 5.0)
    assert s["comfort"]["sperling_wz"] == 0.0 and "Sperling" in s["note"]
    assert all(r["sperling_wz_elasticity"] is None for r in s["rows"])
    assert any(r["comfort_elasticity"] for r in s["rows"])
    json.dumps(s, allow_nan=False)


def test_vehicle_whose_response_is_numerically_singular_is_refused():
    # schemathesis' case: gravity 6e16 m/s^2 makes the shifted state matrices singular in double
    # precision (condition ~1e19); the answer would have no correct digit, so it is refused. The API now
    # refuses such a vehicle by its ranges (raildyn_core.vehicle.RANGES); a library Vehicle still meets the guard
    with pytest.raises(ValueError, match="numerically singular"):
        sensitivity(replace(DEFAULT_VEHICLE, c_zc=5.96e-26, g=6.25e16), 200.0)
