"""EN 12299 Wd weighting and comfort values, Sperling's Wz: checked against the standards' own numbers."""

import json
import math

import numpy as np
import pytest

from raildyn_core.post import comfort as c
from raildyn_core.post.timeseries import TimeSeries

FS = 200.0  # the scenario's default output sample rate


def _series(acc: np.ndarray, fs: float = FS) -> TimeSeries:
    n = acc.shape[1]
    z4 = np.zeros((4, n))
    return TimeSeries(np.arange(n) / fs, acc, np.zeros((8, n)), z4, z4, z4)


def _sine(f_hz: float, amp: float, duration_s: float, fs: float = FS) -> np.ndarray:
    return amp * np.sin(2 * np.pi * f_hz * np.arange(int(round(duration_s * fs))) / fs)


# ---------------------------------------------------------------------------------------------- Wd


def test_analog_wd_matches_iso_2631_1_table_3_at_every_band():
    # Tolerance 0.5 %: Table 3 prints three significant digits of the Annex A transfer function at the
    # nominal band frequencies (rounding alone is up to 0.5 % at 0.1 Hz).
    f = np.array(sorted(c.WD_TABLE3))
    expected = np.array([c.WD_TABLE3[k] for k in f])
    np.testing.assert_allclose(c.wd_gain(f), expected, rtol=5e-3)


def test_iso_table_3_wd_10hz_entry_is_a_misprint_of_the_transfer_function():
    # ISO 2631-1 Table 3 prints 0.212 at 10 Hz; Annex A gives 0.2017, and so does the 1/f trend of the
    # neighbours (0.253 at 8 Hz, 0.161 at 12.5 Hz). We use 0.202 and keep the printed value on record.
    assert c.wd_gain(10.0) == pytest.approx(0.2017, abs=1e-4)
    assert c.WD_TABLE3_PRINTED_10HZ / float(c.wd_gain(10.0)) - 1 == pytest.approx(0.051, abs=0.002)
    assert c.wd_gain(8.0) * 8.0 == pytest.approx(c.wd_gain(12.5) * 12.5, rel=0.02)


def test_wd_defining_frequencies_and_constants():
    # ISO 2631-1 Table A.2 for Wd: f1 = 0.4 Hz, f2 = 100 Hz, f3 = f4 = 2 Hz, Q4 = 0.63, K = 1
    assert (c.WD_F1_HZ, c.WD_F2_HZ, c.WD_F3_HZ, c.WD_F4_HZ, c.WD_Q4, c.WD_K) == (0.4, 100.0, 2.0, 2.0, 0.63, 1.0)
    # the band-limiting Butterworth sections are -3 dB at their corners; with f3 = f4 the transition
    # section's gain at f4 is |1 + j| / |j / Q4| = sqrt(2) Q4
    s = 2j * math.pi * c.WD_F1_HZ
    w1 = 2 * math.pi * c.WD_F1_HZ
    assert abs(s**2 / (s**2 + w1 / c.WD_Q1 * s + w1**2)) == pytest.approx(1 / math.sqrt(2))
    transition_at_f4 = math.sqrt(2) * c.WD_Q4
    band_at_f4 = float(c.wd_gain(c.WD_F4_HZ)) / transition_at_f4
    assert band_at_f4 == pytest.approx(1.0, abs=0.01)  # the band limits hardly act at 2 Hz


