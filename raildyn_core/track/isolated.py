"""Isolated sin^2 defect, eq. (59).

zeta(s) = zeta_0 sin^2(pi (s - s_d) / L) for s_d <= s <= s_d + L, zero elsewhere, with s_d the
defect start (``IsolatedTrack.start_m``) and L its length. The paper prints Lambda inside the sin^2;
it means L, the defect length (the only reading for which zeta vanishes at both ends).

The shape is continuous with its slope, but d2zeta/ds2 jumps by 2 pi^2 zeta_0 / L^2 at both ends: a
property of eq. (59), kept as printed.
"""

from __future__ import annotations

import math

import numpy as np

from raildyn_core.track.base import Irregularity


class IsolatedIrregularity(Irregularity):
    """One sin^2 defect of amplitude zeta_0 and length L starting at s = start_m, eq. (59).

    Parameters
    ----------
    amplitude_m : float
        zeta_0, m: the peak, reached mid-defect.
    length_m : float
        L, m (> 0).
    start_m : float
        Abscissa of the defect start, m.
    """

    def __init__(self, amplitude_m: float, length_m: float, start_m: float = 0.0):
        if not (math.isfinite(length_m) and length_m > 0.0):
            raise ValueError(f"length_m must be a finite number > 0, got {length_m!r}")
        self.amplitude_m = float(amplitude_m)
        self.length_m = float(length_m)
        self.start_m = float(start_m)

    def _evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = s - self.start_m
        inside = (u >= 0.0) & (u <= self.length_m)
        k = 2.0 * math.pi / self.length_m
        # sin^2(x/2) = (1 - cos x) / 2 with x = 2 pi u / L gives all three from one cos and one sin
        x = k * u
        half = 0.5 * self.amplitude_m
        zeta = np.where(inside, half * (1.0 - np.cos(x)), 0.0)
        dzeta = np.where(inside, half * k * np.sin(x), 0.0)
        d2zeta = np.where(inside, half * k * k * np.cos(x), 0.0)
        return zeta, dzeta, d2zeta
