"""Measured alignment: a cubic spline through the samples (x_m, zeta), zero outside their range.

Fade-in: over the first L_f metres of the record the spline is multiplied by the quintic f of eq. (62),
so that a record whose first sample is not zero does not hit the vehicle as a step (the front wheelset
starts at x_m[0]). L_f = min(50 m, a quarter of the record): 50 m is the random track's default L_0
(``RandomTrack.fade_in_m``), so measured and random runs start alike; the cap keeps three quarters of
a short record untouched. Beyond the fade the samples are interpolated exactly. After the last sample
the track is ideal (zero), which the front wheelset reaches only at the end of the default run.
"""

from __future__ import annotations

import math

import numpy as np

from raildyn_core.track.base import Irregularity
from raildyn_core.track.hermite import quintic_fade

#: Longest fade-in at the start of a measured record, m (see the module docstring).
MEASURED_FADE_IN_M = 50.0
#: Largest share of the record the default fade-in may cover.
MEASURED_FADE_IN_FRACTION = 0.25


class MeasuredIrregularity(Irregularity):
    """Cubic spline (not-a-knot) through measured samples, faded in at the start, zero outside.

    Parameters
    ----------
    x_m : array_like, shape (n,)
        Abscissae, m, finite and strictly increasing, n >= 4.
    zeta_m : array_like, shape (n,)
        Alignment at ``x_m``, m, finite.
    fade_in_m : float, optional
        L_f, m; default min(:data:`MEASURED_FADE_IN_M`, :data:`MEASURED_FADE_IN_FRACTION` x record
        length). 0 disables the fade-in (exact at every sample, with a step at x_m[0] if zeta_m[0] != 0).
    """

    def __init__(self, x_m: np.ndarray, zeta_m: np.ndarray, fade_in_m: float | None = None):
        x = np.asarray(x_m, dtype=float)
        z = np.asarray(zeta_m, dtype=float)
        if x.ndim != 1 or x.shape != z.shape or x.size < 4:
            raise ValueError(f"x_m and zeta_m must be 1-D of equal length >= 4, "
                             f"got shapes {x.shape}, {z.shape}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
            raise ValueError("x_m and zeta_m must be finite")
        if not np.all(np.diff(x) > 0.0):
            raise ValueError("x_m must be strictly increasing")
        self.x_start = float(x[0])
        self.x_end = float(x[-1])
        if fade_in_m is None:
            fade_in_m = min(MEASURED_FADE_IN_M, MEASURED_FADE_IN_FRACTION * (self.x_end - self.x_start))
        if not (math.isfinite(fade_in_m) and fade_in_m >= 0.0):
            raise ValueError(f"fade_in_m must be a finite number >= 0, got {fade_in_m!r}")
        self.fade_in_m = float(fade_in_m)
        from scipy.interpolate import CubicSpline  # here: scipy.interpolate loads scipy.optimize (0.3 s)

        self._spline = CubicSpline(x, z)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)

    def _evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        zeta, dzeta, d2zeta = np.zeros_like(s), np.zeros_like(s), np.zeros_like(s)
        inside = (s >= self.x_start) & (s <= self.x_end)
        si = s[inside]
        r0, r1, r2 = self._spline(si), self._d1(si), self._d2(si)
        if self.fade_in_m > 0.0:
            f, df, d2f = quintic_fade(si - self.x_start, self.fade_in_m)
            r0, r1, r2 = f * r0, df * r0 + f * r1, d2f * r0 + 2.0 * df * r1 + f * r2
        zeta[inside], dzeta[inside], d2zeta[inside] = r0, r1, r2
        return zeta, dzeta, d2zeta
