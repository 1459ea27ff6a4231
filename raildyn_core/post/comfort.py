"""Ride comfort from the carbody lateral accelerations: EN 12299 (Wd weighting) and Sperling's Wz.

What is reported, per reference point (the paper's: carbody centre, above the front and above the rear
bogie, near floor level; EN 12299 floor measurements are taken at such positions):

``en12299_cc_y_ms2``
    EN 12299:2009 continuous comfort C_Cy: the r.m.s. of the Wd-weighted lateral floor acceleration over
    consecutive, non-overlapping 5 s windows, m/s^2 (one value per window).
``en12299_cc_y_p95_ms2``
    The 95th percentile of those 5 s values, a_YP95^Wd, m/s^2: the lateral quantity that enters EN 12299's
    mean comfort (standard method), N_MV = 6 sqrt((a_XP95^Wd)^2 + (a_YP95^Wd)^2 + (a_ZP95^Wb)^2).
    The standard takes it over 5 min (60 windows); a simulated run is usually shorter, so the percentile
    is over the windows that fit (``en12299_n_windows``; numpy's linear interpolation between order
    statistics). With fewer than one full window it is None.
``en12299_n_mv_y``
    6 a_YP95^Wd, the lateral term of N_MV alone (N_MV if the longitudinal and vertical motion were zero).
    It is not N_MV: the model is lateral only.
``sperling_wz``
    Sperling's ride index Wz for the lateral direction, from the FFT spectrum of the signal (see
    :func:`sperling_wz`).

Sources
-------
- Wd weighting: ISO 2631-1:1997, Annex A (transfer functions, Table A.2 parameters) and Table 3 (tabulated
  one-third-octave factors); EN 12299:2009 uses the same Wd for the horizontal (x, y) floor directions;
  BS 6841:1987 defines the same curve.
- Continuous comfort and mean comfort (5 s r.m.s., 95th percentile, N_MV): EN 12299:2009; see also
  Jiang, Chen & Thompson, "A comparison study of ride comfort indices between Sperling's method and
  EN 12299", Int. J. Rail Transportation 7(4), 279-296 (2019), doi:10.1080/23248378.2019.1616329.
- Sperling: E. Sperling (1941), in the form given by Garg & Dukkipati, *Dynamics of Railway Vehicle
  Systems*, Academic Press (1984), and used e.g. by Gangadharan et al., "Experimental and analytical ride
  comfort evaluation of a railway coach" (IMAC 2009): Wz = (a^3 B^3)^(1/10) for one frequency, a the
  peak acceleration in cm/s^2, B(f) the fitted weighting below. Sperling's original form
  Wz = 0.896 (a^3 F(f) / f)^(1/10) uses a tabulated correction F(f) instead (3.57 in place of 0.896
  with a in m/s^2, since 0.896 x 100^0.3 = 3.57); B(f) is a continuous fit of (0.896^10 F(f) / f)^(1/3).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import scipy.fft

from raildyn_core.post.iir import sosfilt
from raildyn_core.post.spectra import sample_rate_hz, window_indices
from raildyn_core.post.statistics import pct
from raildyn_core.post.timeseries import POINTS, TimeSeries

# ---------------------------------------------------------------------------------------------- Wd
# ISO 2631-1:1997 Annex A, Table A.2, weighting Wd (horizontal, seated/standing/floor); EN 12299:2009 uses it
# for the lateral floor acceleration. Band limiting: 2nd-order Butterworth high pass f1 and low pass f2;
# a-v transition f3, f4, Q4; no upward step for Wd (f5 = f6 = infinity); gain K = 1.
WD_F1_HZ = 0.4  # ISO 2631-1 Table A.2: high-pass corner of the band limiting
WD_F2_HZ = 100.0  # ISO 2631-1 Table A.2: low-pass corner of the band limiting
WD_Q1 = 1.0 / math.sqrt(2.0)  # ISO 2631-1 A.2.1: Butterworth band limiting, Q1 = Q2 = 1/sqrt(2)
WD_Q2 = 1.0 / math.sqrt(2.0)
WD_F3_HZ = 2.0  # ISO 2631-1 Table A.2: a-v transition, numerator corner
WD_F4_HZ = 2.0  # ISO 2631-1 Table A.2: a-v transition, denominator corner
WD_Q4 = 0.63  # ISO 2631-1 Table A.2: a-v transition quality factor
WD_K = 1.0  # ISO 2631-1 Table A.2: gain

#: ISO 2631-1:1997 Table 3, Wd weighting factors (printed x 1000) at the nominal one-third-octave
#: frequencies, Hz -> factor. The printed 10 Hz value, 0.212, disagrees with the standard's own transfer
#: function (0.2017) and with its neighbours (about 2/f there); it is taken as a misprint and the value of
#: the transfer function, 0.202, is used instead (see tests/test_comfort.py).
WD_TABLE3 = {
    0.1: 0.0624, 0.125: 0.0973, 0.16: 0.158, 0.2: 0.243, 0.25: 0.365, 0.315: 0.530, 0.4: 0.713,
    0.5: 0.853, 0.63: 0.944, 0.8: 0.992, 1.0: 1.011, 1.25: 1.008, 1.6: 0.968, 2.0: 0.890, 2.5: 0.776,
    3.15: 0.642, 4.0: 0.512, 5.0: 0.409, 6.3: 0.323, 8.0: 0.253, 10.0: 0.202, 12.5: 0.161, 16.0: 0.125,
    20.0: 0.100, 25.0: 0.0800, 31.5: 0.0632, 40.0: 0.0494, 50.0: 0.0388, 63.0: 0.0295, 80.0: 0.0211,
    100.0: 0.0141,
}
#: The value printed in ISO 2631-1:1997 Table 3 for Wd at 10 Hz (kept to document the misprint).
WD_TABLE3_PRINTED_10HZ = 0.212

#: Above this fraction of the Nyquist frequency the 100 Hz band-limiting low pass is left out of the
#: digital filter: it cannot be placed at or beyond Nyquist, and a sampled signal holds nothing above
#: Nyquist to be limited (its effect below 20 Hz is under 0.01 %).
_LOWPASS_MAX_NYQUIST_FRACTION = 0.9

# ---------------------------------------------------------------------------------------------- EN 12299
#: EN 12299:2009: continuous comfort and mean comfort use the r.m.s. over 5 s windows.
CC_WINDOW_S = 5.0
#: EN 12299:2009 mean comfort: the 95th percentile of the 5 s r.m.s. values.
CC_PERCENTILE = 95.0
#: EN 12299:2009 mean comfort, standard method: N_MV = 6 sqrt(sum of squared a_P95 values).
N_MV_FACTOR = 6.0

# ---------------------------------------------------------------------------------------------- Sperling
# Sperling's weighting B(f) in the fitted form given by Garg & Dukkipati (1984), vertical direction:
# B_v(f) = 0.588 sqrt((1.911 f^2 + (0.25 f^2)^2) / ((1 - 0.277 f^2)^2 + (1.563 f - 0.0368 f^3)^2)),
# and B_lateral(f) = 1.25 B_v(f).
SPERLING_B_GAIN = 0.588
SPERLING_B_N1 = 1.911
SPERLING_B_N2 = 0.25
SPERLING_B_D1 = 0.277
SPERLING_B_D2 = 1.563
SPERLING_B_D3 = 0.0368
SPERLING_LATERAL_FACTOR = 1.25  # Garg & Dukkipati (1984): lateral weighting = 1.25 x vertical
#: Sperling's index is defined for 0.5-30 Hz (the range of his experiments and of B(f)).
SPERLING_BAND_HZ = (0.5, 30.0)
#: Sperling's formula takes the acceleration in cm/s^2.
_CM_PER_M = 100.0


def _wd_sections() -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Analog second-order sections of Wd as (b, a, frequency to prewarp at, Hz), coefficients in s."""
    w1, w2 = 2 * math.pi * WD_F1_HZ, 2 * math.pi * WD_F2_HZ
    w3, w4 = 2 * math.pi * WD_F3_HZ, 2 * math.pi * WD_F4_HZ
    high_pass = (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / WD_Q1, w1 * w1]), WD_F1_HZ)
    low_pass = (np.array([w2 * w2]), np.array([1.0, w2 / WD_Q2, w2 * w2]), WD_F2_HZ)
    # H_t = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2), multiplied through by w4^2
    transition = (WD_K * np.array([w4 * w4 / w3, w4 * w4]), np.array([1.0, w4 / WD_Q4, w4 * w4]), WD_F4_HZ)
    return [high_pass, low_pass, transition]


