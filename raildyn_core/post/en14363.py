"""EN 14363 assessment of the wheel-rail forces: filtering, sliding means, percentiles per section,
the stability criterion and the Nadal flange-climb limit.

Sources, and what was and was not read
--------------------------------------
EN 14363:2016 (*Railway applications - Testing and simulation for the acceptance of running
characteristics of railway vehicles - Running behaviour and stationary tests*) itself was **not
accessible** when this was written (only its cover page and scope). The processing below follows the
secondary sources that summarise it and its predecessor UIC 518 (whose method EN 14363 took over):

- [G1] the GENSYS course page "Acceptance test according to UIC 518 and CEN/TC 256 WG 10 publication
  EN 14363", http://gensys.se/course/UIC518_tests.html: its table of the assessment quantities gives,
  for (sum Y)_2m and (Y/Q)_2m, a low-pass filter of 20 Hz, a sliding mean over 2 m sampled every 0.5 m,
  the percentiles F1 = 0.15 % and F2 = 99.85 %; for Q a 20 Hz filter and F2 = 99.85 %; for the
  instability criterion a band-pass f0 +- 2 Hz of sum Y and its sliding r.m.s. value.
- [G2] the GENSYS manual of trc_qnumb_track, http://www.gensys.se/doc_html/trc_qnumb_track.html
  (UIC 518 / CEN TC 256 WG 10, 1999): section lengths 100 m below 140 km/h, 250 m from 140 to
  220 km/h, 500 m above 220 km/h.
- The stability criterion of EN 14363:2016 as it is widely quoted (e.g. in the brief of issue #26 and
  in the vehicle-dynamics literature): the r.m.s. of sum Y, band-pass filtered around the instability
  frequency f0, over a sliding window of 100 m moved in steps of 10 m, against **half** the track
  shift force limit, (sum Y)_rms,lim = (sum Y)_lim / 2. The 100 m / 10 m / half-limit values are
  from that secondary quotation, not from the standard's text.
- Nadal's formula (Nadal 1908; in EN 14363 the basis of (Y/Q)_lim): the quotient at which a flange at
  angle gamma with friction mu starts to climb, (tan gamma - mu) / (1 + mu tan gamma). With the
  S1002 flange angle 70 deg (EN 13715) and mu 0.36 it is 1.20; EN 14363's limit (Y/Q)_lim = 0.8 is
  lower (a margin below the climb quotient, which the secondary sources do not quantify). The brief's
  "gives 0.8" does not hold for 70 deg: 0.8 is Nadal's value for about 60 deg at mu 0.36 (0.85) or
  70 deg at mu 0.61. Both are reported; the verdict keeps the standard's 0.8.

Choices of ours (not prescribed by what we could read): the low-pass is a 4th-order Butterworth run
forward and backward (zero phase, 8th-order magnitude), skipped when 20 Hz is at or above Nyquist;
the band-pass is a 2nd-order Butterworth band (4th order, zero phase) with f0 the peak of the Welch
PSD of the low-passed sum Y; a percentile is numpy's linear interpolation of the sorted samples; a run
shorter than one section is one section of its own length (``section_m`` says the length used), and
one shorter than 100 m gives one r.m.s. over the whole run (``stability.window_complete`` false).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

#: [G1]: low-pass cut-off of Y, Q and sum Y before the assessment, Hz.
LOWPASS_HZ = 20.0
#: our choice: order of the Butterworth low-pass (run twice: zero phase).
LOWPASS_ORDER = 4
#: [G1]: sliding-mean length of (sum Y)_2m and (Y/Q)_2m, m, and the interval they are sampled at, m.
SLIDING_MEAN_M = 2.0
SLIDING_STEP_M = 0.5
#: [G1]: percentiles of the one-dimensional statistical evaluation, %.
F1_PERCENT = 0.15
F2_PERCENT = 99.85
#: stability criterion (secondary quotation, see the module doc): window, step, band half-width.
STABILITY_WINDOW_M = 100.0
STABILITY_STEP_M = 10.0
STABILITY_HALF_BAND_HZ = 2.0
#: EN 13715 S1002 wheel profile: flange angle, deg (the contact tables' profile, contact/profiles.py).
FLANGE_ANGLE_DEG = 70.0


def section_length_m(speed_kmh: float) -> float:
    """[G2]: length of the track sections the percentiles are taken over, m, for the speed."""
    if speed_kmh < 140.0:
        return 100.0
    if speed_kmh <= 220.0:
        return 250.0
    return 500.0


def nadal_limit(flange_angle_deg: float, mu: float) -> float:
    """Nadal's flange-climb quotient Y/Q = (tan g - mu) / (1 + mu tan g)."""
    t = math.tan(math.radians(flange_angle_deg))
    return (t - mu) / (1.0 + mu * t)


