"""EN 15302 Annex B: the equivalent conicity from Delta r(y) by integrating the non-linear kinematic
equation (the derivation: ``analysis/conicity.py`` and docs/contact-geometry.md).

Here, under contact/, so that the linear model on a contact table (``table_vehicle``) uses it without
importing the analyses.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import numpy as np

#: Gauss-Legendre nodes of the wavelength integral in theta (a contact jump makes V kink: many nodes).
N_NODES = 800


@cache
def _nodes() -> tuple[np.ndarray, np.ndarray]:
    """The nodes and weights on [-pi/2, pi/2], made on first use: leggauss(800) solves an 800 x 800
    eigenproblem, about a second of CPU that every import of the service paid (docs/performance.md)."""
    theta, weight = np.polynomial.legendre.leggauss(N_NODES)
    return theta * (math.pi / 2), weight * (math.pi / 2)
#: Refinement of the Delta r grid for V: V is exact at the refined nodes for a piecewise-linear Delta r.
_REFINE = 8


def _centre(y: np.ndarray, dr: np.ndarray) -> float:
    """y_0 where Delta r changes sign: the crossing nearest y = 0 (the middle of a stretch where it is 0)."""
    s = np.sign(dr)
    cross: list[float] = []
    j, n = 0, len(y)
    while j < n:
        if s[j] == 0:  # a run of zeros: its middle
            k = j
            while k + 1 < n and s[k + 1] == 0:
                k += 1
            cross.append(0.5 * (y[j] + y[k]))
            j = k + 1
            continue
        if j + 1 < n and s[j] * s[j + 1] < 0:
            cross.append(y[j] - dr[j] * (y[j + 1] - y[j]) / (dr[j + 1] - dr[j]))
        j += 1
    if not cross:
        raise ValueError("delta_r: Delta r does not change sign over the table; the wheelset has no centre "
                         "position (a rolling radius difference larger than the profiles can balance)")
    c = np.asarray(cross)
    return float(c[np.argmin(np.abs(c))])


def _potential(y: np.ndarray, dr: np.ndarray, y0: float) -> tuple[np.ndarray, np.ndarray]:
    """(yf, V) on a refined grid: V(y) = int_{y0}^{y} Delta r dy, made non-decreasing away from y0 (a
    measured Delta r with noise near its zero would otherwise trap the motion)."""
    yf = np.linspace(y[0], y[-1], (len(y) - 1) * _REFINE + 1)
    drf = np.interp(yf, y, dr)
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (drf[1:] + drf[:-1]) * np.diff(yf))))
    v = cum - np.interp(y0, yf, cum)
    right, left = yf >= y0, yf < y0
    v[right] = np.maximum.accumulate(np.maximum(v[right], 0.0))
    v[left] = np.maximum.accumulate(np.maximum(v[left], 0.0)[::-1])[::-1]
    return yf, v


def equivalent_conicity(y_mm, delta_r_mm, amplitudes_mm) -> dict[str, Any]:
    """EN 15302 Annex B equivalent conicity at each amplitude (NaN where the table is too short for it).

    Returns ``{"equivalent_conicity": [...], "centre_mm": y0, "turning_points_mm": [[y-, y+], ...],
    "wavelength_factor": [...]}``; the kinematic wavelength is ``wavelength_factor * sqrt(e0 r0)``."""
    y = np.asarray(y_mm, dtype=float)
    dr = np.asarray(delta_r_mm, dtype=float)
    amps = np.asarray(amplitudes_mm, dtype=float)
    y0 = _centre(y, dr)
    yf, v = _potential(y, dr, y0)
    right, left = yf >= y0, yf <= y0
    yr, vr = np.concatenate(([y0], yf[right])), np.concatenate(([0.0], v[right]))
    yl, vl = np.concatenate(([y0], yf[left][::-1])), np.concatenate(([0.0], v[left][::-1]))
    e_max = min(vr[-1], vl[-1])

    def turning(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # the first y reaching the level (V is non-decreasing on each side, flat stretches allowed)
        return _first_reach(yl, vl, e), _first_reach(yr, vr, e)
    # the excursion grows with E: bisect the level that gives 2 A for every amplitude at once
    lo, hi = np.zeros_like(amps), np.full_like(amps, e_max)
    reach = np.subtract(*turning(np.full(1, e_max))[::-1])[0] >= 2 * amps
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        ym, yp = turning(mid)
        wide = (yp - ym) >= 2 * amps
        hi = np.where(wide, mid, hi)
        lo = np.where(wide, lo, mid)
    e = hi
    ym, yp = turning(e)
    c, a = 0.5 * (yp + ym), 0.5 * (yp - ym)
    theta, weight = _nodes()
    yy = c[:, None] + a[:, None] * np.sin(theta)[None, :]
    de = np.maximum(e[:, None] - np.interp(yy, yf, v), 1e-300)
    j = np.sum(weight[None, :] * a[:, None] * np.cos(theta)[None, :] / np.sqrt(2.0 * de), axis=1)
    tan_g = np.where(reach & (amps > 0), math.pi ** 2 / (2.0 * j ** 2), np.nan)
    return {"equivalent_conicity": tan_g, "centre_mm": y0,
            "turning_points_mm": np.stack([np.where(reach, ym, np.nan), np.where(reach, yp, np.nan)], axis=1),
            "wavelength_factor": np.where(reach, 2.0 * math.sqrt(2.0) * j, np.nan)}


def _first_reach(ys: np.ndarray, vs: np.ndarray, e: np.ndarray) -> np.ndarray:
    """y where the non-decreasing V along ys first reaches each level e (linear within a step)."""
    k = np.clip(np.searchsorted(vs, e, side="left"), 1, len(vs) - 1)
    v0, v1 = vs[k - 1], vs[k]
    t = np.where(v1 > v0, (e - v0) / np.where(v1 > v0, v1 - v0, 1.0), 1.0)
    return ys[k - 1] + np.clip(t, 0.0, 1.0) * (ys[k] - ys[k - 1])