def wd_gain(f_hz: np.ndarray | float) -> np.ndarray:
    """Magnitude of the analog Wd weighting, |H_h H_l H_t|(j 2 pi f), as ISO 2631-1 Annex A defines it:
    the dimensionless factor at frequencies ``f_hz`` (Hz)."""
    s = 2j * math.pi * np.asarray(f_hz, dtype=float)
    h = np.ones_like(s)
    for b, a, _ in _wd_sections():
        h = h * np.polyval(b, s) / np.polyval(a, s)
    return np.abs(h)


def _bilinear_biquad(b: np.ndarray, a: np.ndarray, fs: float, f_warp: float) -> np.ndarray:
    """One analog section b(s) / a(s) (degree <= 2) as one digital SOS row, bilinear prewarped at f_warp.

    scipy.signal's ``tf2sos(bilinear(...))`` did this at the price of importing scipy.signal on every run
    (0.5 s of a 2.3-3.0 s fresh start-up); a biquad maps to a biquad in closed form. With the coefficients
    padded to b(s) = b0 s^2 + b1 s + b2, a(s) = a0 s^2 + a1 s + a2, substitute

        s = K (1 - z^-1) / (1 + z^-1),   K = 2 fs',   fs' = w / (2 tan(w / (2 fs))),   w = 2 pi f_warp

    (the prewarped rate makes the digital response equal the analog one exactly at f_warp) and multiply
    numerator and denominator by (1 + z^-1)^2:

        b0 K^2 (1 - z^-1)^2 + b1 K (1 - z^-1)(1 + z^-1) + b2 (1 + z^-1)^2
          = (b0 K^2 + b1 K + b2) + 2 (b2 - b0 K^2) z^-1 + (b0 K^2 - b1 K + b2) z^-2,

    and the same for a(s). Dividing both by a's z^0 coefficient, a0 K^2 + a1 K + a2, gives the row
    ``[B0, B1, B2, 1, A1, A2]``: one section in, one section out.
    """
    w = 2 * math.pi * f_warp
    k = w / math.tan(w / (2.0 * fs))  # K = 2 fs'
    b0, b1, b2 = np.concatenate((np.zeros(3 - len(b)), b))
    a0, a1, a2 = np.concatenate((np.zeros(3 - len(a)), a))
    k2 = k * k
    num = (b0 * k2 + b1 * k + b2, 2.0 * (b2 - b0 * k2), b0 * k2 - b1 * k + b2)
    den = (a0 * k2 + a1 * k + a2, 2.0 * (a2 - a0 * k2), a0 * k2 - a1 * k + a2)
    return np.array([num[0], num[1], num[2], den[0], den[1], den[2]]) / den[0]


