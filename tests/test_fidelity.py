"""``"models": ["auto"]``: the friction-aware predictor of raildyn_core/simulation/fidelity.py.

Its pieces against what they must satisfy (Polach's curve, Kalker's forces as the linear model applies
them), the issue's two measured failures, the calibrated region, and a seeded random check over that
region (slow) drawn independently of the calibration sweep (bench/auto_fidelity_sweep.py, seed 101).
"""

import math
import time

import numpy as np
import pytest
from pydantic import ValidationError

from raildyn_core.errors import SimulationError
from raildyn_core.models import linear
from raildyn_core.models.params import N_Q, N_STATE, wheelset_index
from raildyn_core.post.timeseries import TimeSeries
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation import fidelity as F
from raildyn_core.simulation.simulate import estimate_wall_time_s, simulate


def _auto(**kw):
    return simulate(Scenario(models=["auto"], **kw)).result


def _truth(**kw):
    return simulate(Scenario(models=["linear", "nonlinear"], **kw)).result.validity.linear_model_valid


# ------------------------------------------------------------------ Polach's curve and R(u)
def test_polach_curve_starts_with_kalkers_slope_and_saturates_at_mu_n():
    k = np.array([1e-5, 1e-4])
    assert np.allclose(F.polach_phi(k) / k, 4.0 / math.pi, rtol=1e-8)  # mu N phi ~ G a b c nu (Kalker)
    assert float(F.polach_phi(1e4)) == pytest.approx(1.0, abs=1e-9)
    kk = np.linspace(0, 20, 2001)
    assert np.all(np.diff(F.polach_phi(kk)) > 0)


def test_creepage_ratio_inverts_polachs_curve_and_grows_with_adhesion_use():
    u = np.linspace(0.01, 0.98, 98)
    R = F.creepage_ratio(u)
    # same force: phi(kappa_nl) = u with kappa_nl = R kappa_lin and kappa_lin = (pi / 4) u
    assert np.allclose(F.polach_phi(math.pi / 4 * u * R), u, atol=1e-6)
    assert float(F.creepage_ratio(0.0)) == 1.0 and np.all(np.diff(R) > 0)
    assert np.isinf(F.creepage_ratio(1.0)) and np.isinf(F.creepage_ratio(1.5))


# ------------------------------------------------------------------ Kalker's forces rebuilt
def test_kalker_forces_at_rest_are_the_static_spin_force():
    """On an ideal track the only creep force is the spin one, chi_s Q_w gamma_w per wheel (39)-(41)."""
    sc = Scenario(speed_kmh=160, track={"type": "isolated", "amplitude_mm": 0.0}, models=["linear"],
                  duration_s=2.0)
    sim = simulate(sc)
    P = F.linear_params(sc)
    _, _, chi_s = linear.kalker_constants(P)
    T = F.kalker_forces(sim.timeseries["linear"], P)
    assert np.allclose(T, chi_s * P.Q_w * P.gamma_w, rtol=1e-9)
    assert chi_s * P.gamma_w == pytest.approx(0.791 * 0.0495, rel=2e-3)  # docs/physics.md's chi_s


def test_kalker_forces_rebuilt_from_the_creepage_rows_match_the_state():
    """The yaw rate recovered from nu_x1 - nu_x2 gives the spin of the geometry (25) linearised: the
    forces rebuilt from the output rows equal Kalker's law applied to the state itself."""
    sc = Scenario(speed_kmh=180, track={"type": "isolated", "amplitude_mm": 1.0}, models=["linear"])
    P = F.linear_params(sc)
    rng = np.random.default_rng(5)
    n = 50
    X, U = 1e-3 * rng.normal(size=(N_STATE, n)), 1e-3 * rng.normal(size=(8, n))
    Cc, Dc = linear.creepage_rows(P)
    Cy, Dy = linear.relative_displacement_rows()
    d = Cy @ X + Dy @ U
    ts = TimeSeries(np.arange(n) * 0.01, np.zeros((3, n)), np.zeros((8, n)), U[:4] * 1e3, d * 1e3,
                    np.zeros((4, n)), creepage_components=Cc @ X + Dc @ U)
    chi_x, chi_y, chi_s = linear.kalker_constants(P)
    want = np.empty((8, n))
    for j in range(4):
        w = wheelset_index(j)
        dal = X[N_Q + w + 1]  # the wheelset's yaw rate
        nx1, nx2, ny = linear.linear_creepages(d[j], X[N_Q + w], X[w + 1], dal, X[2 * N_Q + j], U[4 + j], P)
        spin = dal / P.V - P.eps_w * d[j] / (P.e_w * P.r_w)
        for k, (nx, s) in enumerate(((nx1, spin - P.gamma_w / P.r_w), (nx2, spin + P.gamma_w / P.r_w))):
            want[2 * j + k] = P.Q_w * np.hypot(chi_x * nx, chi_y * ny + chi_s * P.r_w * s)
    np.testing.assert_allclose(F.kalker_forces(ts, P), want, rtol=1e-9)


