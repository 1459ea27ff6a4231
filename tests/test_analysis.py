"""Linear-model analysis: eigen-analysis against known systems, critical speed, frequency response
against the time-domain linear model, the applicability domain's amplitude search."""

import numpy as np
import pytest
from pydantic import ValidationError

from raildyn_core.analysis import (
    DomainRequest,
    critical_speed,
    domain,
    frequency_response,
    modes,
    nonlinear_critical_speed,
    root_locus,
)
from raildyn_core.analysis.frequency_response import ellipse_max
from raildyn_core.models.linear import state_space
from raildyn_core.models.modal import eigen_decomposition
from raildyn_core.models.params import pack
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate
from raildyn_core.vehicle import DEFAULT_VEHICLE, contact_constants

POINTS = ("centre", "front", "rear")


# ---------------------------------------------------------------- eigen-analysis on known systems


def _free_wheelset(V, scale):
    """x = [y, alpha, y', alpha']: one wheelset on Kalker's linear creep forces (creep coefficients f11,
    f22 times ``scale``), no suspension, no gravitational stiffness or spin:
    m y'' = -2 f22 (y'/V - alpha),  J alpha'' = -2 f11 (e gamma_e y / r + e^2 alpha' / V)."""
    v = DEFAULT_VEHICLE
    c = contact_constants(v)
    f11, f22 = scale * c.f11, scale * c.f22
    m, J, e, r, g = v.m_w, v.J_zw, v.e_w, v.r_w, v.gamma_e
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2, 2], A[2, 1] = -2 * f22 / (m * V), 2 * f22 / m
    A[3, 0], A[3, 3] = -2 * f11 * e * g / (r * J), -2 * f11 * e * e / (J * V)
    return A


@pytest.mark.parametrize("speed_kmh", [50, 200])
def test_free_wheelset_tends_to_the_kinematic_frequency_with_stiff_creep(speed_kmh):
    v = DEFAULT_VEHICLE
    V = speed_kmh / 3.6
    f_kin = V / (2 * np.pi) * np.sqrt(v.gamma_e / (v.r_w * v.e_w))
    errors = []
    for scale in (1.0, 1e2, 1e4):
        osc = [m for m in eigen_decomposition(_free_wheelset(V, scale)) if m["frequency_hz"] > 0]
        hunt = min(osc, key=lambda m: m["damping_ratio"])  # the free wheelset's (unstable) hunting
        errors.append(abs(hunt["frequency_hz"] / f_kin - 1))
        if scale == 1e4:
            assert abs(hunt["damping_ratio"]) < 1e-4  # the kinematic oscillation is undamped
    assert errors[-1] < 1e-4
    assert errors[0] > errors[1] > errors[2]  # converges as the creep stiffens
    # the sanity figure of docs/physics.md#derived-contact-quantities: kinematic wavelength 10.5 m
    assert 2 * np.pi * np.sqrt(v.r_w * v.e_w / v.gamma_e) == pytest.approx(10.5, abs=0.05)


def test_mass_spring_frequency_and_damping():
    m, k, zeta = 3.0, 1200.0, 0.08
    wn = np.sqrt(k / m)
    A = np.array([[0.0, 1.0], [-k / m, -2 * zeta * wn]])
    (mode,) = eigen_decomposition(A, weights=np.array([0.0, m]))
    assert mode["natural_frequency_hz"] == pytest.approx(wn / (2 * np.pi), rel=1e-12)
    assert mode["frequency_hz"] == pytest.approx(wn * np.sqrt(1 - zeta ** 2) / (2 * np.pi), rel=1e-12)
    assert mode["damping_ratio"] == pytest.approx(zeta, rel=1e-12)
    # overdamped: two real eigenvalues, both listed, damping ratio 1
    A[1, 1] = -2 * 1.5 * wn
    over = eigen_decomposition(A)
    assert len(over) == 2 and all(o["frequency_hz"] == 0 and o["damping_ratio"] == 1 for o in over)


# ---------------------------------------------------------------- the vehicle's modes


@pytest.mark.parametrize("speed_kmh", [100, 200])
def test_three_carbody_modes_of_the_paper(speed_kmh):
    r = modes(speed_kmh)
    assert r["stable"]
    car = [m for m in r["modes"] if m["label"].startswith("carbody") and m["frequency_hz"] > 0]
    assert [m["label"] for m in car] == ["carbody lower sway (yaw-roll)", "carbody yaw",
                                         "carbody upper sway (yaw-roll)"]
    for m, f_paper in zip(car, (0.46, 0.78, 1.21), strict=True):
        assert abs(m["frequency_hz"] - f_paper) < 0.02
        assert abs(m["natural_frequency_hz"] - f_paper) < 0.02
        assert 0 < m["damping_ratio"] < 0.3
    lower, yaw, upper = car
    assert lower["roll_centre_below_cg_m"] > 0 > upper["roll_centre_below_cg_m"]
    assert yaw["participation"]["carbody_yaw"] > 0.9
    # every state is accounted for: 38 = real eigenvalues + 2 x pairs
    n_real = sum(m["frequency_hz"] == 0 for m in r["modes"])
    assert n_real + 2 * (len(r["modes"]) - n_real) == 38
    labels = {m["label"] for m in r["modes"]}
    assert {"bogie hunting", "wheelset spin (creep)"} <= labels