def wd_sos(fs: float) -> np.ndarray:
    """Digital Wd weighting filter for a sample rate, as second-order sections.

    Each analog section is discretised by the bilinear transform prewarped at its own corner frequency
    (f1, f2 and f4), so the corners are exact. The remaining error is the bilinear frequency warping
    between corners, about (pi f / fs)^2 / 3 relative on the 1/f slope above f4: 0.8 % at 10 Hz and 3.4 %
    at 20 Hz for fs = 200 Hz. The 100 Hz low pass is dropped when it is within 10 % of Nyquist or above.

    Parameters
    ----------
    fs : float
        Sample rate, Hz.

    Returns
    -------
    ndarray, shape (n_sections, 6)
        Second-order sections ``[b0, b1, b2, 1, a1, a2]`` (for :func:`raildyn_core.post.iir.sosfilt` or
        :func:`scipy.signal.sosfilt`).
    """
    if fs <= 4 * WD_F4_HZ:
        raise ValueError(f"sample rate {fs} Hz is too low for the Wd weighting (needs > {4 * WD_F4_HZ} Hz)")
    return _wd_sos_designed(float(fs)).copy()


@lru_cache(maxsize=32)
def _wd_sos_designed(fs: float) -> np.ndarray:
    # designed once per sample rate: the design (9 ms) was a third of a short sweep scenario's time
    sos = []
    for b, a, f_warp in _wd_sections():
        if f_warp >= _LOWPASS_MAX_NYQUIST_FRACTION * fs / 2:
            continue
        sos.append(_bilinear_biquad(b, a, fs, f_warp))
    return np.vstack(sos)


def wd_digital_gain(f_hz: np.ndarray | float, fs: float) -> np.ndarray:
    """Magnitude of the digital Wd filter of :func:`wd_sos` at the given frequencies, dimensionless."""
    from scipy.signal import sosfreqz  # not on the run path: scipy.signal's import is a third of start-up

    _, h = sosfreqz(wd_sos(fs), worN=np.atleast_1d(np.asarray(f_hz, dtype=float)), fs=fs)
    return np.abs(h)