# ------------------------------------------------------------------ the issue's measured failures
@pytest.mark.parametrize("label,kw", [
    ("mu 0.2", {"speed_kmh": 200, "vehicle": {"mu": 0.2},
                "track": {"type": "harmonic", "amplitude_mm": 18.6, "wavelength_m": 45.91}}),
    ("sway resonance", {"speed_kmh": 200, "track": {"type": "harmonic", "amplitude_mm": 32.0,
                                                     "wavelength_m": 120.0}}),
])
def test_the_issues_failures_are_answered_by_the_nonlinear_model(label, kw):
    r = _auto(**kw)
    f = r.fidelity
    assert f is not None and f.in_region, label
    if f.used == "linear":  # kept only where the non-linear run confirms it
        assert _truth(**kw), f"{label}: {f.reason}"
    else:
        assert set(r.models) == {"linear", "nonlinear"}
        assert not r.validity.linear_model_valid  # the non-linear run's verdict: invalid, as the issue measured
        # the linear creepage alone (~1.1e-3 x 1.35 < 1.5e-3) would have kept it: the adhesion use decides
        assert f.predicted["creepage"] * 1.35 < 0.0015
        assert f.predicted["adhesion_use"] >= F.ADHESION_LIMIT and "adhesion" in f.reason
    assert all(math.isfinite(v) for v in f.predicted.values())  # saturated, yet JSON (no infinity)


def test_lower_friction_raises_the_predicted_creepage_not_the_linear_one():
    kw = {"speed_kmh": 160, "track": {"type": "isolated", "amplitude_mm": 4.0, "length_m": 40.0}}
    hi, lo = _auto(vehicle={"mu": 0.45}, **kw).fidelity.predicted, _auto(vehicle={"mu": 0.15}, **kw).fidelity.predicted
    assert hi["creepage"] == pytest.approx(lo["creepage"], rel=1e-12)  # the linear model lacks mu
    assert lo["adhesion_use"] == pytest.approx(hi["adhesion_use"] * 0.45 / 0.15, rel=1e-9)
    assert lo["predicted_creepage"] > hi["predicted_creepage"] >= hi["creepage"]


# ------------------------------------------------------------------ the region
@pytest.mark.parametrize("kw,word", [
    ({"vehicle": {"k_yr": 5e7}}, "k_yr"),
    ({"vehicle": {"mu": 0.05}}, "mu = 0.05"),
    ({"speed_kmh": 20.0}, "speed 20"),
    ({"creepage_limit": 0.005}, "creepage_limit"),
    ({"track": {"type": "isolated", "amplitude_mm": 0.5, "length_m": 400.0}}, "defect length"),
])
def test_outside_the_calibrated_region_auto_runs_the_nonlinear_model_and_says_why(kw, word):
    base = {"speed_kmh": 120.0, "track": {"type": "isolated", "amplitude_mm": 0.5}, **kw}
    r = _auto(**base)
    f = r.fidelity
    assert f.used == "nonlinear" and f.in_region is False and f.region == F.REGION
    assert "outside the region" in f.reason and word in f.reason
    assert set(r.models) == {"linear", "nonlinear"}


