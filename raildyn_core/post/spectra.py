"""Power spectral density of the carbody lateral accelerations, and their dominant frequencies.

The PSD is Welch's averaged periodogram (Hann window, 50 % overlap, mean removed per segment), one-sided,
in (m/s^2)^2/Hz, so that its integral over frequency is the variance of the signal (Parseval). The
frequency resolution is fs / nperseg and is stated in the output, because a peak read off the PSD is only
known to within that width.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# no scipy.signal here: its import (all of scipy.signal, scipy.stats with it) was 0.5 s of a 2.3-3.0 s
# fresh start-up, for a window and a peak search that numpy does in a few lines
from raildyn_core.post.timeseries import POINTS, TimeSeries

#: Default Welch segment length, s. 10 s gives 0.1 Hz resolution, fine enough to separate the paper's
#: excitation frequencies (0.46, 0.78, 1.21 Hz) while still averaging several segments over a 30 s run.
DEFAULT_NPERSEG_S = 10.0
#: Upper end of the reported band, Hz: carbody lateral motion and the EN 12299 / Sperling weightings that
#: matter for it lie well below this, and the output stays small.
DEFAULT_FMAX_HZ = 20.0
#: Peaks lower than this fraction of the highest one are not reported as dominant (they are leakage or
#: numerical noise, not motion an engineer would name).
DEFAULT_REL_HEIGHT = 1e-3


def sample_rate_hz(t_s: np.ndarray) -> float:
    """Sample rate of a uniformly sampled time vector.

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Time, s, strictly increasing with a constant step.

    Returns
    -------
    float
        Sample rate, Hz.

    Raises
    ------
    ValueError
        If there are fewer than two samples or the step is not constant (within 1e-6 relative).
    """
    t = np.asarray(t_s, dtype=float)
    if t.size < 2:
        raise ValueError("need at least two samples to know the sample rate")
    # the mean step, (t_n - t_0) / (n - 1); for a uniform vector it is the median's (which took 0.25 ms
    # of a 300 s run, called twice), and every step is checked against it as before
    step = float(t[-1] - t[0]) / (t.size - 1)
    if not step > 0 or np.max(np.abs(np.diff(t) - step)) > 1e-6 * step:
        raise ValueError("time vector is not uniformly sampled")
    return 1.0 / step


def window_indices(t_s: np.ndarray, start_s: float | None) -> slice:
    """Slice of the samples at or after ``start_s`` (all samples when it is None)."""
    if start_s is None:
        return slice(0, len(t_s))
    i0 = int(np.searchsorted(t_s, start_s - 1e-9))
    if i0 >= len(t_s) - 1:
        raise ValueError(f"start_s = {start_s} s leaves fewer than two samples")
    return slice(i0, len(t_s))


def welch_psd(x: np.ndarray, fs: float, nperseg_s: float = DEFAULT_NPERSEG_S) -> tuple[np.ndarray, np.ndarray, float]:
    """One-sided Welch PSD of one signal.

    Parameters
    ----------
    x : ndarray, shape (n,) or (..., n)
        Signal, e.g. acceleration in m/s^2.
    fs : float
        Sample rate, Hz.
    nperseg_s : float
        Segment length, s; shortened to the signal length if that is shorter.

    Returns
    -------
    f : ndarray
        Frequency, Hz.
    p : ndarray
        PSD, (unit of x)^2/Hz.
    resolution_hz : float
        Frequency spacing fs / nperseg, Hz.
    """
    if nperseg_s <= 0:
        raise ValueError("nperseg_s must be positive")
    x = np.asarray(x, dtype=float)
    nperseg = int(min(x.shape[-1], max(8, round(nperseg_s * fs))))  # along the last axis
    return np.fft.rfftfreq(nperseg, 1.0 / fs), _welch_hann(x, fs, nperseg), fs / nperseg


def _welch_hann(x: np.ndarray, fs: float, nperseg: int) -> np.ndarray:
    """scipy.signal.welch(x, fs, "hann", nperseg, nperseg // 2, detrend="constant", scaling="density")
    with every segment in one batched FFT: scipy's runs a Python loop over the segments, which took half
    the time of a whole 300 s linear run's post-processing; tests/test_spectra.py checks the two agree.
    The segments' mean removal and window, and the power's sum over segments, are compiled passes
    (numpy's made temporaries of every segment: 1.9 against 1.6 ms for a 300 s run's three points)."""
    rows = np.ascontiguousarray(x.reshape(-1, x.shape[-1]), dtype=np.float64)
    step = nperseg - nperseg // 2
    n_seg = (rows.shape[1] - nperseg) // step + 1
    win = np.hanning(nperseg + 1)[:-1]  # the periodic Hann window, = scipy.signal.get_window("hann", nperseg)
    seg = np.empty((rows.shape[0], n_seg, nperseg))
    _hann_segments_into(rows, step, win, seg)
    spec = np.fft.rfft(seg, axis=-1)
    p = np.empty((rows.shape[0], spec.shape[-1]))
    _segment_power_into(spec, p)
    p /= n_seg * fs * float(win @ win)
    p[..., 1:nperseg // 2 + (nperseg % 2)] *= 2.0  # one-sided: every line but 0 and an even Nyquist twice
    return p.reshape(x.shape[:-1] + p.shape[-1:])


@njit(cache=True, nogil=True)
def _hann_segments_into(x, step, win, out):
    # out[r, j] = (segment j of row r minus its mean) x window: detrend="constant", then the taper
    n = win.size
    for r in range(x.shape[0]):
        for j in range(out.shape[1]):
            s0 = j * step
            acc = 0.0
            for k in range(n):
                acc += x[r, s0 + k]
            mean = acc / n
            for k in range(n):
                out[r, j, k] = (x[r, s0 + k] - mean) * win[k]


@njit(cache=True, nogil=True)
def _segment_power_into(spec, out):
    # out[r, k] = sum over segments of |X|^2
    for r in range(spec.shape[0]):
        for k in range(spec.shape[2]):
            out[r, k] = 0.0
        for j in range(spec.shape[1]):
            for k in range(spec.shape[2]):
                v = spec[r, j, k]
                out[r, k] += v.real * v.real + v.imag * v.imag


def dominant_frequencies(f: np.ndarray, p: np.ndarray, n: int = 3,
                         rel_height: float = DEFAULT_REL_HEIGHT) -> list[float]:
    """Frequencies of the ``n`` highest local maxima of a spectrum.

    Parameters
    ----------
    f : ndarray, shape (m,)
        Frequency, Hz.
    p : ndarray, shape (m,)
        Spectrum (PSD), any unit.
    n : int
        Largest number of peaks returned.
    rel_height : float
        Peaks below ``rel_height * max(p)`` are ignored.

    Returns
    -------
    list of float
        Peak frequencies, Hz, highest peak first; known to within the spectrum's resolution. The first
        bin (0 Hz) is never reported; the last one is when it is above its neighbour.

    A peak is a strict local maximum, ``p[i - 1] < p[i] > p[i + 1]``, at least ``rel_height * max(p)``
    high: what ``scipy.signal.find_peaks(p, height=...)`` finds (tests/test_spectra.py compares them),
    except on a plateau. A flat top of two or more exactly equal bins is not reported (find_peaks would
    report its middle bin); exact ties between neighbouring bins of an estimated PSD are not expected.
    """
    p = np.asarray(p, dtype=float)
    f = np.asarray(f, dtype=float)
    if p.size < 3 or not np.any(p > 0):
        return []
    # a zero after the last bin lets a maximum there count; the first bin (0 Hz, a constant) never is a
    # peak: after mean removal it only holds window leakage of low-frequency motion
    padded = np.concatenate((p, [0.0]))
    mid = padded[1:-1]
    is_peak = (mid > padded[:-2]) & (mid > padded[2:]) & (mid >= rel_height * float(p.max()))
    idx = np.flatnonzero(is_peak) + 1
    order = np.argsort(padded[idx])[::-1][:n]
    return [float(f[i]) for i in idx[order]]


def _compact(values: np.ndarray) -> list[float]:
    """The values to six significant digits (more than a PSD estimate can support; it keeps the JSON
    small), as float(f"{v:.6g}") gives them, without formatting and parsing each (3 ms of a 40 ms sweep
    scenario): the integer round(v 10^k), k = 5 - floor(log10 |v|), divided (or multiplied) by the exact
    power of ten is the double nearest the six-digit decimal, which is what parsing that decimal gives."""
    out = np.array(values, dtype=float)
    live = np.flatnonzero(np.isfinite(out) & (out != 0.0))
    k = 5 - np.floor(np.log10(np.abs(out[live]))).astype(np.int64)
    # 10^|k| is exact for |k| <= 22: PSD and frequency values stay far inside that
    small, large = live[k >= 0], live[k < 0]
    scale = 10.0 ** k[k >= 0]
    out[small] = np.round(out[small] * scale) / scale
    scale = 10.0 ** -k[k < 0]
    out[large] = np.round(out[large] / scale) * scale
    return out.tolist()


def psd(ts: TimeSeries, nperseg_s: float = DEFAULT_NPERSEG_S, fmax_hz: float = DEFAULT_FMAX_HZ,
        start_s: float | None = None, n_dominant: int = 3) -> dict:
    """Welch PSD of the carbody lateral acceleration at the three reference points.

    Parameters
    ----------
    ts : TimeSeries
        One model run.
    nperseg_s : float
        Welch segment length, s (sets the resolution, 1 / nperseg_s Hz).
    fmax_hz : float
        Highest frequency reported, Hz.
    start_s : float, optional
        Only samples at or after this time are analysed, s (e.g. the steady-state window).
    n_dominant : int
        Number of dominant frequencies listed per point.

    Returns
    -------
    dict
        JSON-ready: ``{"resolution_hz", "nperseg_s", "window": "hann", "frequency_hz": [...],
        "psd": {point: [...]} in (m/s^2)^2/Hz, "dominant_hz": {point: [...]},
        "evaluation_window_s": [start, end]}``. Dominant frequencies are searched within the reported
        band 0 to ``fmax_hz``, so they can be read off the listed PSD.
    """
    fs = sample_rate_hz(ts.t_s)
    sl = window_indices(ts.t_s, start_s)
    out_psd: dict[str, list[float]] = {}
    dominant: dict[str, list[float]] = {}
    f = np.array([])
    resolution = float("nan")
    f, p_all, resolution = welch_psd(ts.acc[:, sl], fs, nperseg_s)  # all points in one call
    for i, point in enumerate(POINTS):
        p = p_all[i]
        keep = f <= fmax_hz * (1 + 1e-9)  # f is k fs / nperseg: let round-off keep fmax itself
        out_psd[point] = _compact(p[keep])
        dominant[point] = [float(f"{x:.6g}") for x in dominant_frequencies(f[keep], p[keep], n_dominant)]
    keep = f <= fmax_hz * (1 + 1e-9)
    return {
        "resolution_hz": float(f"{resolution:.6g}"),
        "nperseg_s": float(f"{1.0 / resolution:.6g}"),
        "window": "hann",
        "frequency_hz": _compact(f[keep]),
        "psd": out_psd,
        "dominant_hz": dominant,
        "evaluation_window_s": [float(ts.t_s[sl][0]), float(ts.t_s[-1])],
    }