def lowpass(x: np.ndarray, fs: float, fc: float = LOWPASS_HZ) -> np.ndarray:
    """Zero-phase Butterworth low-pass along the last axis; unchanged when fc >= fs / 2 (nothing above
    the cut-off is sampled) or the record is too short to filter."""
    x = np.asarray(x, dtype=float)
    if fc >= 0.5 * fs or x.shape[-1] < 4:
        return x.copy()
    from scipy import signal  # here, not at import: importing scipy.signal costs ~0.9 s (docs/performance.md)

    sos = _butter(LOWPASS_ORDER, (fc,), fs)
    return signal.sosfiltfilt(sos, x, axis=-1, padlen=min(3 * (2 * len(sos) + 1), x.shape[-1] - 1))


@lru_cache(maxsize=256)
def _butter(order: int, edges: tuple[float, ...], fs: float) -> np.ndarray:
    """Second-order sections of a Butterworth low-pass (one edge) or band (two): designing one costs
    as much as filtering a run with it, so the designs are kept."""
    from scipy import signal

    sos = signal.butter(order, edges[0] if len(edges) == 1 else list(edges),
                        btype="low" if len(edges) == 1 else "band", fs=fs, output="sos")
    return sos  # scipy's filter needs it writable: callers do not modify it


def _samples(length_m: float, speed_ms: float, fs: float) -> int:
    return max(1, int(round(length_m / speed_ms * fs)))


def sliding_mean_sampled(x: np.ndarray, speed_ms: float, fs: float) -> np.ndarray:
    """The 2 m sliding mean of x along the last axis, full windows only, taken every 0.5 m [G1]."""
    n = min(_samples(SLIDING_MEAN_M, speed_ms, fs), x.shape[-1])
    c = np.cumsum(np.concatenate([np.zeros(x.shape[:-1] + (1,)), x], axis=-1), axis=-1)
    m = (c[..., n:] - c[..., :-n]) / n
    return m[..., ::_samples(SLIDING_STEP_M, speed_ms, fs)]


def section_percentiles(x: np.ndarray, per_section: int) -> tuple[np.ndarray, np.ndarray]:
    """(F1, F2): the 0.15 % and 99.85 % percentiles of x (last axis) in each consecutive section of
    ``per_section`` samples, shape (..., sections). A tail shorter than half a section joins the last
    section; a record shorter than one section is one section."""
    n = x.shape[-1]
    k = max(1, n // per_section)
    if n - k * per_section >= per_section / 2:
        k += 1  # a tail of at least half a section is a section of its own
    edges = [min(i * per_section, n) for i in range(k)] + [n]
    both = np.stack([np.percentile(x[..., edges[i]:edges[i + 1]], [F1_PERCENT, F2_PERCENT], axis=-1)
                     for i in range(k)], -1)
    return both[0], both[1]


def _dominant_hz(x: np.ndarray, fs: float) -> float:
    """Frequency of the largest line of the Hann-windowed periodogram of x less its mean (0 Hz left out),
    to the nearest 0.05 Hz (a finer f0 would not move a 4 Hz wide band)."""
    if x.size < 4:
        return 0.0
    p = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(x.size))) ** 2
    f = np.fft.rfftfreq(x.size, 1.0 / fs)
    return round(float(f[1 + int(np.argmax(p[1:]))]) / 0.05) * 0.05


def bandpass_around(x: np.ndarray, fs: float, f0: float, half: float = STABILITY_HALF_BAND_HZ) -> np.ndarray:
    """Zero-phase 2nd-order Butterworth band f0 +- half (the lower edge at least 0.1 Hz: a band that
    reaches 0 Hz would pass the quasi-static force the criterion is meant to exclude)."""
    lo, hi = max(0.1, f0 - half), min(f0 + half, 0.49 * fs)
    if x.size < 16 or hi <= lo:
        return x - x.mean()
    from scipy import signal

    sos = _butter(2, (lo, hi), fs)
    return signal.sosfiltfilt(sos, x, padlen=min(3 * (2 * len(sos) + 1), x.size - 1))


def sliding_rms(x: np.ndarray, window: int, step: int) -> np.ndarray:
    """r.m.s. over every window of ``window`` samples starting every ``step`` samples (the whole
    record when it is shorter than one window)."""
    window = min(window, x.size)
    c = np.concatenate([[0.0], np.cumsum(x * x)])
    starts = np.arange(0, x.size - window + 1, step)
    return np.sqrt((c[starts + window] - c[starts]) / window)