def test_inside_the_region_a_small_input_keeps_the_linear_result():
    r = _auto(speed_kmh=160, track={"type": "harmonic", "amplitude_mm": 0.5, "frequency_hz": 0.78}, duration_s=10)
    f = r.fidelity
    assert f.used == "linear" and f.in_region and "valid with margin" in f.reason
    assert list(r.models) == ["linear"]
    assert max(f.predicted[k] for k in ("adhesion_ratio", "creepage_ratio", "displacement_ratio")) < 1


def test_a_large_defect_runs_the_nonlinear_model():
    r = _auto(speed_kmh=100, track={"type": "isolated", "amplitude_mm": 10.0})
    assert r.fidelity.used == "nonlinear" and "half the clearance" in r.fidelity.reason
    assert not r.validity.linear_model_valid


def test_margins_are_above_one_and_the_adhesion_limit_below_saturation():
    assert F.CREEPAGE_MARGIN > 1.0 and F.DISPLACEMENT_MARGIN > 1.0 and 0.0 < F.ADHESION_LIMIT < 1.0


def test_auto_must_stand_alone_and_is_budgeted_as_both_models():
    track = {"type": "harmonic", "amplitude_mm": 0.5, "frequency_hz": 0.78}
    with pytest.raises(ValidationError, match='"auto" chooses the models itself'):
        Scenario(speed_kmh=100, track=track, models=["auto", "linear"])
    kw = {"speed_kmh": 100, "track": track, "duration_s": 20}
    assert estimate_wall_time_s(Scenario(models=["auto"], **kw)) >= \
        estimate_wall_time_s(Scenario(models=["linear", "nonlinear"], **kw))


def test_above_the_linear_critical_speed_auto_runs_the_nonlinear_model():
    r = _auto(speed_kmh=265, track={"type": "isolated", "amplitude_mm": 1.0}, duration_s=6)
    assert r.fidelity.used == "nonlinear" and "unstable" in r.fidelity.reason and r.fidelity.in_region is False
    assert list(r.models) == ["nonlinear"]


def test_the_creepage_components_are_not_stored():
    sim = simulate(Scenario(speed_kmh=100, track={"type": "isolated", "amplitude_mm": 1.0}, models=["linear"],
                            duration_s=2))
    ts = sim.timeseries["linear"]
    assert ts.creepage_components is not None and ts.creepage_components.shape == (12, ts.t_s.size)
    assert TimeSeries.from_npz_bytes(ts.to_npz_bytes()).creepage_components is None


# ------------------------------------------------------------------ the random check (slow)
#: another seed than the calibration sweep's (bench/auto_fidelity_sweep.py SEED = 101)
CHECK_SEED = 20_261_220
CHECK_CASES = 200


@pytest.mark.slow
def test_auto_never_keeps_a_linear_result_the_nonlinear_run_calls_invalid_over_the_region():
    rng = np.random.default_rng(CHECK_SEED)
    t0 = time.perf_counter()
    misses, kept, confirmed = [], 0, 0
    for _ in range(CHECK_CASES):
        case = F.random_case(rng)
        try:
            auto = _auto(**case)
        except SimulationError:  # auto ran the non-linear model and it failed (wheel lift): not kept
            continue
        assert auto.fidelity.in_region, (case["speed_kmh"], case["vehicle"], auto.fidelity.reason)
        truth = auto.validity.linear_model_valid if auto.fidelity.used == "nonlinear" else _truth(**case)
        kept += auto.fidelity.used == "linear"
        confirmed += truth
        if auto.fidelity.used == "linear" and not truth:
            misses.append({k: v for k, v in case.items() if k != "track"} | {"track": case["track"]["type"]})
    wall = time.perf_counter() - t0
    assert not misses, misses
    # not vacuous: the rule still keeps at least half of the confirmed-valid cases
    assert kept >= 0.5 * confirmed > 0, (kept, confirmed)
    # the runtime is reported, not asserted (a loaded machine is no failure): about 60 s on one core
    print(f"{CHECK_CASES} cases: kept linear {kept}, confirmed valid {confirmed}, misses 0, {wall:.0f} s")
