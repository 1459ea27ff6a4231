"""Measured alignment: a cubic spline through the samples (x_m, zeta), zero outside their range.

Fade-in: over the first L_f metres of the record the spline is multiplied by the quintic f of eq. (62),
so that a record whose first sample is not zero does not hit the vehicle as a step (the front wheelset
starts at x_m[0]). L_f = min(50 m, a quarter of the record): 50 m is the random track's default L_0
(``RandomTrack.fade_in_m``), so measured and random runs start alike; the cap keeps three quarters of
a short record untouched. Beyond the fade the samples are interpolated exactly. After the last sample
the track is ideal (zero), which the front wheelset reaches only at the end of the default run.

The track type ``measured`` (:class:`MeasuredTrack`, the request) is registered here.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_serializer, model_validator
from pydantic_core import PydanticCustomError

from raildyn_core.request_base import limit_error
from raildyn_core.track.base import Irregularity
from raildyn_core.track.spec import TrackSpec, register

#: Largest measured-track sample count accepted.
MAX_MEASURED_SAMPLES = 200_000
#: Longest measured track, x_m[-1] - x_m[0], m: the random track's longest length_m (200 km). Beyond it the
#: spline's arithmetic overflows (x_m [0, 1e300, ...] failed in the worker as an internal error).
MAX_MEASURED_SPAN_M = 200_000.0
#: Largest |x_m|, m: 10 000 km, longer than any railway line, so any chainage fits, and the float64 spacing
#: there (2e-9 m) stays far below MIN_MEASURED_SPACING_M.
MAX_MEASURED_ABS_X_M = 1.0e7
#: Closest measured samples, m: 1 mm, a thousandth of the shortest wavelength of EN 13848-1's D1 band (3 m);
#: closer samples only make the spline's slopes blow up (x_m 1e-300 apart gave a non-finite state).
MIN_MEASURED_SPACING_M = 1.0e-3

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
            from raildyn_core.track.hermite import quintic_fade  # numba with it: not at the schema's import

            f, df, d2f = quintic_fade(si - self.x_start, self.fade_in_m)
            r0, r1, r2 = f * r0, df * r0 + f * r1, d2f * r0 + 2.0 * df * r1 + f * r2
        zeta[inside], dzeta[inside], d2zeta[inside] = r0, r1, r2
        return zeta, dzeta, d2zeta


@register
class MeasuredTrack(TrackSpec):
    """Measured alignment samples, interpolated (cubic spline) between the given abscissae; or
    ``track_id``, a track stored with ``POST /tracks``, which the service replaces by its samples when it
    admits the scenario (so the scenario equals, and shares its result with, the same track inline)."""

    type: Literal["measured"]
    x_m: list[float] = Field(default_factory=list, description="abscissae along the track, m, strictly increasing "
                             "(at least 4; not with track_id)")
    zeta_mm: list[Annotated[float, Field(ge=-100, le=100)]] = Field(
        default_factory=list, description="lateral alignment at x_m, mm (|zeta| <= 100 mm, as amplitude_mm)")
    track_id: str | None = Field(default=None, max_length=64, pattern=r"^[0-9a-f]{1,64}$",
                                 description="a stored track (POST /tracks), instead of x_m and zeta_mm")

    @model_serializer(mode="wrap")
    def _without_null_track_id(self, handler):
        # an inline track's JSON, hence its scenario's id, is what it was before track_id existed, and a
        # resolved stored track's is the same as the inline one
        out = handler(self)
        if isinstance(out, dict) and out.get("track_id", 0) is None:
            del out["track_id"]
        elif isinstance(out, dict) and not out.get("x_m") and not out.get("zeta_mm"):  # a reference alone
            out.pop("x_m", None), out.pop("zeta_mm", None)
        return out

    @model_validator(mode="after")
    def _check_samples(self) -> MeasuredTrack:
        if self.track_id is not None:
            if self.x_m or self.zeta_mm:
                raise ValueError("give either track_id or x_m and zeta_mm, not both")
            return self
        if len(self.x_m) < 4 or len(self.zeta_mm) < 4:
            raise ValueError("x_m and zeta_mm need at least 4 samples each (or give a stored track's track_id)")
        if len(self.x_m) != len(self.zeta_mm):
            raise ValueError(f"x_m and zeta_mm differ in length ({len(self.x_m)} vs {len(self.zeta_mm)})")
        if len(self.x_m) > MAX_MEASURED_SAMPLES:
            raise limit_error(f"at most {MAX_MEASURED_SAMPLES} samples, got {len(self.x_m)}")
        bad = next((i for i in range(1, len(self.x_m)) if not self.x_m[i] > self.x_m[i - 1]), None)
        if bad is not None:
            raise ValueError(f"x_m must be strictly increasing: x_m[{bad}] = {self.x_m[bad]} "
                             f"follows {self.x_m[bad - 1]}")
        # messages formatted here: pydantic's templates take no format specifications
        far = next((i for i in (0, len(self.x_m) - 1) if abs(self.x_m[i]) > MAX_MEASURED_ABS_X_M), None)
        if far is not None:
            raise PydanticCustomError("measured_range", f"x_m[{far}] = {self.x_m[far]:g} m is beyond "
                                      f"+-{MAX_MEASURED_ABS_X_M:g} m", {"field": "x_m"})
        span = self.x_m[-1] - self.x_m[0]
        if span > MAX_MEASURED_SPAN_M:
            raise PydanticCustomError("measured_range", f"x_m spans {span:g} m, beyond the longest track of "
                                      f"{MAX_MEASURED_SPAN_M:g} m", {"field": "x_m"})
        close = next((i for i in range(1, len(self.x_m)) if self.x_m[i] - self.x_m[i - 1] < MIN_MEASURED_SPACING_M),
                     None)
        if close is not None:
            raise PydanticCustomError(
                "measured_range", f"x_m[{close}] - x_m[{close - 1}] = {self.x_m[close] - self.x_m[close - 1]:g} m: "
                f"samples must be at least {MIN_MEASURED_SPACING_M:g} m apart", {"field": "x_m"})
        return self

    @property
    def resolved(self) -> bool:
        return self.track_id is None  # a stored track's samples are put in when the service admits it

    def _samples_required(self) -> None:
        if self.track_id is not None:
            raise ValueError("track.track_id: a stored track is resolved by the service when it admits the "
                             "scenario; offline, 'raildyn track import FILE.csv' writes the samples")

    def irregularity(self, speed_ms: float, duration_s: float) -> MeasuredIrregularity:
        self._samples_required()
        x = np.asarray(self.x_m, dtype=float)
        z = np.asarray(self.zeta_mm, dtype=float)
        for name, values in (("x_m", x), ("zeta_mm", z)):
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                raise ValueError(f"track.{name}[{bad[0]}] = {values[bad[0]]} is not a finite number "
                                 f"({bad.size} non-finite value(s) in {name})")
        return MeasuredIrregularity(x, z * 1e-3)

    def front_wheelset_start(self, a_c: float, a_b: float) -> float:
        return float(self.x_m[0])  # the first sample

    def default_duration_s(self, speed_ms: float) -> float:
        if self.track_id is not None:
            raise ValueError("track.track_id: the stored track's samples are not resolved yet")
        return (self.x_m[-1] - self.x_m[0]) / speed_ms

    def describe(self, speed_ms: float) -> str:
        if self.track_id is not None:  # a stored track by reference (the record keeps the id, not the samples)
            return f"stored track {self.track_id[:8]}"
        return f"measured track ({len(self.x_m)} samples)"
