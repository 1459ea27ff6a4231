"""Scenario and result schemas shared by the core, the CLI, the API and the workers.

The blocks of a result are defined in ``result_schema.py`` and named here too.

Every request model forbids unknown fields, so a misspelt field is an error naming it.
Units are in the field names (``speed_kmh``, ``amplitude_mm``) or in the descriptions.
"""

from __future__ import annotations

import hashlib
import json
import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, ValidationInfo, field_validator, model_serializer, model_validator
from pydantic_core import PydanticCustomError

from raildyn_core.request_base import JsonInt, Request
from raildyn_core.schema.contact_geometry import ContactGeometry
from raildyn_core.schema.result import (
    ComfortDiff,
    Compare,
    CreepageSummary,
    Fidelity,
    ModelName,
    ModelResult,
    PointComfort,
    PointStats,
    Psd,
    QSummary,
    Safety,
    SumYSummary,
    Validity,
    YQSummary,
)

#: Speeds above this are refused: the explicit step needed by the stiff creep modes and the
#: paper's validation range (100-200 km/h) make results beyond it untrustworthy.
MAX_SPEED_KMH = 400.0
#: Speeds below this are refused: creepages divide by V and the creep damping, which grows as 1/V,
#: would force an explicit step far below a microsecond near standstill.
MIN_SPEED_KMH = 5.0
#: Sample rates at or below this are refused: the EN 12299 weighting filters (Wd, Wb) reach 8 Hz, and the
#: Nyquist frequency of the output must lie above their band for comfort values to mean anything.
MIN_SAMPLE_RATE_HZ = 8.0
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
#: Largest number of stored samples of one time series (duration x sample rate), per model.
MAX_SAMPLES = 2_000_000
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
#: Fewest output samples in the evaluation window: the Welch PSD and the comfort values need two
#: (``spectra.window_indices``, else the run fails after it is done); two more keep the check clear of the
#: rounding of the sample times (duration_s 1e-300 was accepted and failed in the worker).
MIN_WINDOW_SAMPLES = 4

#: what ``models`` may name: a model, or "auto" alone (the linear model, the non-linear one where the
#: linear result may be invalid: ``raildyn_core.simulation.fidelity``)
RequestedModel = Literal["linear", "nonlinear", "auto"]

#: pydantic error type of a request that is well formed but larger than the service accepts (413)
LIMIT_EXCEEDED = "limit_exceeded"


def limit_error(message: str) -> PydanticCustomError:
    return PydanticCustomError(LIMIT_EXCEEDED, message)


