"""Scenario and result schemas shared by the core, the CLI, the API and the workers.

The blocks of a result are defined in ``result_schema.py`` and named here too.

Every request model forbids unknown fields, so a misspelt field is an error naming it.
Units are in the field names (``speed_kmh``, ``amplitude_mm``) or in the descriptions.
"""

from __future__ import annotations

import hashlib
import json
import math
from typing import Any, ClassVar, Literal

from pydantic import BaseModel, Field, ValidationInfo, field_validator, model_validator
from pydantic_core import PydanticCustomError

from raildyn_core.request_base import LIMIT_EXCEEDED, Request, limit_error
from raildyn_core.schema.contact_geometry import ContactGeometry, refuse_replaced_overrides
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
    TrackQuality,
    Validity,
    YQSummary,
    unit,
)

# the track types: each is a module of raildyn_core.track registered there (track/spec.py); their
# requests and limits are named here too, where the scenario's users have always imported them
from raildyn_core.track import TRACK_TAGS, TRACK_TYPES, HarmonicTrack, IsolatedTrack, MeasuredTrack, RandomTrack, Track
from raildyn_core.track.harmonic import (
    MAX_HARMONIC_FREQUENCY_HZ,
    MAX_WAVELENGTH_M,
    MIN_HARMONIC_FREQUENCY_HZ,
    MIN_WAVELENGTH_M,
)
from raildyn_core.track.isolated import isolated_duration_s
from raildyn_core.track.measured import (
    MAX_MEASURED_ABS_X_M,
    MAX_MEASURED_SAMPLES,
    MAX_MEASURED_SPAN_M,
    MIN_MEASURED_SPACING_M,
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
#: Largest number of stored samples of one time series (duration x sample rate), per model.
MAX_SAMPLES = 2_000_000
#: Fewest output samples in the evaluation window: the Welch PSD and the comfort values need two
#: (``spectra.window_indices``, else the run fails after it is done); two more keep the check clear of the
#: rounding of the sample times (duration_s 1e-300 was accepted and failed in the worker).
MIN_WINDOW_SAMPLES = 4

#: what ``models`` may name: a model, or "auto" alone (the linear model, the non-linear one where the
#: linear result may be invalid: ``raildyn_core.simulation.fidelity``)
RequestedModel = Literal["linear", "nonlinear", "auto"]


def canonical_json(data: Any) -> str:
    """JSON with sorted keys and no spaces: equal documents give equal strings."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def fingerprint(data: Any) -> str:
    """The one content fingerprint of the project (scenario ids, analysis and cache keys, batch ids):
    the first 32 hex digits of the SHA-256 of :func:`canonical_json`."""
    return hashlib.sha256(canonical_json(data).encode()).hexdigest()[:32]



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
        'rail profile pair (docs/contact-geometry.md), on whose contact table both models run (the linear '
        'one linearised at linearisation_amplitude_mm, the non-linear one with the flange as a Hertz contact)',
        # the default is left out of the dump, so the fingerprint (the scenario id, cache keys) and the
        # stored request of every scenario written before the field existed stay the same
        exclude_if=lambda g: g == "paper")


    @field_validator("track", mode="before")
    @classmethod
    def _track_type(cls, v: object) -> object:
        # pydantic's own message for a missing tag names neither the field nor the choices
        if isinstance(v, dict) and v.get("type") not in TRACK_TAGS:  # a tuple: an unhashable "type" is no tag
            given = "is missing" if "type" not in v else f"is {v['type']!r}"
            raise PydanticCustomError("track_type", "track.type {given}: give one of {choices}",
                                      {"given": given, "choices": ", ".join(TRACK_TAGS)})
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
    def _track_at_speed(cls, t: Track, info: ValidationInfo) -> Track:
        # the bounds a track type derives from the speed (a harmonic track's V / Lambda)
        v_kmh = info.data.get("speed_kmh")
        if v_kmh is not None:
            t.check_at_speed(v_kmh)
        return t

    @model_validator(mode="after")
    def _geometry(self) -> Scenario:
        refuse_replaced_overrides(self.vehicle, self.contact_geometry)
        return self

    #: a request that runs in time and records samples; the spectral analysis (StochasticRequest) does not,
    #: so the window and sample checks of a time-domain run do not apply to it
    records_samples: ClassVar[bool] = True

    @model_validator(mode="after")
    def _sample_budget(self) -> Scenario:
        if not self.track.resolved or not self.records_samples:
            return self  # checked again when admission puts the stored samples in (service.storage.tracks)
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
            start, field = self.track.default_evaluation_start_s(duration), "duration_s"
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
        return self.track.default_duration_s(self.speed_ms)

    def canonical_json(self) -> str:
        """Normalised JSON: defaults filled, keys sorted; equal scenarios give equal strings."""
        return canonical_json(self.model_dump(mode="json"))

    def fingerprint(self) -> str:
        return fingerprint(self.model_dump(mode="json"))

    def title(self) -> str:
        """One line naming the run (figure titles, report labels): speed and track."""
        return f"{self.speed_kmh:g} km/h, {self.track.describe(self.speed_ms)}"


# ---------------------------------------------------------------- results


class Result(BaseModel):
    # echoed from the scenario so that a result read alone says what it is (null in results stored earlier)
    speed_kmh: float | None = unit("km/h", "the scenario's speed, km/h", default=None)
    track: Track | None = Field(default=None, description="the scenario's track")
    models: dict[str, ModelResult]
    validity: Validity
    compare: Compare | None = None
    evaluation_window_s: list[float] = unit("s", "[start, end] of maxima and RMS, s")
    duration_s: float = unit("s", "simulated time, s")
    derived: dict[str, float] = Field(default_factory=dict, description="vehicle derived quantities")
    fidelity: Fidelity | None = Field(default=None, description='present when the scenario asked for ["auto"]')
    track_quality: TrackQuality | None = Field(
        default=None, description="a measured track's UIC 518 class at the scenario's speed (per 200 m section)")


__all__ = [
    # limits and the request base
    "MAX_SPEED_KMH", "MIN_SPEED_KMH", "MIN_SAMPLE_RATE_HZ", "MAX_HARMONIC_FREQUENCY_HZ", "MAX_WAVELENGTH_M",
    "MIN_HARMONIC_FREQUENCY_HZ", "MIN_WAVELENGTH_M",
    "MAX_SAMPLES", "MAX_MEASURED_SAMPLES", "MAX_MEASURED_SPAN_M", "MAX_MEASURED_ABS_X_M",
    "MIN_MEASURED_SPACING_M", "MIN_WINDOW_SAMPLES", "LIMIT_EXCEEDED", "limit_error", "canonical_json", "fingerprint",
    "isolated_duration_s", "Request",
    # the scenario
    "RequestedModel", "HarmonicTrack", "IsolatedTrack", "RandomTrack", "MeasuredTrack", "Track", "TRACK_TYPES",
    "TRACK_TAGS", "Scenario",
    # the result, its blocks from result_schema
    "Result", "ModelName", "ModelResult", "PointStats", "CreepageSummary", "PointComfort", "Psd", "YQSummary",
    "SumYSummary", "QSummary", "Safety", "Fidelity", "Validity", "ComfortDiff", "Compare", "TrackQuality",
]
