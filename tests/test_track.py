"""Track irregularities, paper section 5 a-c, eq. (56)-(63): physics that must hold."""

from __future__ import annotations

import math
import time
from itertools import pairwise

import numpy as np
import pytest
from scipy.signal import welch

from raildyn_core.schema import scenario
from raildyn_core.track import (
    HarmonicIrregularity,
    IsolatedIrregularity,
    MeasuredIrregularity,
    RandomIrregularity,
    build_irregularity,
    front_wheelset_start,
    hermite,
    spectrum,
    wheelset_excitation,
)

A_C, A_B = 9.5, 1.28  # paper Table 1 half distances, m
V100, V200 = 100 / 3.6, 200 / 3.6


def _measured_spec(n=60, first_mm=1.5):
    x = np.linspace(10.0, 10.0 + 2.5 * (n - 1), n)
    z = first_mm + 2.0 * np.sin(x / 7.0) + 0.5 * np.cos(x / 2.3)
    return scenario.MeasuredTrack(type="measured", x_m=x.tolist(), zeta_mm=z.tolist())


SPECS = {
    "harmonic": scenario.HarmonicTrack(type="harmonic", amplitude_mm=0.5, frequency_hz=1.21),
    "isolated": scenario.IsolatedTrack(type="isolated", amplitude_mm=6.0),
    "random": scenario.RandomTrack(type="random", quality="QN2", seed=7, length_m=3000.0),
    "measured": _measured_spec(),
}


# ---------------------------------------------------------------- all types


@pytest.mark.parametrize("irr", [
    HarmonicIrregularity(0.0, 60.98),
    IsolatedIrregularity(0.0, 10.0, 5.0),
    RandomIrregularity(0.0, 2000.0, seed=1),
    MeasuredIrregularity([0.0, 1.0, 2.0, 3.0, 4.0], np.zeros(5)),
], ids=["harmonic", "isolated", "random", "measured"])
def test_zero_amplitude_gives_zero(irr):
    s = np.linspace(-50.0, 2100.0, 5001)
    for q in irr.evaluate(s):
        assert np.all(q == 0.0)


@pytest.mark.parametrize("kind", SPECS)
def test_derivatives_match_finite_differences(kind):
    spec = SPECS[kind]
    irr = build_irregularity(spec, V200, 60.0)
    rng = np.random.default_rng(0)
    if kind == "isolated":
        # d2zeta/ds2 of eq. (59) jumps at the defect ends: stay inside and outside, off the edges
        s = np.concatenate([rng.uniform(5.01, 14.99, 200), rng.uniform(-20.0, 4.99, 50), [20.0, 30.0]])
    elif kind == "measured":
        s = rng.uniform(spec.x_m[0] + 0.01, spec.x_m[-1] - 0.01, 300)
    else:
        s = rng.uniform(-5.0, 2500.0, 300)
    h = 1e-3
    z, dz, ddz = irr.evaluate(s)
    zp, zm = irr.evaluate(s + h)[0], irr.evaluate(s - h)[0]
    dzp, dzm = irr.evaluate(s + h)[1], irr.evaluate(s - h)[1]
    np.testing.assert_allclose(dz, (zp - zm) / (2 * h), rtol=0, atol=1e-5 * np.abs(dz).max())
    np.testing.assert_allclose(ddz, (dzp - dzm) / (2 * h), rtol=0, atol=1e-4 * np.abs(ddz).max())
    np.testing.assert_allclose(ddz, (zp - 2 * z + zm) / h**2, rtol=0, atol=1e-3 * np.abs(ddz).max())


