"""Welch PSD of the carbody accelerations: the peak sits at the signal's frequency with the right power."""

import json

import numpy as np
import pytest

from raildyn_core.post.spectra import dominant_frequencies, psd, sample_rate_hz, welch_psd
from raildyn_core.post.timeseries import TimeSeries

FS = 200.0


def _series(acc: np.ndarray, fs: float = FS) -> TimeSeries:
    n = acc.shape[1]
    z4 = np.zeros((4, n))
    return TimeSeries(np.arange(n) / fs, acc, np.zeros((8, n)), z4, z4, z4)


def _sine(f_hz: float, amp: float, duration_s: float = 60.0, fs: float = FS) -> np.ndarray:
    t = np.arange(int(duration_s * fs)) / fs
    return amp * np.sin(2 * np.pi * f_hz * t + 0.3)


def test_sine_peaks_at_its_frequency_with_parseval_power():
    amp, f0 = 0.05, 1.21  # m/s^2, Hz: the paper's third excitation frequency
    x = _sine(f0, amp)
    f, p, res = welch_psd(x, FS, nperseg_s=10.0)
    assert res == pytest.approx(0.1)
    assert abs(f[np.argmax(p)] - f0) <= res / 2
    # Parseval: the integral of the one-sided PSD is the variance, amp^2 / 2 for a sinusoid
    assert np.sum(p) * res == pytest.approx(amp**2 / 2, rel=0.02)
    assert np.sum(p) * res == pytest.approx(np.var(x), rel=0.02)


def test_psd_output_is_json_ready_small_and_lists_dominant_frequencies():
    acc = np.vstack([_sine(0.46, 0.02), _sine(0.78, 0.03) + _sine(3.0, 0.01), _sine(1.21, 0.01)])
    out = psd(_series(acc), nperseg_s=20.0, fmax_hz=20.0)
    json.dumps(out)  # plain floats and lists only
    assert out["resolution_hz"] == pytest.approx(0.05)
    assert out["window"] == "hann"
    f = np.asarray(out["frequency_hz"])
    assert f[0] == 0.0 and f[-1] <= 20.0 and len(f) == 401
    assert set(out["psd"]) == {"centre", "front", "rear"}
    assert all(len(v) == len(f) for v in out["psd"].values())
    res = out["resolution_hz"]
    assert abs(out["dominant_hz"]["centre"][0] - 0.46) <= res / 2 + 1e-9
    front = out["dominant_hz"]["front"]
    assert abs(front[0] - 0.78) <= res / 2 + 1e-9 and abs(front[1] - 3.0) <= res / 2 + 1e-9
    assert abs(out["dominant_hz"]["rear"][0] - 1.21) <= res / 2 + 1e-9
    # power of each point is preserved within the reported band
    for i, point in enumerate(("centre", "front", "rear")):
        power = np.sum(out["psd"][point]) * res
        assert power == pytest.approx(np.var(acc[i]), rel=0.03)


def test_psd_start_s_restricts_the_window():
    x = np.concatenate([np.zeros(int(10 * FS)), _sine(2.0, 0.1, 20.0)])
    acc = np.vstack([x, x, x])
    out = psd(_series(acc), start_s=10.0)
    assert out["evaluation_window_s"][0] == pytest.approx(10.0)
    assert np.sum(out["psd"]["centre"]) * out["resolution_hz"] == pytest.approx(0.1**2 / 2, rel=0.03)


def test_leakage_at_0hz_of_a_low_frequency_sine_is_not_reported():
    # a 0.46 Hz sine over 10 s segments leaks into the 0 Hz bin above the 0.1 Hz bin
    out = psd(_series(np.vstack([_sine(0.46, 0.02, 30.0)] * 3)))
    assert 0.0 not in out["dominant_hz"]["centre"]
    assert abs(out["dominant_hz"]["centre"][0] - 0.46) <= out["resolution_hz"] / 2 + 1e-9


def test_short_record_uses_one_segment_and_states_the_coarser_resolution():
    x = _sine(2.0, 0.1, duration_s=4.0)
    out = psd(_series(np.vstack([x, x, x])), nperseg_s=10.0)
    assert out["resolution_hz"] == pytest.approx(0.25)


def test_dominant_frequencies_ignores_tiny_peaks_and_orders_by_height():
    f = np.linspace(0, 10, 101)
    p = np.exp(-((f - 2) ** 2) / 0.01) + 0.5 * np.exp(-((f - 5) ** 2) / 0.01) + 1e-6 * np.cos(7 * f) ** 2
    assert dominant_frequencies(f, p, n=3) == pytest.approx([2.0, 5.0])
    assert dominant_frequencies(f, np.zeros_like(f)) == []
    # 0 Hz is never a dominant frequency (window leakage after mean removal); the last bin can be
    assert dominant_frequencies(f, np.exp(-f)) == []
    assert dominant_frequencies(f, np.exp(f))[0] == 10.0