@pytest.mark.parametrize("fs", [200.0, 500.0, 1000.0])
def test_digital_wd_gain_matches_the_standard_table(fs):
    # Tolerance: 0.6 % up to 4 Hz (table rounding plus prewarped bilinear error), and the bilinear
    # warping bound (pi f / fs)^2 / 3 + 0.6 % above, e.g. 3.9 % at 20 Hz for fs = 200 Hz.
    f = np.array([k for k in sorted(c.WD_TABLE3) if k <= 20.0])
    table = np.array([c.WD_TABLE3[k] for k in f])
    digital = c.wd_digital_gain(f, fs)
    tol = 6e-3 + np.where(f > 4.0, (math.pi * f / fs) ** 2 / 3, 0.0)
    assert np.all(np.abs(digital / table - 1) <= tol), np.abs(digital / table - 1)
    # and the corners are exact (prewarping)
    for f_corner in (c.WD_F1_HZ, c.WD_F4_HZ):
        assert c.wd_digital_gain(f_corner, fs)[0] == pytest.approx(float(c.wd_gain(f_corner)), rel=1e-4)


def test_weighted_sine_has_the_table_gain_in_steady_state():
    for f0 in (0.5, 1.0, 2.0, 4.0):
        x = _sine(f0, 1.0, 40.0)
        y = c.wd_weighted(x, FS)[int(20 * FS):]  # after the filter's start-up transient
        rms_ratio = np.sqrt(np.mean(y**2)) / (1 / math.sqrt(2))
        assert rms_ratio == pytest.approx(c.WD_TABLE3[f0], rel=6e-3)


def test_wd_rejects_too_low_sample_rate():
    with pytest.raises(ValueError):
        c.wd_sos(5.0)


# ---------------------------------------------------------------------------------------------- no scipy.signal
# The run path designs and applies Wd without scipy.signal (its import was a third of start-up); scipy.signal
# is the reference here.


@pytest.mark.parametrize("fs", [50.0, 200.0, 500.0, 1000.0])
def test_closed_form_bilinear_rows_equal_scipys_tf2sos_of_bilinear(fs):
    from scipy.signal import bilinear, tf2sos

    ref = []
    for b, a, f_warp in c._wd_sections():
        if f_warp >= c._LOWPASS_MAX_NYQUIST_FRACTION * fs / 2:
            continue
        w = 2 * math.pi * f_warp
        bz, az = bilinear(b, a, fs=w / (2.0 * math.tan(w / (2.0 * fs))))
        ref.append(tf2sos(bz, az))
    ref_sos = np.vstack(ref)
    sos = c.wd_sos(fs)
    assert sos.shape == ref_sos.shape == ((3 if fs >= 500.0 else 2), 6)  # the 100 Hz low pass from 500 Hz up
    np.testing.assert_allclose(sos, ref_sos, rtol=1e-12, atol=1e-12)


def _records(n: int = 12001) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    t = np.arange(n) / FS
    broadband = np.convolve(rng.normal(size=n), np.ones(5) / 5, mode="same") + 0.2  # with a mean to carry
    harmonic = 0.1 * np.sin(2 * np.pi * 0.78 * t + 0.4) + 0.03 * np.sin(2 * np.pi * 6.3 * t)
    return {"broadband": broadband, "harmonic": harmonic}