@pytest.mark.parametrize("kind", SPECS)
def test_time_derivatives_are_speed_times_space_derivatives(kind):
    spec = SPECS[kind]
    irr = build_irregularity(spec, V100, 30.0)
    s0 = front_wheelset_start(spec, A_C, A_B)
    t = np.linspace(0.3, 3.0, 400)
    dt = 1e-5
    z, dz, ddz = wheelset_excitation(irr, t, V100, A_C, A_B, s0)
    zp, dzp, _ = wheelset_excitation(irr, t + dt, V100, A_C, A_B, s0)
    zm, dzm, _ = wheelset_excitation(irr, t - dt, V100, A_C, A_B, s0)
    assert z.shape == dz.shape == ddz.shape == (4, t.size)
    np.testing.assert_allclose(dz, (zp - zm) / (2 * dt), rtol=0, atol=1e-5 * np.abs(dz).max())
    if kind != "isolated":  # d2zeta/dt2 of the sin^2 defect steps at its ends
        np.testing.assert_allclose(ddz, (dzp - dzm) / (2 * dt), rtol=0, atol=1e-4 * np.abs(ddz).max())


def test_wheelsets_follow_each_other_by_the_axle_offsets():
    irr = build_irregularity(SPECS["random"], V200, 30.0)
    t = np.linspace(0.0, 20.0, 2001)
    z = wheelset_excitation(irr, t, V200, A_C, A_B)[0]
    for j, offset in enumerate([0.0, 2 * A_B, 2 * A_C, 2 * A_C + 2 * A_B]):
        np.testing.assert_array_equal(z[j], irr.evaluate(V200 * t - offset)[0])


def test_build_rejects_bad_speed_and_duration():
    with pytest.raises(ValueError, match="speed_ms"):
        build_irregularity(SPECS["harmonic"], 0.0, 10.0)
    with pytest.raises(ValueError, match="duration_s"):
        build_irregularity(SPECS["harmonic"], V100, math.nan)


def test_build_accepts_a_dict_spec():
    irr = build_irregularity({"type": "harmonic", "amplitude_mm": 1.0, "wavelength_m": 50.0}, V100, 10.0)
    assert isinstance(irr, HarmonicIrregularity) and irr.amplitude_m == pytest.approx(1e-3)


# ---------------------------------------------------------------- harmonic (56)-(58)


@pytest.mark.parametrize("speed, wavelength", [(V100, 60.98), (V200, 71.22)])
def test_harmonic_wheelset_phases_equal_eq58(speed, wavelength):
    spec = scenario.HarmonicTrack(type="harmonic", amplitude_mm=0.5, wavelength_m=wavelength)
    irr = build_irregularity(spec, speed, 30.0)
    s0 = front_wheelset_start(spec, A_C, A_B)
    assert s0 == pytest.approx(A_C + A_B)
    t = np.linspace(0.0, 30.0, 3001)
    z, dz, ddz = wheelset_excitation(irr, t, speed, A_C, A_B, s0)
    z0, w = 0.5e-3, 2 * math.pi * speed / wavelength
    lead = np.array([A_C + A_B, A_C - A_B, -(A_C - A_B), -(A_C + A_B)]) / speed  # eq. (58), wheelsets 1..4
    arg = w * (t[None, :] + lead[:, None])
    np.testing.assert_allclose(z, z0 * np.cos(arg), rtol=0, atol=1e-12 * z0)
    np.testing.assert_allclose(dz, -z0 * w * np.sin(arg), rtol=0, atol=1e-10 * z0 * w)
    np.testing.assert_allclose(ddz, -z0 * w * w * np.cos(arg), rtol=0, atol=1e-10 * z0 * w * w)


def test_harmonic_wavelength_from_frequency():
    irr = build_irregularity(SPECS["harmonic"], V200, 30.0)
    assert irr.wavelength_m == pytest.approx(V200 / 1.21)


# ---------------------------------------------------------------- isolated (59)


