"""Whole runs: physics that must hold, and the paper's Tables 3 and 4."""

import numpy as np
import pytest

from raildyn_core.errors import SimulationError
from raildyn_core.report.paper_tables import LAST_DIGIT, MISPRINTS, POINTS, TABLE_ROWS
from raildyn_core.report.reproduce import WAVELENGTH_MISMATCH, cell_ok, table_scenario, wavelength_from_frequency
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate


def _measured(sign=1.0, scale=1.0):
    rng = np.random.default_rng(7)
    x = np.arange(0.0, 400.0, 0.5)
    zeta = sign * scale * np.convolve(rng.normal(size=x.size), np.ones(40) / 40, mode="same") * 8.0
    return {"type": "measured", "x_m": x.tolist(), "zeta_mm": zeta.tolist()}


def test_zero_irregularity_gives_zero_response():
    for track in ({"type": "harmonic", "amplitude_mm": 0.0, "wavelength_m": 50.0},
                  {"type": "isolated", "amplitude_mm": 0.0}):
        sim = simulate(Scenario(speed_kmh=150, track=track, duration_s=4))
        for ts in sim.timeseries.values():
            assert np.all(ts.acc == 0.0) and np.all(ts.creepage == 0.0)


def test_linear_model_is_exactly_linear_in_amplitude():
    base = {"speed_kmh": 160, "models": ["linear"], "duration_s": 10}
    r1 = simulate(Scenario(track={"type": "isolated", "amplitude_mm": 1.0}, **base)).timeseries["linear"]
    r3 = simulate(Scenario(track={"type": "isolated", "amplitude_mm": 3.0}, **base)).timeseries["linear"]
    np.testing.assert_allclose(r3.acc, 3.0 * r1.acc, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(r3.creepage, 3.0 * r1.creepage, rtol=1e-9, atol=1e-16)


@pytest.mark.parametrize("model", ["linear", "nonlinear"])
def test_mirrored_irregularity_mirrors_the_response(model):
    base = {"speed_kmh": 120, "models": [model], "duration_s": 6}
    a = simulate(Scenario(track=_measured(+1.0), **base)).timeseries[model]
    b = simulate(Scenario(track=_measured(-1.0), **base)).timeseries[model]
    scale = np.abs(a.acc).max()
    assert scale > 1e-3
    np.testing.assert_allclose(b.acc, -a.acc, atol=1e-9 * scale)
    # wheel 1 of the mirrored run is wheel 2 of the original
    np.testing.assert_allclose(b.creepage[0::2], a.creepage[1::2], atol=1e-9 * a.creepage.max())


@pytest.mark.parametrize("speed", [100, 200])
@pytest.mark.parametrize("freq", [0.46, 0.78, 1.21])
def test_models_agree_within_two_percent_at_a_tenth_of_a_millimetre(speed, freq):
    r = simulate(Scenario(speed_kmh=speed, track={"type": "harmonic", "amplitude_mm": 0.1,
                                                  "frequency_hz": freq})).result
    top = max(r.models["nonlinear"].acceleration[p].max for p in POINTS)
    for p in POINTS:
        assert abs(r.compare.max_diff_pct[p]) < 2.0
        # near a node of the mode shape (the centre at 0.78 Hz carries 1-2 % of the front's level)
        # the small higher harmonics of the non-linear run weigh on the RMS: 5 % there
        node = r.models["nonlinear"].acceleration[p].max < 0.05 * top
        assert abs(r.compare.rms_diff_pct[p]) < (5.0 if node else 2.0)
    assert r.validity.linear_model_valid


def test_large_defect_makes_the_models_part_and_the_flange_act():
    # the QN2 isolated defect (6 mm over 10 m, paper section 5 b) at 200 km/h: the bogie, nearly
    # rigid in yaw (4 k_xb = 140 MN/m), cannot follow a 10 m defect within the 6 mm half clearance
    r = simulate(Scenario(speed_kmh=200, track={"type": "isolated", "amplitude_mm": 6.0})).result
    non, lin = r.models["nonlinear"], r.models["linear"]
    assert non.flange_contact and non.max_flange_force_n > 0
    assert lin.max_flange_force_n == 0.0  # the linear model has no flange force, only the flag
    assert non.creepage.max > lin.creepage.max
    assert not r.validity.linear_model_valid


def test_wheel_lift_ends_the_run_with_a_reason():
    with pytest.raises(SimulationError, match="wheel unloaded"):
        simulate(Scenario(speed_kmh=200, track={"type": "isolated", "amplitude_mm": 25.0}, models=["nonlinear"]))


@pytest.mark.parametrize("row", TABLE_ROWS, ids=lambda r: f"{r[0]}kmh-{r[1]}Hz-{r[3]}mm")
def test_tables_3_and_4(row):
    """Every printed cell within 10 % (plus the printed rounding), misprints aside.

    At 100 km/h and 0.46 Hz the printed wavelength (60.98 m) is 1 % off V / f (60.39 m); at the printed
    wavelength the front-bogie cells come out about 22 % high (the other cells of the row agree), at
    V / f every cell of the row agrees. Both are asserted: the first within 30 %, so a regression
    still shows, the second within the acceptance tolerance.
    """
    v, f, lam, amp, lin, non = row
    res = simulate(table_scenario(v, lam, amp)).result
    mismatch = abs(wavelength_from_frequency(v, f) - lam) / lam > WAVELENGTH_MISMATCH
    res_f = simulate(table_scenario(v, wavelength_from_frequency(v, f), amp)).result if mismatch else res
    for model, printed in (("linear", lin), ("nonlinear", non)):
        for p, paper in zip(POINTS, printed, strict=True):
            if (v, f, amp, p) in MISPRINTS:
                continue
            ours = res.models[model].acceleration[p].max
            ours_f = res_f.models[model].acceleration[p].max
            assert cell_ok(ours_f, paper), f"{model} {p} at V/f: ours {ours_f:.5f}, paper {paper}"
            if mismatch and p == "front":
                assert abs(ours - paper) <= 0.3 * paper + LAST_DIGIT
            else:
                assert cell_ok(ours, paper), f"{model} {p}: ours {ours:.5f}, paper {paper}"
    # the paper's sign of the difference: the linear model is at most slightly below the non-linear one
    for p in POINTS:
        assert -2.0 < res.compare.max_diff_pct[p] < 0.5


def test_step_beyond_the_stability_limit_is_refused():
    with pytest.raises(SimulationError, match="stability limit"):
        simulate(Scenario(speed_kmh=100, track={"type": "isolated", "amplitude_mm": 1.0}, step_s=0.009,
                          models=["nonlinear"], duration_s=2))


def test_linear_run_above_the_critical_speed_fails_with_a_reason():
    with pytest.raises(SimulationError, match="critical speed"):
        simulate(Scenario(speed_kmh=390, track={"type": "isolated", "amplitude_mm": 1.0}, models=["linear"],
                          duration_s=60))