def wd_weighted(acc: np.ndarray, fs: float) -> np.ndarray:
    """Wd-weighted acceleration (causal filtering from rest, along the last axis).

    Parameters
    ----------
    acc : ndarray, shape (n,) or (m, n)
        Lateral acceleration, m/s^2.
    fs : float
        Sample rate, Hz.

    Returns
    -------
    ndarray, same shape
        Weighted acceleration a_y^Wd, m/s^2.
    """
    return sosfilt(wd_sos(fs), acc)  # compiled (raildyn_core.post.iir): scipy.signal stays off the run path


def continuous_comfort(a_weighted: np.ndarray, fs: float, window_s: float = CC_WINDOW_S) -> np.ndarray:
    """EN 12299 continuous comfort: r.m.s. of a weighted signal over consecutive windows.

    Parameters
    ----------
    a_weighted : ndarray, shape (n,)
        Weighted acceleration, m/s^2.
    fs : float
        Sample rate, Hz.
    window_s : float
        Window length, s (5 s in EN 12299). An incomplete last window is dropped.

    Returns
    -------
    ndarray, shape (n // round(window_s fs),)
        R.m.s. per window, m/s^2.
    """
    m = int(round(window_s * fs))
    k = len(a_weighted) // m
    if k == 0:
        return np.array([])
    blocks = np.asarray(a_weighted[: k * m], dtype=float).reshape(k, m)
    return np.sqrt(np.mean(blocks**2, axis=1))


def sperling_weighting_lateral(f_hz: np.ndarray | float) -> np.ndarray:
    """Sperling's lateral frequency weighting B(f) = 1.25 B_vertical(f) (Garg & Dukkipati 1984),
    dimensionless, at frequencies ``f_hz`` (Hz)."""
    f = np.asarray(f_hz, dtype=float)
    num = SPERLING_B_N1 * f**2 + (SPERLING_B_N2 * f**2) ** 2
    den = (1 - SPERLING_B_D1 * f**2) ** 2 + (SPERLING_B_D2 * f - SPERLING_B_D3 * f**3) ** 2
    return SPERLING_LATERAL_FACTOR * SPERLING_B_GAIN * np.sqrt(num / den)


def sperling_wz(acc: np.ndarray, fs: float, method: str = "energy") -> float | None:
    """Sperling's ride index Wz, lateral direction, from the FFT spectrum of an acceleration record.

    The record (mean removed) is split by the FFT into lines of peak amplitude a_k (cm/s^2) at f_k; only
    lines in 0.5-30 Hz count. For one sinusoid Sperling's index is Wz = (a^3 B(f)^3)^(1/10) = (a B)^0.3.
    For a spectrum two combinations exist:

    - ``"energy"`` (default): Wz = (sum_k (a_k B(f_k))^2)^0.15, i.e. the single-frequency formula applied to
      the peak-equivalent amplitude sqrt(2) x r.m.s. of the B-weighted signal. It does not depend on the
      record length or on where a frequency falls between FFT lines (Parseval), so random-track runs of
      different length compare.
    - ``"sum10"``: Sperling's summation rule Wz = (sum_k Wz_k^10)^(1/10) = (sum_k (a_k B(f_k))^3)^(1/10)
      over the FFT lines. Exact for lines that are true discrete components; for a broadband signal it
      shrinks as the record grows (each line's amplitude falls as 1/sqrt(T)), so use it for harmonic runs.

    Both give (a B(f))^0.3 for a pure sinusoid on an FFT line.

    Parameters
    ----------
    acc : ndarray, shape (n,)
        Lateral acceleration, m/s^2, uniformly sampled.
    fs : float
        Sample rate, Hz.
    method : {"energy", "sum10"}
        Combination over frequency (see above).

    Returns
    -------
    float or None
        Wz, dimensionless (1 just noticeable ... 4 extremely unpleasant); None for fewer than 4 samples.
    """
    return sperling_wz_rows(np.asarray(acc, dtype=float).reshape(1, -1), fs, method)[0]


def sperling_wz_rows(acc: np.ndarray, fs: float, method: str = "energy") -> list[float | None]:
    """``sperling_wz`` of every row of ``acc`` (m, n): one batched FFT, the weighting B(f) evaluated once."""
    x = np.asarray(acc, dtype=float)
    n = x.shape[-1]
    if n < 4:
        return [None] * x.shape[0]
    if method not in ("energy", "sum10"):
        raise ValueError(f"unknown method {method!r}; use 'energy' or 'sum10'")
    # "energy" is a sum over the band of |X|^2 B^2 per unit frequency: on a record whose length has a large
    # prime factor (60001 samples = 29 x 2069, 10x the FFT time of 60000) it is taken on the spectrum
    # zero-padded to the next FFT-friendly length L (< 1 % longer here), a finer Riemann sum of the same
    # band energy (each line weighted n / L; Parseval holds exactly). "sum10" needs the record's own lines.
    n_fft = scipy.fft.next_fast_len(n, real=True) if method == "energy" else n
    spectrum = scipy.fft.rfft(x - x.mean(axis=-1, keepdims=True), n_fft, axis=-1)
    band, weight = _sperling_band(n_fft, float(fs))
    weighted = (2.0 * _CM_PER_M / n) * np.abs(spectrum[:, band]) * weight  # peak amplitude per line, cm/s^2
    if method == "energy":
        return [float(v) for v in (np.sum(weighted**2, axis=-1) * n / n_fft) ** 0.15]
    return [float(v) for v in np.sum(weighted**3, axis=-1) ** 0.1]