# ---------------------------------------------------------------- critical speed


def _max_re_oscillatory(speed_kmh):
    lam = np.linalg.eigvals(state_space(pack(DEFAULT_VEHICLE, speed_kmh / 3.6))[0])
    return lam[np.abs(lam.imag) > 1e-3 * np.abs(lam)].real.max()


def test_critical_speed_is_a_true_sign_change_of_the_least_damping():
    cs = critical_speed()
    v = cs["critical_speed_kmh"]
    assert 200 < v < 300
    assert cs["bracket_kmh"][0] <= v <= cs["bracket_kmh"][1]
    assert cs["sign_change_verified"]
    assert "hunting" in cs["label"] and 3 < cs["frequency_hz"] < 7
    # independently of the module: the least-damped oscillatory eigenvalue changes sign at v
    assert _max_re_oscillatory(v - 0.05) < 0 < _max_re_oscillatory(v + 0.05)
    assert abs(_max_re_oscillatory(v)) < 1e-3
    # every scanned speed below is stable
    assert all(_max_re_oscillatory(s) < 0 for s in np.arange(20, v - 1, 15))
    # the root locus shows the same crossing on a hunting branch
    loc = root_locus(speeds_kmh=[v - 20, v - 1, v + 1, v + 20])
    crossing = [b for b in loc["modes"] if b["damping_ratio"][1] is not None and b["damping_ratio"][2] is not None
                and b["damping_ratio"][1] > 0 > b["damping_ratio"][2]]
    assert crossing and all("hunting" in b["label"] for b in crossing)


def test_stiffer_primary_yaw_changes_the_critical_speed_and_overrides_are_used():
    base = critical_speed(v_min_kmh=150, v_max_kmh=400)["critical_speed_kmh"]
    soft = critical_speed({"k_xb": 0.5 * DEFAULT_VEHICLE.k_xb}, v_min_kmh=100, v_max_kmh=400)
    assert soft["critical_speed_kmh"] is not None and soft["critical_speed_kmh"] != pytest.approx(base, rel=1e-3)


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_nonlinear_ramp_critical_speed():
    """Decreasing-speed sweep: hunting (a limit cycle near the flange) persists down to the ramp value;
    above the speed where small disturbances grow, the rest state is unstable and hunting cannot die
    out, so the ramp value is at most one step above that onset."""
    r = nonlinear_critical_speed(step_kmh=5.0)
    v_nl, (dead, alive) = r["nonlinear_critical_speed_kmh"], r["bracket_kmh"]
    assert alive == v_nl and alive - dead == pytest.approx(5.0)
    assert abs(v_nl - r["linear_critical_speed_kmh"]) < 40
    assert 3.5 < r["frequency_hz"] < 6
    assert [row["state"] for row in r["sweep"]][-1] == "dead"
    assert all(row["state"] == "hunting" and row["amplitude_mm"] > 1 for row in r["sweep"][:-1])
    assert r["small_disturbance_onset_kmh"] is not None
    assert v_nl <= r["small_disturbance_onset_kmh"] + 5.0 + 1.0


# ---------------------------------------------------------------- frequency response


@pytest.mark.parametrize("speed_kmh", [100, 200])
def test_frequency_response_equals_the_linear_time_domain_steady_state(speed_kmh):
    freqs = [0.46, 0.78, 1.21, 3.0]
    fr = frequency_response(speed_kmh, freqs)
    amp_mm = 0.5
    for k, f in enumerate(freqs):
        sc = Scenario(speed_kmh=speed_kmh, track={"type": "harmonic", "amplitude_mm": amp_mm, "frequency_hz": f},
                      models=["linear"], duration_s=20.0, sample_rate_hz=400)
        res = simulate(sc).result.models["linear"]
        for p in POINTS:
            assert res.acceleration[p].max == pytest.approx(amp_mm * fr["acceleration"][p]["amplitude_per_mm"][k],
                                                            rel=0.01)
        assert res.creepage.max == pytest.approx(amp_mm * fr["creepage_per_mm"]["max"][k], rel=0.01)
        disp = np.array(fr["displacement_mm_per_mm"])[:, k] * amp_mm
        assert np.allclose(res.max_lateral_displacement_mm, disp, rtol=0.01)