def test_isolated_defect_support_and_peak():
    spec = scenario.IsolatedTrack(type="isolated", amplitude_mm=4.0, length_m=10.0, start_m=5.0)
    irr = build_irregularity(spec, V100, 10.0)
    assert front_wheelset_start(spec, A_C, A_B) == 0.0
    s = np.linspace(-30.0, 60.0, 90001)
    z, dz, ddz = irr.evaluate(s)
    outside = (s < 5.0) | (s > 15.0)
    assert np.all(z[outside] == 0.0) and np.all(dz[outside] == 0.0) and np.all(ddz[outside] == 0.0)
    assert np.all(z[~outside] >= 0.0) and np.all(z[~outside] <= 4e-3)
    assert irr.evaluate(np.array([10.0]))[0][0] == pytest.approx(4e-3, rel=1e-14)
    assert s[np.argmax(z)] == pytest.approx(10.0, abs=1e-3)
    # continuous with its slope at both ends
    assert irr.evaluate(np.array([5.0, 15.0]))[0] == pytest.approx([0.0, 0.0], abs=1e-18)
    assert irr.evaluate(np.array([5.0 + 1e-6]))[1][0] == pytest.approx(0.0, abs=1e-9)


def test_isolated_defect_reaches_wheelsets_in_turn():
    spec = scenario.IsolatedTrack(type="isolated", amplitude_mm=6.0)
    irr = build_irregularity(spec, V100, 10.0)
    t = np.linspace(0.0, 3.0, 30001)
    z = wheelset_excitation(irr, t, V100, A_C, A_B, front_wheelset_start(spec, A_C, A_B))[0]
    first_t = np.array([t[np.argmax(zj > 0.0)] for zj in z])
    expected = (spec.start_m + np.array([0.0, 2 * A_B, 2 * A_C, 2 * A_C + 2 * A_B])) / V100
    np.testing.assert_allclose(first_t, expected, atol=2 * (t[1] - t[0]))


# ---------------------------------------------------------------- random (60)-(63)


def test_ore_b176_constants_reproduce_published_high_level_table():
    # GENSYS TRC_IPSD manual, "ORE B176 high level" lateral PSD, m^2/(1/m), at 50, 10 and 5 m
    n = 1.0 / np.array([50.0, 10.0, 5.0])
    per_cycle = 2 * math.pi * spectrum.ore_b176_alignment_psd(2 * math.pi * n, "high")
    np.testing.assert_allclose(per_cycle, [2.3194e-4, 6.1608e-6, 7.3333e-7], rtol=2e-4)


def test_alignment_limits():
    assert spectrum.alignment_limit_mm("QN1", 100.0) == 4.0  # paper section 5 b
    assert spectrum.alignment_limit_mm("QN2", 200.0) == 6.0
    uic = spectrum.UIC518_ALIGNMENT_LIMITS_MM
    assert spectrum.alignment_limit_mm("QN1", 100.0, uic) == 8.0
    assert spectrum.alignment_limit_mm("QN2", 250.0, uic) == 6.0
    assert spectrum.alignment_limit_mm("QN1", 400.0, uic) == 4.0  # above the last band
    bands = sorted(uic)
    for lo, hi in pairwise(bands):
        assert uic[hi]["QN1"] <= uic[lo]["QN1"] and uic[hi]["QN2"] <= uic[lo]["QN2"]
    assert all(uic[b]["QN2"] > uic[b]["QN1"] for b in bands)
    with pytest.raises(ValueError, match="quality"):
        spectrum.alignment_limit_mm("QN3", 100.0)


def test_random_zeta_adm_from_quality_or_override():
    spec = scenario.RandomTrack(type="random", quality="QN2", length_m=1000.0)
    assert build_irregularity(spec, V100, 10.0).zeta_adm_m == pytest.approx(6e-3)
    spec = spec.model_copy(update={"amplitude_limit_mm": 2.5})
    assert build_irregularity(spec, V100, 10.0).zeta_adm_m == pytest.approx(2.5e-3)


def test_random_track_is_reproducible_and_seed_dependent():
    s = np.linspace(0.0, 2000.0, 20001)
    a = RandomIrregularity(4e-3, 2000.0, seed=11).evaluate(s)
    b = RandomIrregularity(4e-3, 2000.0, seed=11).evaluate(s)
    c = RandomIrregularity(4e-3, 2000.0, seed=12).evaluate(s)
    for qa, qb in zip(a, b, strict=True):
        np.testing.assert_array_equal(qa, qb)
    assert np.abs(a[0] - c[0]).max() > 0.5 * 4e-3