@lru_cache(maxsize=64)
def _sperling_band(n_fft: int, fs: float) -> tuple[slice, np.ndarray]:
    """(the FFT lines in Sperling's band, B(f) at them) for an FFT of n_fft samples at fs (the Nyquist
    line is out of band); cached: every run of a sweep has the same."""
    f = np.fft.rfftfreq(n_fft, d=1.0 / fs)
    lo, hi = SPERLING_BAND_HZ
    idx = np.flatnonzero((f >= lo) & (f <= min(hi, fs / 2 * 0.999)))
    band = slice(int(idx[0]), int(idx[-1]) + 1) if idx.size else slice(0, 0)
    weight = sperling_weighting_lateral(f[band])
    weight.setflags(write=False)
    return band, weight


def _percentile_or_none(values: np.ndarray) -> float | None:
    return float(np.percentile(values, CC_PERCENTILE)) if values.size else None


def comfort(ts: TimeSeries, start_s: float | None = None, sperling_method: str = "energy") -> dict:
    """Lateral ride comfort at the three reference points of one run.

    The Wd filter runs over the whole record (from rest, as the simulation starts), so that its own
    start-up transient is over before an evaluation window beginning at ``start_s``; the 5 s windows and
    Sperling's spectrum use only samples at or after ``start_s``.

    Parameters
    ----------
    ts : TimeSeries
        One model run; ``acc`` rows are centre, front, rear, m/s^2.
    start_s : float, optional
        Start of the evaluation window, s (None: the whole run).
    sperling_method : {"energy", "sum10"}
        See :func:`sperling_wz`.

    Returns
    -------
    dict
        JSON-ready, per point name: ``{"en12299_cc_y_ms2": [...], "en12299_cc_y_p95_ms2",
        "en12299_cc_y_max_ms2", "en12299_n_windows", "en12299_n_mv_y", "sperling_wz"}``
        (accelerations in m/s^2; None where a value needs a full 5 s window that the run lacks).
    """
    fs = sample_rate_hz(ts.t_s)
    sl = window_indices(ts.t_s, start_s)
    weighted = wd_weighted(ts.acc, fs)
    wz = sperling_wz_rows(ts.acc[:, sl], fs, method=sperling_method)
    out: dict[str, dict] = {}
    for i, point in enumerate(POINTS):
        cc = continuous_comfort(weighted[i, sl], fs)
        p95 = _percentile_or_none(cc)
        out[point] = {
            "en12299_cc_y_ms2": [float(v) for v in cc],
            "en12299_cc_y_p95_ms2": p95,
            "en12299_cc_y_max_ms2": float(cc.max()) if cc.size else None,
            "en12299_n_windows": int(cc.size),
            "en12299_n_mv_y": N_MV_FACTOR * p95 if p95 is not None else None,
            "sperling_wz": wz[i],
        }
    return out


def comfort_compare(by_model: dict[str, dict]) -> dict | None:
    """Percent differences of the comfort values, (linear - nonlinear) / nonlinear x 100.

    Parameters
    ----------
    by_model : dict
        Model name -> output of :func:`comfort`.

    Returns
    -------
    dict or None
        ``{"sperling_wz_diff_pct": {point: ...}, "en12299_cc_y_p95_diff_pct": {point: ...}}``, or None
        unless both "linear" and "nonlinear" are present.
    """
    if "linear" not in by_model or "nonlinear" not in by_model:
        return None
    lin, non = by_model["linear"], by_model["nonlinear"]
    return {
        "sperling_wz_diff_pct": {p: pct(lin[p]["sperling_wz"], non[p]["sperling_wz"]) for p in POINTS},
        "en12299_cc_y_p95_diff_pct": {
            p: pct(lin[p]["en12299_cc_y_p95_ms2"], non[p]["en12299_cc_y_p95_ms2"]) for p in POINTS
        },
    }