@pytest.mark.parametrize("kind", ["broadband", "harmonic"])
@pytest.mark.parametrize("fs", [200.0, 500.0])
def test_compiled_wd_filter_equals_scipys_sosfilt_1d_and_2d(kind, fs):
    from scipy.signal import sosfilt

    x = _records()[kind]
    sos = c.wd_sos(fs)
    ref = sosfilt(sos, x)
    y = c.wd_weighted(x, fs)
    assert y.shape == x.shape
    np.testing.assert_allclose(y, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    rows = np.vstack([x, -0.5 * x[::-1], np.zeros_like(x)])  # rows filtered independently, each from rest
    ref2 = sosfilt(sos, rows, axis=-1)
    y2 = c.wd_weighted(rows, fs)
    assert y2.shape == rows.shape
    np.testing.assert_allclose(y2, ref2, rtol=1e-12, atol=1e-12 * np.abs(ref2).max())
    np.testing.assert_array_equal(y2[0], y)  # the first row is the 1-D record's own filtering


def test_compiled_sosfilt_takes_any_rows_and_refuses_bad_input():
    from scipy.signal import butter, sosfilt

    from raildyn_core.post import iir
    sos = butter(4, [0.05, 0.3], btype="band", output="sos")  # 4 sections, not Wd's
    x = np.random.default_rng(3).normal(size=(2, 3000))[:, ::2]  # a strided view
    np.testing.assert_allclose(iir.sosfilt(sos, x), sosfilt(sos, x), rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError):
        iir.sosfilt(sos[:, :5], x)
    with pytest.raises(ValueError):
        iir.sosfilt(2 * sos, x)  # a0 != 1
    with pytest.raises(ValueError):
        iir.sosfilt(sos, x.reshape(2, 3, -1))


# ---------------------------------------------------------------------------------------------- EN 12299


def test_continuous_comfort_windows_and_p95():
    # a_y = 0.1 sin(2 pi 1 Hz t): C_Cy = 0.1 / sqrt(2) x Wd(1 Hz) = 0.0707 x 1.011 in every 5 s window
    acc = np.vstack([_sine(1.0, 0.1, 40.0), _sine(1.0, 0.2, 40.0), np.zeros(int(40 * FS))])
    out = c.comfort(_series(acc), start_s=10.0)
    json.dumps(out)
    centre = out["centre"]
    assert centre["en12299_n_windows"] == 6
    expected = 0.1 / math.sqrt(2) * 1.011
    np.testing.assert_allclose(centre["en12299_cc_y_ms2"], expected, rtol=2e-3)
    assert centre["en12299_cc_y_p95_ms2"] == pytest.approx(expected, rel=2e-3)
    assert centre["en12299_n_mv_y"] == pytest.approx(6 * expected, rel=2e-3)
    assert out["front"]["en12299_cc_y_p95_ms2"] == pytest.approx(2 * expected, rel=2e-3)
    assert out["rear"]["en12299_cc_y_p95_ms2"] == 0.0


def test_p95_is_the_95th_percentile_of_the_5s_values():
    # amplitude steps up every 5 s: 20 windows with r.m.s. k x Wd(2 Hz) / sqrt(2), k = 1..20
    fs = 100.0
    k = np.repeat(np.arange(1, 21), int(5 * fs)).astype(float)
    x = 0.01 * k * np.sin(2 * np.pi * 2.0 * np.arange(k.size) / fs)
    cc = c.continuous_comfort(c.wd_weighted(x, fs), fs)
    assert cc.size == 20
    # windows 2..20 are away from the steps' filter transients: they grow linearly with k
    np.testing.assert_allclose(cc[1:] / np.arange(2, 21), cc[10] / 11, rtol=0.02)
    assert float(np.percentile(cc, 95)) == pytest.approx(cc[18] + 0.05 * (cc[19] - cc[18]))


def test_short_run_has_no_p95():
    acc = np.vstack([_sine(1.0, 0.1, 4.0)] * 3)
    out = c.comfort(_series(acc))
    assert out["centre"]["en12299_n_windows"] == 0
    assert out["centre"]["en12299_cc_y_p95_ms2"] is None and out["centre"]["en12299_n_mv_y"] is None
    assert out["centre"]["sperling_wz"] is not None


# ---------------------------------------------------------------------------------------------- Sperling


def test_sperling_lateral_weighting_by_hand_at_1hz():
    # B_v(1) = 0.588 sqrt((1.911 + 0.0625) / ((1 - 0.277)^2 + (1.563 - 0.0368)^2))
    #        = 0.588 sqrt(1.9735 / (0.522729 + 2.32928644)) = 0.588 x 0.831846 = 0.489125
    # B_y(1) = 1.25 x 0.489125 = 0.611407
    assert float(c.sperling_weighting_lateral(1.0)) == pytest.approx(0.611407, abs=2e-6)


@pytest.mark.parametrize("method", ["energy", "sum10"])
def test_sperling_wz_of_a_pure_sinusoid_equals_the_hand_value(method):
    # a = 0.1 m/s^2 = 10 cm/s^2 peak at 1 Hz: Wz = (a^3 B^3)^(1/10) = (10 x 0.611407)^0.3
    #    = 6.11407^0.3 = exp(0.3 x 1.810591) = 1.72147
    x = _sine(1.0, 0.1, 30.0)
    assert c.sperling_wz(x, FS, method=method) == pytest.approx(1.72147, abs=1e-4)


def test_sperling_wz_scales_as_amplitude_to_the_power_0_3_and_is_leakage_robust():
    x = _sine(1.03, 0.1, 30.0)  # not on an FFT line: its energy leaks into neighbours
    hand = (10.0 * float(c.sperling_weighting_lateral(1.03))) ** 0.3
    assert c.sperling_wz(x, FS) == pytest.approx(hand, rel=2e-3)
    assert c.sperling_wz(4 * x, FS) / c.sperling_wz(x, FS) == pytest.approx(4**0.3, rel=1e-9)


def test_sperling_two_components_combine_by_the_summation_rule():
    x = _sine(1.0, 0.1, 30.0) + _sine(4.0, 0.05, 30.0)
    w1 = (10.0 * float(c.sperling_weighting_lateral(1.0))) ** 0.3
    w2 = (5.0 * float(c.sperling_weighting_lateral(4.0))) ** 0.3
    assert c.sperling_wz(x, FS, method="sum10") == pytest.approx((w1**10 + w2**10) ** 0.1, rel=1e-6)
    assert c.sperling_wz(x, FS, method="energy") == pytest.approx((w1 ** (20 / 3) + w2 ** (20 / 3)) ** 0.15,
                                                                  rel=1e-6)
    with pytest.raises(ValueError):
        c.sperling_wz(x, FS, method="other")


def _sperling_energy_on_own_lines(x, fs):
    # the definition on the record's own n FFT lines, written out here (no padding)
    X = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(x.size, 1.0 / fs)
    band = (f >= 0.5) & (f <= 30.0)
    return float(np.sum((100.0 * 2.0 * np.abs(X[band]) / x.size * c.sperling_weighting_lateral(f[band])) ** 2)
                 ** 0.15)


@pytest.mark.parametrize("n", [6001, 60001])  # 17 x 353 and 29 x 2069: padded to an FFT-friendly length
def test_sperling_energy_on_a_padded_spectrum_equals_the_own_line_sum(n):
    rng = np.random.default_rng(11)
    t = np.arange(n) / FS
    broadband = np.convolve(rng.normal(size=n), np.ones(20) / 20, mode="same")
    for x in (broadband, 0.1 * np.sin(2 * np.pi * 1.37 * t) + 0.02 * np.sin(2 * np.pi * 7.1 * t)):
        assert c.sperling_wz(x, FS) == pytest.approx(_sperling_energy_on_own_lines(x, FS), rel=2e-4)


def test_sperling_ignores_content_outside_0_5_to_30_hz():
    x = _sine(0.2, 0.5, 50.0) + _sine(40.0, 0.5, 50.0)
    assert c.sperling_wz(x, FS) == pytest.approx(0.0, abs=1e-3)


def test_comfort_compare_uses_linear_minus_nonlinear_over_nonlinear():
    lin = c.comfort(_series(np.vstack([_sine(1.0, 0.11, 20.0)] * 3)))
    non = c.comfort(_series(np.vstack([_sine(1.0, 0.10, 20.0)] * 3)))
    cmp = c.comfort_compare({"linear": lin, "nonlinear": non})
    assert cmp["en12299_cc_y_p95_diff_pct"]["centre"] == pytest.approx(10.0, rel=1e-3)
    assert cmp["sperling_wz_diff_pct"]["front"] == pytest.approx((1.1**0.3 - 1) * 100, rel=1e-3)
    assert c.comfort_compare({"linear": lin}) is None
