"""Harmonic alignment, eq. (56)-(58): zeta(s) = zeta_0 cos(2 pi s / Lambda).

s is measured so that the vehicle centre is at s = V t; with the front wheelset started at
s0 = a_c + a_b (see ``front_wheelset_start``) the four wheelsets see eq. (57)-(58) exactly. The track
is harmonic everywhere: the start-up transient is the vehicle model's to ramp in or discard.

The track type ``harmonic`` (:class:`HarmonicTrack`, the request) is registered here.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, model_validator
from pydantic_core import PydanticCustomError

from raildyn_core.track.base import Irregularity
from raildyn_core.track.spec import TrackSpec, register

#: Largest harmonic excitation frequency V / Lambda, Hz (as frequency_hz): beyond it the track input
#: is finer than any wheel-rail contact patch resolves and the time step would have to follow it.
MAX_HARMONIC_FREQUENCY_HZ = 100.0
#: Longest harmonic wavelength, m (as wavelength_m).
MAX_WAVELENGTH_M = 10_000.0
#: Shortest harmonic wavelength and lowest frequency, rounded up from MAX_SPEED / MAX_HARMONIC_FREQUENCY_HZ
#: (1.11 m) and MAX_SPEED / MAX_WAVELENGTH_M (0.0111 Hz): every value the schema allows then keeps both
#: limits at every allowed speed, so a schema-valid track runs (the checks at the speed stay). Alignment
#: irregularities start at 3 m (EN 13848-1, band D1 3-25 m); 0.012 Hz is a period of 83 s.
MIN_WAVELENGTH_M = 1.2
MIN_HARMONIC_FREQUENCY_HZ = 0.012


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


@register
class HarmonicTrack(TrackSpec):
    """Harmonic alignment, eq. (56)-(58): zeta = zeta_0 cos(2 pi x / Lambda) at the vehicle centre."""

    type: Literal["harmonic"]
    amplitude_mm: float = Field(ge=0, le=100, description="zeta_0, mm")
    wavelength_m: float | None = Field(default=None, ge=MIN_WAVELENGTH_M, le=MAX_WAVELENGTH_M, description="Lambda, m")
    frequency_hz: float | None = Field(default=None, ge=MIN_HARMONIC_FREQUENCY_HZ, le=MAX_HARMONIC_FREQUENCY_HZ,
                                       description="f = V / Lambda, Hz")

    @model_validator(mode="after")
    def _one_of_wavelength_frequency(self) -> HarmonicTrack:
        if (self.wavelength_m is None) == (self.frequency_hz is None):
            raise ValueError("give exactly one of wavelength_m or frequency_hz")
        return self

    def wavelength_at(self, speed_ms: float) -> float:
        if self.wavelength_m is not None:
            return self.wavelength_m
        assert self.frequency_hz is not None  # the validator asks for exactly one of the two
        return speed_ms / self.frequency_hz

    def irregularity(self, speed_ms: float, duration_s: float) -> HarmonicIrregularity:
        return HarmonicIrregularity(self.amplitude_mm * 1e-3, self.wavelength_at(speed_ms))

    def front_wheelset_start(self, a_c: float, a_b: float) -> float:
        return float(a_c + a_b)  # the vehicle centre at s = V t: eq. (57)-(58) hold exactly

    def default_duration_s(self, speed_ms: float) -> float:
        return 30.0

    def default_evaluation_start_s(self, duration_s: float) -> float:
        return 0.5 * duration_s  # the last half: the start-up transient has decayed

    def describe(self, speed_ms: float) -> str:
        lam = self.wavelength_at(speed_ms)
        return f"harmonic {self.amplitude_mm:g} mm, {lam:.2f} m ({speed_ms / lam:.2f} Hz)"

    def check_at_speed(self, speed_kmh: float) -> None:
        # each bound holds on its own field; here the one derived from it at this speed. ctx "field" names
        # the offending field inside the track (the API reports track.wavelength_m)
        v = speed_kmh / 3.6
        if self.wavelength_m is not None and v / self.wavelength_m > MAX_HARMONIC_FREQUENCY_HZ:
            raise PydanticCustomError(
                "harmonic_range", f"wavelength_m = {self.wavelength_m:g} m gives V / Lambda = "
                f"{v / self.wavelength_m:.3g} Hz at {speed_kmh:g} km/h, above {MAX_HARMONIC_FREQUENCY_HZ:g} Hz",
                {"field": "wavelength_m"})
        if self.frequency_hz is not None and v / self.frequency_hz > MAX_WAVELENGTH_M:
            raise PydanticCustomError(
                "harmonic_range", f"frequency_hz = {self.frequency_hz:g} Hz gives Lambda = V / f = "
                f"{v / self.frequency_hz:.3g} m at {speed_kmh:g} km/h, above {MAX_WAVELENGTH_M:g} m",
                {"field": "frequency_hz"})