@pytest.mark.parametrize("fade_in_m", [50.0, 0.0])
def test_random_track_max_equals_zeta_adm_and_is_zero_before_the_origin(fade_in_m):
    length = 3000.0
    irr = RandomIrregularity(4e-3, length, seed=5, fade_in_m=fade_in_m)
    s = np.arange(0.0, length, 0.005)  # 5 mm: far finer than the node spacing
    z_max = np.abs(irr.evaluate(s)[0]).max()
    assert z_max == pytest.approx(4e-3, rel=1e-6)
    assert z_max <= 4e-3 * (1 + 1e-9)
    for q in irr.evaluate(np.linspace(-100.0, 0.0, 1001)):
        assert np.all(q == 0.0)
    if fade_in_m > 0:  # eq. (62): the fade-in starts from rest
        assert np.abs(irr.evaluate(np.array([1e-3]))[0]).max() < 1e-10


def direct_sum(irr: RandomIrregularity, s: np.ndarray, block: int = 512) -> tuple[np.ndarray, ...]:
    """zeta, dzeta/ds, d2zeta/ds2 of a random track from the direct sum of eq. (60), faded in by eq. (62)
    with the product rule: len(s) x n_components cosines and sines, for a few thousand points."""
    s = np.asarray(s, dtype=float).reshape(-1)
    r = np.empty((3, s.size))
    u1 = irr.amplitude * irr.omega
    u2 = u1 * irr.omega
    for start in range(0, s.size, block):
        arg = np.outer(s[start:start + block], irr.omega) + irr.phase
        cos, sin = np.cos(arg), np.sin(arg)
        r[0, start:start + block] = cos @ irr.amplitude
        r[1, start:start + block] = -(sin @ u1)
        r[2, start:start + block] = -(cos @ u2)
    k, f, df, d2f = irr._fade(s)
    g0, g1, g2 = r[0, k], r[1, k], r[2, k]
    r[0, k], r[1, k], r[2, k] = f * g0, df * g0 + f * g1, d2f * g0 + 2.0 * df * g1 + f * g2
    return irr.K * r[0], irr.K * r[1], irr.K * r[2]


def test_random_interpolation_matches_direct_sum():
    """Quintic Hermite interpolation of the FFT grid against the direct sum of eq. (60).

    Tolerance, relative to the largest value at the test points: 1e-9 for zeta, 1e-7 for dzeta/ds and
    2e-6 for d2zeta/ds2 (the second derivative is dominated by the 3 m components).
    """
    length = 5000.0
    irr = RandomIrregularity(4e-3, length, seed=2)
    s = np.random.default_rng(1).uniform(-10.0, length, 1500)
    for q, q_direct, tol in zip(irr.evaluate(s), direct_sum(irr, s), [1e-9, 1e-7, 2e-6], strict=True):
        np.testing.assert_allclose(q, q_direct, rtol=0, atol=tol * np.abs(q_direct).max())


def test_random_track_psd_follows_ore_b176():
    """Welch PSD of a 20 km track against K^2 S(Omega), eq. (60) with U_k = sqrt(2 S dOmega).

    In 8 log-spaced bands between 100 m and 5 m wavelength the band-averaged ratio must lie within
    +-15 % of 1 (observed: within 7 % for several seeds); below 2.5 m, outside the 3-150 m band, the
    track must carry under 1 % of the ORE level.
    """
    irr = RandomIrregularity(4e-3, 20000.0, seed=3)
    dx = 0.1
    z = irr.evaluate(np.arange(100.0, 20000.0, dx))[0]
    n, psd = welch(z, fs=1 / dx, nperseg=8192)  # n in cycles/m, psd in m^2/(1/m)
    ore = irr.K**2 * 2 * math.pi * spectrum.ore_b176_alignment_psd(2 * math.pi * n, irr.level)
    edges = 1.0 / np.geomspace(100.0, 5.0, 9)
    for lo, hi in pairwise(edges):
        band = (n >= lo) & (n < hi)
        assert psd[band].mean() / ore[band].mean() == pytest.approx(1.0, abs=0.15)
    beyond = (n > 1 / 2.5) & (n < 1.0)
    assert psd[beyond].mean() < 0.01 * ore[beyond].mean()


