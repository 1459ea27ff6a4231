"""EN 14363 assessment (raildyn_core/post/en14363.py) against hand-made Y, Q and sum Y signals."""

import math

import numpy as np
import pytest

from raildyn_core.post import en14363
from raildyn_core.post.safety import safety_summary, sum_y_limit_kn, wheel_label

FS = 200.0
Q0 = 57630.0


def _signals(sum_y_right, n, q=Q0):
    """Y (8, n): the whole sum Y on the right wheel of every wheelset, left wheel 0; Q constant."""
    Y = np.zeros((8, n))
    Y[0::2] = sum_y_right
    return Y, np.full((8, n), q)


def test_nadal_formula_by_hand():
    t = math.tan(math.radians(70.0))
    assert en14363.nadal_limit(70.0, 0.36) == pytest.approx((t - 0.36) / (1 + 0.36 * t))
    assert en14363.nadal_limit(70.0, 0.36) == pytest.approx(1.2003, abs=1e-4)
    assert en14363.nadal_limit(70.0, 0.0) == pytest.approx(t)  # no friction: tan of the flange angle


def test_stability_rms_of_known_sine_ignores_quasi_static_force():
    """A 5 kN-amplitude sine at 4 Hz on a 12 kN quasi-static force: the band-passed r.m.s. over 100 m
    is A / sqrt(2), the constant taken out; the limit is half the track shift force limit."""
    V, f, A = 50.0, 4.0, 5000.0
    t = np.arange(int(12 * FS)) / FS  # 600 m
    sy = 12000.0 + A * np.sin(2 * np.pi * f * t)
    lim = sum_y_limit_kn(Q0)
    s = en14363.stability(np.tile(sy, (4, 1)), V, FS, lim)
    assert s["f0_hz"][0] == pytest.approx(f, abs=0.2)
    assert s["sum_y_rms_max_kn"] == pytest.approx(A / math.sqrt(2) / 1e3, rel=0.01)
    assert s["limit_kn"] == pytest.approx(lim / 2)
    assert s["window_complete"] and s["within_limit"]
    # above half the limit: the criterion fails
    big = en14363.stability(np.tile(sy * 10, (4, 1)), V, FS, lim)
    assert not big["within_limit"]


def test_stability_takes_the_worst_100m_window():
    """A sine whose amplitude is A only over 100 m of 800 m: the sliding r.m.s. finds A / sqrt(2) there
    (the 10 m steps land within a step of the burst), not the whole run's r.m.s."""
    V, f, A = 40.0, 3.0, 4000.0
    n = int(20 * FS)  # 800 m
    t = np.arange(n) / FS
    x = V * t
    env = np.where((x >= 300.0) & (x < 400.0), 1.0, 0.05)
    sy = A * env * np.sin(2 * np.pi * f * t)
    s = en14363.stability(sy[None, :], V, FS, 50.0)
    assert s["sum_y_rms_max_kn"] == pytest.approx(A / math.sqrt(2) / 1e3, rel=0.08)
    whole = math.sqrt(np.mean(sy ** 2)) / 1e3
    assert s["sum_y_rms_max_kn"] > 2.5 * whole