def stability(sum_y_n: np.ndarray, speed_ms: float, fs: float, sum_y_limit_kn: float) -> dict:
    """The stability criterion for sum Y (4, n) in N: per wheelset the largest sliding r.m.s. over
    100 m in 10 m steps of sum Y band-passed at f0 +- 2 Hz, against (sum Y)_lim / 2."""
    window = _samples(STABILITY_WINDOW_M, speed_ms, fs)
    step = _samples(STABILITY_STEP_M, speed_ms, fs)
    per_set, f0s = [], []
    for row in np.atleast_2d(sum_y_n):
        f0 = _dominant_hz(row, fs)
        per_set.append(float(sliding_rms(bandpass_around(row, fs, f0), window, step).max()) / 1e3)
        f0s.append(f0)
    lim = 0.5 * sum_y_limit_kn
    j = int(np.argmax(per_set))
    return {"sum_y_rms_max_kn": per_set[j], "limit_kn": lim, "wheelset": j + 1,
            "per_wheelset_rms_max_kn": per_set, "f0_hz": f0s,
            "window_m": STABILITY_WINDOW_M, "step_m": STABILITY_STEP_M,
            "band_hz": STABILITY_HALF_BAND_HZ, "window_complete": bool(sum_y_n.shape[-1] >= window),
            "within_limit": bool(per_set[j] <= lim)}


def _percentile_block(lo: np.ndarray, hi: np.ndarray, limit: float, label) -> dict:
    """F1 / F2 per row and section (rows, sections): the extremes, the row holding the larger
    magnitude, and that magnitude against the limit (both directions count)."""
    mag = np.maximum(np.abs(lo), np.abs(hi)).max(axis=-1)
    i = int(np.argmax(mag))
    return {"F1_0_15": float(lo.min()), "F2_99_85": float(hi.max()), "assessed": float(mag[i]),
            "where": label(i), "limit": limit, "within_limit": bool(mag[i] <= limit),
            "per_section_assessed": [float(v) for v in np.maximum(np.abs(lo[i]), np.abs(hi[i]))]}


def settle_samples(fs: float) -> int:
    """Samples at each end of a record that the zero-phase low-pass leaves unsettled: 0.1 s, two
    periods of 20 Hz, where the 4th-order Butterworth's impulse response has decayed (a 50 Hz sine of
    30 kN leaves under 4 N beyond it; within it, up to 28 kN of padding artefact)."""
    return int(round(0.1 * fs)) if LOWPASS_HZ < 0.5 * fs else 0


def assessment(Y: np.ndarray, Q: np.ndarray, speed_ms: float, fs: float, y_q_limit: float,
               sum_y_limit_kn: float, mu: float, wheel_label, start: int = 0) -> dict:
    """The EN 14363 block from Y, Q (8, n) in N of a whole run, evaluated from sample ``start`` (the
    evaluation window): filtered over the whole run, so the window's start is no filter edge, and the
    run's last ``settle_samples`` left out (the filter's end transient); see the module doc."""
    n = Y.shape[-1]
    cut = settle_samples(fs)
    a, b = max(start, cut), n - cut
    if b - a < max(16, n // 4):  # too short to drop anything
        a, b = start, n
    Yf, Qf = lowpass(Y, fs)[:, a:b], lowpass(Q, fs)[:, a:b]
    sum_y = Yf[0::2] + Yf[1::2]
    yq_2m = sliding_mean_sampled(Yf / np.maximum(Qf, 1.0), speed_ms, fs)
    sy_2m = sliding_mean_sampled(sum_y, speed_ms, fs) / 1e3
    sec_m = section_length_m(speed_ms * 3.6)
    step_m = _samples(SLIDING_STEP_M, speed_ms, fs) / fs * speed_ms  # 0.5 m to the nearest sample
    per_sec = max(1, int(round(sec_m / step_m)))
    q_per_sec = _samples(sec_m, speed_ms, fs)
    length_m = Yf.shape[-1] / fs * speed_ms
    yq = _percentile_block(*section_percentiles(yq_2m, per_sec), y_q_limit, wheel_label)
    sy = _percentile_block(*section_percentiles(sy_2m, per_sec), sum_y_limit_kn, lambda j: f"wheelset {j + 1}")
    q_lo, q_hi = section_percentiles(Qf / 1e3, q_per_sec)
    percentiles = {
        "lowpass_hz": LOWPASS_HZ if LOWPASS_HZ < 0.5 * fs else None,
        "sliding_mean_m": SLIDING_MEAN_M, "sliding_step_m": SLIDING_STEP_M,
        "section_m": min(sec_m, length_m), "sections": len(yq["per_section_assessed"]),
        "y_q_2m": yq, "sum_y_2m_kn": sy,
        "q_kn": {"F1_0_15": float(q_lo.min()), "F2_99_85": float(q_hi.max())},
    }
    percentiles["evaluated_m"] = length_m
    return {"percentiles": percentiles,
            "nadal": {"flange_angle_deg": FLANGE_ANGLE_DEG, "mu": mu,
                      "y_q_limit": nadal_limit(FLANGE_ANGLE_DEG, mu)},
            "stability": stability(sum_y, speed_ms, fs, sum_y_limit_kn)}