def test_random_track_default_length_and_no_repeat():
    spec = scenario.RandomTrack(type="random")
    irr = build_irregularity(spec, V200, 120.0)
    assert irr.length_m == pytest.approx(V200 * 120.0)
    assert irr.period_m >= irr.length_m


def test_random_track_long_run_is_fast_and_small():
    """300 s at 200 km/h sampled every 0.25 ms: 4 x 1.2 million abscissae."""
    speed, duration = V200, 300.0
    irr = build_irregularity(scenario.RandomTrack(type="random", quality="QN1"), speed, duration)
    assert irr.nbytes < 50e6
    t = np.arange(0.0, duration, 0.25e-3)
    start = time.perf_counter()
    z, dz, ddz = wheelset_excitation(irr, t, speed, A_C, A_B)
    elapsed = time.perf_counter() - start
    assert z.shape == (4, t.size)
    assert elapsed < 10.0  # about 1 s here
    assert np.abs(z).max() <= irr.zeta_adm_m * (1 + 1e-9)


def test_spectrum_scaling_is_unscaled_and_has_the_band_variance():
    """"spectrum": K = 1, and over one period the track's mean square is exactly sum U_k^2 / 2, the
    integral of the ORE B176 PSD over the band to the resolution dOmega."""
    band = (3.0, 150.0)
    irr = RandomIrregularity(4e-3, 2000.0, seed=4, fade_in_m=0.0, wavelength_band_m=band, scaling="spectrum")
    assert irr.K == 1.0
    s = np.arange(0.0, irr.period_m, irr.grid_step_m) + 1e-9
    z = irr.evaluate(s)[0]
    om = np.geomspace(2 * math.pi / band[1], 2 * math.pi / band[0], 20001)
    exact = np.trapezoid(spectrum.ore_b176_alignment_psd(om, "low"), om)
    assert np.mean(z * z) == pytest.approx(0.5 * np.sum(irr.amplitude ** 2), rel=1e-9)
    assert np.mean(z * z) == pytest.approx(exact, rel=0.02)
    # the same seed with "paper" scaling is the same shape times K
    paper = RandomIrregularity(4e-3, 2000.0, seed=4, fade_in_m=0.0, wavelength_band_m=band)
    np.testing.assert_allclose(paper.evaluate(s[:1000])[0], paper.K * z[:1000], rtol=1e-12)


@pytest.mark.parametrize("band", [(3.0, 150.0), (1.0, 25.0), (10.0, 1000.0)])
def test_components_lie_in_the_wavelength_band(band):
    spec = scenario.RandomTrack(type="random", wavelength_band_m=list(band), length_m=3000.0)
    irr = build_irregularity(spec, V100, 10.0)
    lam = 2 * math.pi / irr.omega
    d_lam = 2 * math.pi * irr.d_omega / irr.omega ** 2  # half a component spacing, in wavelength
    assert lam.min() >= band[0] - d_lam.max() and lam.max() <= band[1] + d_lam.max()
    assert np.abs(irr.evaluate(np.linspace(0, 3000, 30001))[0]).max() == pytest.approx(4e-3, rel=1e-4)


