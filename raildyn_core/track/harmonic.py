"""Harmonic alignment, eq. (56)-(58): zeta(s) = zeta_0 cos(2 pi s / Lambda).

s is measured so that the vehicle centre is at s = V t; with the front wheelset started at
s0 = a_c + a_b (see ``front_wheelset_start``) the four wheelsets see eq. (57)-(58) exactly. The track
is harmonic everywhere: the start-up transient is the vehicle model's to ramp in or discard.
"""

from __future__ import annotations

import math

import numpy as np

from raildyn_core.track.base import Irregularity


class HarmonicIrregularity(Irregularity):
    """zeta(s) = zeta_0 cos(2 pi s / Lambda), eq. (56).

    Parameters
    ----------
    amplitude_m : float
        zeta_0, m (>= 0).
    wavelength_m : float
        Lambda, m (> 0).
    """

    def __init__(self, amplitude_m: float, wavelength_m: float):
        if not (math.isfinite(wavelength_m) and wavelength_m > 0.0):
            raise ValueError(f"wavelength_m must be a finite number > 0, got {wavelength_m!r}")
        self.amplitude_m = float(amplitude_m)
        self.wavelength_m = float(wavelength_m)
        self.wavenumber = 2.0 * math.pi / self.wavelength_m  # rad/m

    def _evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = self.wavenumber
        phase = k * s
        zeta = self.amplitude_m * np.cos(phase)
        dzeta = -self.amplitude_m * k * np.sin(phase)
        return zeta, dzeta, -k * k * zeta