def canonical_json(data: Any) -> str:
    """JSON with sorted keys and no spaces: equal documents give equal strings."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def fingerprint(data: Any) -> str:
    """The one content fingerprint of the project (scenario ids, analysis and cache keys, batch ids):
    the first 32 hex digits of the SHA-256 of :func:`canonical_json`."""
    return hashlib.sha256(canonical_json(data).encode()).hexdigest()[:32]


def isolated_duration_s(start_m: float, length_m: float, speed_ms: float) -> float:
    """Default run length over an isolated defect, s: the defect passes the last wheelset (2 a_c + 2 a_b
    = 21.56 m behind the first; 25 m) and 8 s of decay follow."""
    return (start_m + length_m + 25.0) / speed_ms + 8.0


class HarmonicTrack(Request):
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


class IsolatedTrack(Request):
    """Isolated sin^2 defect, eq. (59), met by the first wheelset at x = start_m."""

    type: Literal["isolated"]
    amplitude_mm: float = Field(ge=0, le=100, description="zeta_0, mm")
    length_m: float = Field(default=10.0, gt=0, le=1000, description="L, m")
    start_m: float = Field(default=5.0, ge=0, le=10_000,
                           description="distance run by the first wheelset before the defect, m")


class RandomTrack(Request):
    """Pseudo-random alignment, eq. (60)-(63): ORE B176 spectrum scaled to the UIC 518 limit."""

    type: Literal["random"]
    quality: Literal["QN1", "QN2"] = "QN1"
    seed: JsonInt = Field(default=0, ge=0, le=2**32 - 1, description="seed of the random phases")
    length_m: float | None = Field(default=None, gt=0, le=200_000,
                                   description="track length, m (default: speed x duration)")
    amplitude_limit_mm: float | None = Field(default=None, gt=0, le=100,
                                             description="zeta_adm, mm, overriding the quality preset")
    fade_in_m: float = Field(default=50.0, ge=0, le=10_000, description="L_0 of eq. (62), m")
    scaling: Literal["paper", "spectrum"] = Field(
        default="paper", description="'paper': eq. (61), max |zeta| = zeta_adm; 'spectrum': the ORE B176 "
        "level of the quality, unscaled (a sample of the PSD)")
    wavelength_band_m: list[float] = Field(
        default_factory=lambda: [3.0, 150.0], min_length=2, max_length=2,
        description="[shortest, longest] wavelength of the components, m (1-1000 m; either order)")
    amplitude_table: Literal["paper", "uic518"] = Field(
        default="paper", description="zeta_adm preset with 'paper' scaling: 'paper' 4 / 6 mm (QN1 / QN2), "
        "'uic518' the UIC 518 speed bands")

    @field_validator("wavelength_band_m")
    @classmethod
    def _band(cls, v: list[float]) -> list[float]:
        lo, hi = sorted(v)  # its two ends in either order (JSON Schema can state that, not an order)
        if not (1.0 <= lo < hi <= 1000.0):
            raise ValueError(f"wavelength_band_m must be two different wavelengths within 1-1000 m, got {v}")
        return [lo, hi]  # stored as [shortest, longest], so either order gives the same scenario id


class MeasuredTrack(Request):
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


Track = Annotated[HarmonicTrack | IsolatedTrack | RandomTrack | MeasuredTrack, Field(discriminator="type")]
TRACK_TYPES = ("harmonic", "isolated", "random", "measured")


class Scenario(Request):
    """One simulation request (docs/service.md#use-it; the physics: docs/physics.md)."""

    speed_kmh: float = Field(ge=MIN_SPEED_KMH, le=MAX_SPEED_KMH, description="vehicle speed V, km/h")
    track: Track
    models: list[RequestedModel] = Field(
        default_factory=lambda: list[RequestedModel](["linear", "nonlinear"]), min_length=1,
        description='models to run: "linear", "nonlinear", or ["auto"] (linear, and non-linear only where '
        'the linear result may be invalid; the result\'s fidelity block says which)')
    vehicle: dict[str, float] = Field(default_factory=dict,
                                      description="parameter overrides by symbol, SI units")
    # at least (MIN_WINDOW_SAMPLES - 1) / 5000 Hz: anything shorter holds too few samples at every rate
    duration_s: float | None = Field(default=None, ge=(MIN_WINDOW_SAMPLES - 1) / 5000, le=3600,
                                     description="simulated time, s (default from the track)")
    sample_rate_hz: float = Field(default=200.0, gt=MIN_SAMPLE_RATE_HZ, le=5000,
                                  description="output sample rate, Hz (above 8 Hz: the comfort filters)")
    creepage_limit: float = Field(default=0.0015, gt=0, le=1, description="validity limit of creepage")
    step_s: float | None = Field(default=None, gt=0, le=0.01, description="integration step override, s")
    evaluation_start_s: float | None = Field(
        default=None, ge=0, lt=MAX_SAMPLES / MIN_SAMPLE_RATE_HZ, description="start of the window for maxima and "
        "RMS, s, before the end of the run (default: harmonic, the last half of the run; otherwise the whole run)")
    contact_geometry: Literal["paper"] | ContactGeometry = Field(
        default="paper", description='"paper": the paper\'s constant cone and flange spring; or a wheel and '
        'rail profile pair (docs/contact-geometry.md), on which the linear model runs linearised at '
        'linearisation_amplitude_mm (the non-linear model does not run on profiles yet)',
        # the default is left out of the dump, so the fingerprint (the scenario id, cache keys) and the
        # stored request of every scenario written before the field existed stay the same
        exclude_if=lambda g: g == "paper")


    @field_validator("track", mode="before")
    @classmethod
    def _track_type(cls, v: object) -> object:
        # pydantic's own message for a missing tag names neither the field nor the choices
        if isinstance(v, dict) and v.get("type") not in TRACK_TYPES:
            given = "is missing" if "type" not in v else f"is {v['type']!r}"
            raise PydanticCustomError("track_type", "track.type {given}: give one of {choices}",
                                      {"given": given, "choices": ", ".join(TRACK_TYPES)})
        return v

    @field_validator("models")
    @classmethod
    def _unique_models(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("each model may be named once")
        if "auto" in v and len(v) > 1:
            raise ValueError('"auto" chooses the models itself: give it alone, as ["auto"]')
        return v

    @field_validator("vehicle")
    @classmethod
    def _known_parameters(cls, v: dict[str, float]) -> dict[str, float]:
        from raildyn_core.vehicle import validate_overrides

        validate_overrides(v)
        return v

    @field_validator("track")
    @classmethod
    def _harmonic_at_speed(cls, t: Track, info: ValidationInfo) -> Track:
        # each bound holds on its own field; here the one derived from it at this speed. ctx "field" names
        # the offending field inside the track (the API reports track.wavelength_m)
        v_kmh = info.data.get("speed_kmh")
        if not isinstance(t, HarmonicTrack) or v_kmh is None:
            return t
        v = v_kmh / 3.6
        if t.wavelength_m is not None and v / t.wavelength_m > MAX_HARMONIC_FREQUENCY_HZ:
            raise PydanticCustomError(
                "harmonic_range", f"wavelength_m = {t.wavelength_m:g} m gives V / Lambda = {v / t.wavelength_m:.3g} "
                f"Hz at {v_kmh:g} km/h, above {MAX_HARMONIC_FREQUENCY_HZ:g} Hz", {"field": "wavelength_m"})
        if t.frequency_hz is not None and v / t.frequency_hz > MAX_WAVELENGTH_M:
            raise PydanticCustomError(
                "harmonic_range", f"frequency_hz = {t.frequency_hz:g} Hz gives Lambda = V / f = "
                f"{v / t.frequency_hz:.3g} m at {v_kmh:g} km/h, above {MAX_WAVELENGTH_M:g} m",
                {"field": "frequency_hz"})
        return t

    @model_validator(mode="after")
    def _geometry(self) -> Scenario:
        if isinstance(self.contact_geometry, str):
            return self
        from raildyn_core.models.table_vehicle import conflicting_overrides

        bad = conflicting_overrides(self.vehicle)
        if bad:
            raise PydanticCustomError(
                "geometry_override", "vehicle: {names} cannot be set with a profile contact_geometry, which "
                "gives them (the contact table's conicity, contact angle, radii and flange); leave them out or "
                'use contact_geometry "paper"', {"names": ", ".join(bad), "field": "vehicle"})
        if any(m != "linear" for m in self.models):
            raise PydanticCustomError(
                "geometry_model", 'models: only "linear" runs on a profile contact_geometry so far (the '
                'non-linear model on a contact table is not built yet); give models ["linear"] or '
                'contact_geometry "paper"', {"field": "models"})
        return self

    @model_validator(mode="after")
    def _sample_budget(self) -> Scenario:
        if isinstance(self.track, MeasuredTrack) and self.track.track_id is not None:
            return self  # checked again when admission puts the stored samples in (app.storage.tracks)
        if self.evaluation_start_s is not None and self.evaluation_start_s >= self.resolved_duration_s():
            raise ValueError("evaluation_start_s must be before the end of the run")
        n = self.resolved_duration_s() * self.sample_rate_hz
        if n > MAX_SAMPLES:
            raise limit_error(f"duration_s x sample_rate_hz = {n:.0f} samples exceeds the limit {MAX_SAMPLES}")
        self._window_samples()
        return self

    def _window_samples(self) -> None:
        """Refuse a run whose evaluation window holds fewer than MIN_WINDOW_SAMPLES output samples."""
        duration = self.resolved_duration_s()
        # the run's sample times are k / sample_rate_hz, k = 0 .. floor(duration x rate) (simulate.prepare)
        n_out = int(math.floor(duration * self.sample_rate_hz + 1e-9)) + 1
        if self.evaluation_start_s is not None:
            start, field = self.evaluation_start_s, "evaluation_start_s"
        else:
            start, field = (0.5 * duration if isinstance(self.track, HarmonicTrack) else 0.0), "duration_s"
        first = max(0, math.ceil(start * self.sample_rate_hz - 1e-9))
        if n_out - first < MIN_WINDOW_SAMPLES:
            what = "duration_s" if self.duration_s is not None else "the track's default duration"
            raise PydanticCustomError(
                "too_few_samples", f"the evaluation window [{start:g}, {duration:g}] s holds {max(n_out - first, 0)} "
                f"output samples at {self.sample_rate_hz:g} Hz, fewer than {MIN_WINDOW_SAMPLES} ({what} = "
                f"{duration:g} s): lengthen the run or raise sample_rate_hz", {"field": field})

    @property
    def speed_ms(self) -> float:
        return self.speed_kmh / 3.6

    def resolved_duration_s(self) -> float:
        """Run length, s: given, or long enough for the track type to show its response."""
        if self.duration_s is not None:
            return self.duration_s
        v = self.speed_ms
        t = self.track
        if isinstance(t, HarmonicTrack):
            return 30.0
        if isinstance(t, IsolatedTrack):
            return isolated_duration_s(t.start_m, t.length_m, v)
        if isinstance(t, RandomTrack):
            return (t.length_m / v) if t.length_m is not None else 60.0
        if t.track_id is not None:
            raise ValueError("track.track_id: the stored track's samples are not resolved yet")
        return (t.x_m[-1] - t.x_m[0]) / v

    def canonical_json(self) -> str:
        """Normalised JSON: defaults filled, keys sorted; equal scenarios give equal strings."""
        return canonical_json(self.model_dump(mode="json"))

    def fingerprint(self) -> str:
        return fingerprint(self.model_dump(mode="json"))

    def title(self) -> str:
        """One line naming the run (figure titles, report labels): speed and track."""
        t = self.track
        if isinstance(t, HarmonicTrack):
            lam = t.wavelength_at(self.speed_ms)
            return (f"{self.speed_kmh:g} km/h, harmonic {t.amplitude_mm:g} mm, {lam:.2f} m "
                    f"({self.speed_ms / lam:.2f} Hz)")
        if isinstance(t, IsolatedTrack):
            return f"{self.speed_kmh:g} km/h, isolated defect {t.amplitude_mm:g} mm over {t.length_m:g} m"
        if isinstance(t, RandomTrack):
            return f"{self.speed_kmh:g} km/h, random track {t.quality} (seed {t.seed})"
        return f"{self.speed_kmh:g} km/h, measured track ({len(t.x_m)} samples)"


# ---------------------------------------------------------------- results


class Result(BaseModel):
    # echoed from the scenario so that a result read alone says what it is (null in results stored earlier)
    speed_kmh: float | None = Field(default=None, description="the scenario's speed, km/h")
    track: Track | None = Field(default=None, description="the scenario's track")
    models: dict[str, ModelResult]
    validity: Validity
    compare: Compare | None = None
    evaluation_window_s: list[float] = Field(description="[start, end] of maxima and RMS, s")
    duration_s: float
    derived: dict[str, float] = Field(default_factory=dict, description="vehicle derived quantities")
    fidelity: Fidelity | None = Field(default=None, description='present when the scenario asked for ["auto"]')


__all__ = [
    # limits and the request base
    "MAX_SPEED_KMH", "MIN_SPEED_KMH", "MIN_SAMPLE_RATE_HZ", "MAX_HARMONIC_FREQUENCY_HZ", "MAX_WAVELENGTH_M",
    "MAX_SAMPLES", "MAX_MEASURED_SAMPLES", "MAX_MEASURED_SPAN_M", "MAX_MEASURED_ABS_X_M",
    "MIN_MEASURED_SPACING_M", "MIN_WINDOW_SAMPLES", "LIMIT_EXCEEDED", "limit_error", "canonical_json", "fingerprint",
    "isolated_duration_s", "Request",
    # the scenario
    "RequestedModel", "HarmonicTrack", "IsolatedTrack", "RandomTrack", "MeasuredTrack", "Track", "TRACK_TYPES",
    "Scenario",
    # the result, its blocks from result_schema
    "Result", "ModelName", "ModelResult", "PointStats", "CreepageSummary", "PointComfort", "Psd", "YQSummary",
    "SumYSummary", "QSummary", "Safety", "Fidelity", "Validity", "ComfortDiff", "Compare",
]