def test_creepage_maximum_over_a_period_is_the_ellipse_semi_axis():
    rng = np.random.default_rng(1)
    X = rng.normal(size=20) + 1j * rng.normal(size=20)
    Y = rng.normal(size=20) + 1j * rng.normal(size=20)
    t = np.linspace(0, 2 * np.pi, 20001)[:, None]
    sampled = np.sqrt((X * np.exp(1j * t)).real ** 2 + (Y * np.exp(1j * t)).real ** 2).max(axis=0)
    assert np.allclose(ellipse_max(X, Y), sampled, rtol=1e-7)


def test_frequency_response_phases_follow_the_paper_at_046_hz():
    """Paper, Fig. 6: at 0.46 Hz the three accelerations are in phase; the rear point is the largest."""
    fr = frequency_response(200, [0.46])
    ph = [fr["acceleration"][p]["phase_deg"][0] for p in POINTS]
    assert max(ph) - min(ph) < 30
    amps = {p: fr["acceleration"][p]["amplitude_per_mm"][0] for p in POINTS}
    assert max(amps, key=amps.get) == "rear"


# ---------------------------------------------------------------- applicability domain


def test_linear_domain_limit_scales_as_inverse_creepage_per_mm():
    fr = {v: frequency_response(v, [0.46, 1.21]) for v in (100, 200)}
    tables = {}
    for limit in (0.0005, 0.00025):
        r = domain({"speeds_kmh": [100, 200], "track": {"type": "harmonic", "frequencies_hz": [0.46, 1.21]},
                    "model": "linear", "creepage_limit": limit})
        tables[limit] = r["rows"]
        for row in r["rows"]:
            k = [0.46, 1.21].index(row["frequency_hz"])
            c1 = fr[row["speed_kmh"]]["creepage_per_mm"]["max"][k]
            assert row["limited_by"] == "creepage" and row["converged"]
            assert row["max_creepage_per_mm_linear"] == pytest.approx(c1, rel=1e-9)
            assert row["max_valid_amplitude_mm"] * c1 == pytest.approx(limit, rel=0.011)
            assert row["linear_estimate_mm"] == pytest.approx(limit / c1, rel=1e-9)
    # halving the limit halves every amplitude
    for a, b in zip(tables[0.0005], tables[0.00025], strict=True):
        assert b["max_valid_amplitude_mm"] == pytest.approx(0.5 * a["max_valid_amplitude_mm"], rel=0.011)


def test_nonlinear_domain_brackets_the_limit():
    req = {"speeds_kmh": [200], "track": {"type": "harmonic", "frequencies_hz": [0.78]}}
    (row,) = domain(req)["rows"]
    assert row["converged"] and row["limited_by"] in ("creepage", "flange")
    lo, hi = row["bracket_mm"]
    assert hi - lo <= 0.01 * lo + 1e-9 and row["max_valid_amplitude_mm"] == lo
    assert row["runs"] <= 12
    for a, valid in ((lo, True), (hi, False)):
        sc = Scenario(speed_kmh=200, track={"type": "harmonic", "amplitude_mm": a, "frequency_hz": 0.78},
                      models=["nonlinear"], duration_s=20.0)
        res = simulate(sc).result
        assert res.validity.linear_model_valid is valid
    assert row["creepage_at_limit"] < 0.0015


def test_domain_above_the_critical_speed_and_the_cap():
    rows = domain({"speeds_kmh": [300], "track": {"type": "harmonic", "wavelengths_m": [50.0]}})["rows"]
    assert rows[0]["limited_by"] == "instability" and rows[0]["max_valid_amplitude_mm"] == 0
    capped = domain({"speeds_kmh": [100], "track": {"type": "harmonic", "frequencies_hz": [0.46]},
                     "model": "linear", "max_amplitude_mm": 2.0})["rows"][0]
    assert capped["limited_by"] == "max_amplitude" and capped["max_valid_amplitude_mm"] == 2.0
    assert "cap" in capped["note"] and capped["runs"] == 1


def test_domain_request_is_strict():
    with pytest.raises(ValidationError):
        DomainRequest.model_validate({"speeds_kmh": [100], "track": {"type": "harmonic", "frequencies_hz": [1.0]},
                                      "creepage_limt": 0.001})
    with pytest.raises(ValidationError):
        DomainRequest.model_validate({"speeds_kmh": [100], "track": {"type": "harmonic", "frequencies_hz": [1.0],
                                                                     "wavelengths_m": [20.0]}})
    with pytest.raises(ValidationError):
        DomainRequest.model_validate({"speeds_kmh": [100], "track": {"type": "random", "qualities": ["QN3"]}})