def _find_peaks_reference(f, p, n=3, rel_height=1e-3):
    # the former implementation, on scipy.signal.find_peaks
    from scipy.signal import find_peaks

    idx, props = find_peaks(np.concatenate((p, [0.0])), height=rel_height * float(p.max()))
    return [float(f[i]) for i in idx[np.argsort(props["peak_heights"])[::-1][:n]]]


@pytest.mark.parametrize("seed", range(5))
def test_dominant_frequencies_equal_find_peaks_on_distinct_peaks(seed):
    rng = np.random.default_rng(seed)
    t = np.arange(int(60 * FS)) / FS
    freqs = np.array([0.46, 1.21, 4.0, 9.5]) + rng.uniform(-0.2, 0.2, size=4)  # distinct peaks
    x = sum(rng.uniform(0.01, 0.1) * np.sin(2 * np.pi * f0 * t + rng.uniform(0, 6)) for f0 in freqs)
    x = x + 0.002 * rng.normal(size=t.size)  # a noise floor full of small local maxima
    f, p, _ = welch_psd(x, FS, nperseg_s=10.0)
    for n, rel in ((3, 1e-3), (6, 1e-3), (50, 1e-9)):  # the last: the noise floor's maxima, ordered alike
        assert dominant_frequencies(f, p, n=n, rel_height=rel) == _find_peaks_reference(f, p, n=n, rel_height=rel)
    assert len(dominant_frequencies(f, p, n=50, rel_height=1e-9)) == 50
    top4 = dominant_frequencies(f, p, n=4)
    assert np.all(np.abs(np.sort(top4) - np.sort(freqs)) <= 0.05 + 1e-9)  # each within half the resolution
    # a last bin above its neighbour counts, in both
    p_up = p.copy()
    p_up[-1] = 2 * p.max()
    assert dominant_frequencies(f, p_up)[0] == f[-1] == _find_peaks_reference(f, p_up)[0]


def test_dominant_frequencies_plateau_is_not_a_peak():
    # documented difference from find_peaks: a flat top of equal bins is not a strict maximum
    f = np.arange(7.0)
    p = np.array([0.0, 1.0, 3.0, 3.0, 1.0, 2.0, 0.5])
    assert dominant_frequencies(f, p) == [5.0]
    assert _find_peaks_reference(f, p) == [2.0, 5.0]


def test_hann_window_is_scipys_periodic_hann():
    from scipy.signal import get_window

    for n in (8, 11, 2000, 2001):
        np.testing.assert_allclose(np.hanning(n + 1)[:-1], get_window("hann", n), rtol=0, atol=1e-15)


def test_sample_rate_rejects_non_uniform_time():
    assert sample_rate_hz(np.arange(10) / 50.0) == pytest.approx(50.0)
    with pytest.raises(ValueError):
        sample_rate_hz(np.array([0.0, 0.1, 0.3]))


@pytest.mark.parametrize("n,nperseg_s", [(60001, 10.0), (3001, 10.0), (1999, 2.005)])  # many, one, odd segments
def test_batched_welch_equals_scipys(n, nperseg_s):
    from scipy.signal import welch

    x = np.random.default_rng(4).normal(size=(3, n)) + 0.3  # a mean for the detrend to remove
    f, p, res = welch_psd(x, FS, nperseg_s)
    nperseg = int(min(n, round(nperseg_s * FS)))
    f_ref, p_ref = welch(x, fs=FS, window="hann", nperseg=nperseg, noverlap=nperseg // 2, detrend="constant",
                         scaling="density")
    np.testing.assert_allclose(f, f_ref, rtol=1e-15)
    np.testing.assert_allclose(p, p_ref, rtol=1e-11, atol=1e-14 * p_ref.max())
    assert res == pytest.approx(FS / nperseg)


def test_compact_gives_the_six_digit_values_that_formatting_gives():
    from raildyn_core.post.spectra import _compact

    rng = np.random.default_rng(0)
    v = np.concatenate([10.0 ** rng.uniform(-14, 4, 50000), -(10.0 ** rng.uniform(-8, 3, 1000)),
                        [0.0, 1e-5, 1.0, 10.0, 9.999995, 0.5, 2.5e-7, 123456.5, 0.1 + 0.2]])
    assert _compact(v) == [float(f"{x:.6g}") for x in v]
    assert max(len(repr(x).replace("-", "").replace(".", "").split("e")[0].strip("0")) for x in _compact(v)) <= 6