def test_amplitude_table_and_scaling_options_of_the_spec():
    spec = scenario.RandomTrack(type="random", quality="QN1", length_m=2000.0, amplitude_table="uic518")
    irr = build_irregularity(spec, V100, 10.0)
    assert irr.zeta_adm_m == pytest.approx(8e-3)  # UIC 518, 80-120 km/h, QN1
    assert np.abs(irr.evaluate(np.linspace(0, 2000, 40001))[0]).max() == pytest.approx(8e-3, rel=1e-4)
    assert build_irregularity(spec.model_copy(update={"amplitude_table": "paper"}), V100, 10.0).zeta_adm_m == 4e-3
    unscaled = build_irregularity(spec.model_copy(update={"scaling": "spectrum"}), V100, 10.0)
    assert unscaled.K == 1.0
    # QN2 is the ORE high level: unscaled, its components are sqrt(A_high / A_low) times QN1's
    qn2 = build_irregularity(spec.model_copy(update={"scaling": "spectrum", "quality": "QN2"}), V100, 10.0)
    ratio = math.sqrt(spectrum.ORE_B176_ALIGNMENT["A_high"] / spectrum.ORE_B176_ALIGNMENT["A_low"])
    np.testing.assert_allclose(qn2.amplitude / unscaled.amplitude, ratio, rtol=1e-12)


@pytest.mark.parametrize("band", [[0.5, 150.0], [3.0, 5000.0], [3.0], [40.0, 40.0]])
def test_bad_wavelength_band_is_refused_naming_the_field(band):
    with pytest.raises(ValueError, match="wavelength_band_m"):
        scenario.RandomTrack.model_validate({"type": "random", "wavelength_band_m": band})


def test_a_band_given_longest_first_is_the_same_band():
    given = scenario.RandomTrack.model_validate({"type": "random", "wavelength_band_m": [150.0, 3.0]})
    usual = scenario.RandomTrack.model_validate({"type": "random", "wavelength_band_m": [3.0, 150.0]})
    assert given.wavelength_band_m == [3.0, 150.0] and given.model_dump() == usual.model_dump()


# ---------------------------------------------------------------- measured


def test_measured_interpolates_its_samples_exactly():
    spec = _measured_spec()
    x, z_mm = np.array(spec.x_m), np.array(spec.zeta_mm)
    exact = MeasuredIrregularity(x, z_mm * 1e-3, fade_in_m=0.0)
    np.testing.assert_allclose(exact.evaluate(x)[0], z_mm * 1e-3, rtol=1e-13, atol=0)

    irr = build_irregularity(spec, V100, 10.0)
    assert front_wheelset_start(spec, A_C, A_B) == x[0]
    fade = irr.fade_in_m
    assert 0.0 < fade <= 50.0
    zeta = irr.evaluate(x)[0]
    past = x >= x[0] + fade
    np.testing.assert_allclose(zeta[past], z_mm[past] * 1e-3, rtol=1e-13, atol=0)
    # inside the fade-in: the samples times f of eq. (62); the start is at rest
    f = hermite.quintic_fade(x[~past] - x[0], fade)[0]
    np.testing.assert_allclose(zeta[~past], f * z_mm[~past] * 1e-3, rtol=1e-13, atol=1e-18)
    assert [q[0] for q in irr.evaluate(np.array([x[0]]))] == [0.0, 0.0, 0.0]
    # zero outside the samples' range
    for q in irr.evaluate(np.array([x[0] - 1.0, x[-1] + 1e-9, x[-1] + 100.0])):
        assert np.all(q == 0.0)


def test_measured_fade_in_covers_at_most_a_quarter_of_a_short_record():
    irr = MeasuredIrregularity([0.0, 4.0, 8.0, 12.0, 16.0], [1e-3, 2e-3, 0.0, -1e-3, 1e-3])
    assert irr.fade_in_m == pytest.approx(4.0)


@pytest.mark.parametrize("field, index, bad", [("zeta_mm", 2, math.nan), ("zeta_mm", 0, math.inf),
                                               ("x_m", 4, math.inf)])
def test_measured_rejects_non_finite_values_naming_the_field(field, index, bad):
    x = [0.0, 1.0, 2.0, 3.0, 4.0]
    z = [0.0, 1.0, 0.5, -0.5, 0.2]
    (x if field == "x_m" else z)[index] = bad
    # unvalidated: the request model may refuse NaN itself; build_irregularity must still guard its own input
    spec = scenario.MeasuredTrack.model_construct(type="measured", x_m=x, zeta_mm=z)
    with pytest.raises(ValueError, match=rf"track\.{field}\[{index}\]"):
        build_irregularity(spec, V100, 10.0)