def test_percentiles_of_a_ramp_per_section():
    """sum Y rising linearly 0 -> 20 kN over one 250 m section at 180 km/h: the 2 m means sampled every
    0.5 m are evenly spaced values of the ramp, so F1 / F2 are at 0.15 % / 99.85 % of their range."""
    V = 50.0  # 180 km/h: 250 m sections
    cut = en14363.settle_samples(FS)  # the filter's end transient, left out at both ends of a run
    n = int(250.0 / V * FS) + 2 * cut
    x = np.arange(n) / FS * V
    x0, x1 = x[cut], x[n - cut - 1]
    sy = 20000.0 * (x - x0) / (x1 - x0)  # 0 -> 20 kN over the 250 m assessed
    Y, Q = _signals(sy, n)
    p = en14363.assessment(Y, Q, V, FS, 0.8, sum_y_limit_kn(Q0), 0.36, wheel_label)["percentiles"]
    assert p["section_m"] == 250.0 and p["sections"] == 1
    # the 2 m mean of a ramp is the ramp at the window's centre. 2 m = 8 samples of 0.25 m, so the first
    # centre is 3.5 samples in (0.875 m); windows start every 2 samples (0.5 m), the last at sample 992
    # of the 1000 assessed (centre 248.875 m). The ramp: 20 kN over 999 samples, 249.75 m.
    dx = V / FS
    lo, hi = 20.0 * 3.5 * dx / 249.75, 20.0 * (992 + 3.5) * dx / 249.75
    assert p["sum_y_2m_kn"]["F2_99_85"] == pytest.approx(lo + 0.9985 * (hi - lo), rel=1e-3)
    assert p["sum_y_2m_kn"]["F1_0_15"] == pytest.approx(lo + 0.0015 * (hi - lo), rel=1e-3)
    assert p["y_q_2m"]["F2_99_85"] == pytest.approx(p["sum_y_2m_kn"]["F2_99_85"] * 1e3 / Q0, rel=1e-3)


def test_percentiles_of_a_known_distribution_per_section():
    """Sections of independent normal samples with a known sigma per section: F2 is about
    mu + 2.97 sigma (the 99.85 % quantile of the normal law) in each, and the assessed value is that
    of the worst section."""
    rng = np.random.default_rng(7)
    sig = np.array([1.0, 3.0, 2.0])
    x = np.concatenate([rng.normal(0, s, 200000) for s in sig])[None, :]
    lo, hi = en14363.section_percentiles(x, 200000)
    assert hi.shape == (1, 3)
    z = 2.9677  # Phi^-1(0.9985)
    np.testing.assert_allclose(hi[0], z * sig, rtol=0.03)
    np.testing.assert_allclose(lo[0], -z * sig, rtol=0.03)


def test_short_tail_joins_last_section_long_tail_is_its_own():
    x = np.arange(250.0)[None, :]
    assert en14363.section_percentiles(x, 100)[1].shape == (1, 3)  # tail 50 = half: own section
    assert en14363.section_percentiles(x[:, :240], 100)[1].shape == (1, 2)  # tail 40 joins


def test_lowpass_removes_50hz_and_keeps_quasi_static_force():
    """50 Hz noise of 30 kN on a 10 kN force: beyond 20 Hz, the assessed sum Y is the 10 kN; the raw
    maximum still shows the noise."""
    V = 30.0
    n = int(10 * FS)
    t = np.arange(n) / FS
    sy = 10000.0 + 30000.0 * np.sin(2 * np.pi * 50.0 * t + 0.3)
    Y, Q = _signals(sy, n)
    s = safety_summary(Y, Q, V, FS, Q0, mu=0.36)
    assert s["percentiles"]["lowpass_hz"] == 20.0
    assert s["percentiles"]["sum_y_2m_kn"]["F2_99_85"] == pytest.approx(10.0, rel=0.01)
    assert s["sum_y_kn"]["max"] > 35.0  # raw, as before


def test_section_length_by_speed():
    assert [en14363.section_length_m(v) for v in (100, 160, 250)] == [100.0, 250.0, 500.0]


def test_safety_block_of_a_run_carries_the_assessment():
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import simulate

    sc = Scenario(speed_kmh=150.0, track={"type": "harmonic", "amplitude_mm": 2.0, "wavelength_m": 40.0},
                  models=["linear"], duration_s=4.0)
    s = simulate(sc).result.models["linear"].safety
    assert s.stability is not None and s.percentiles is not None and s.nadal is not None
    # a harmonic input at V / lambda: the sum Y band is centred there
    assert s.stability.f0_hz[0] == pytest.approx(150 / 3.6 / 40.0, abs=0.3)
    assert s.percentiles.sum_y_2m_kn.assessed <= s.sum_y_kn.max_sliding_mean + 1e-6
