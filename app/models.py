"""Request and response schemas of the API. Scenario and result documents are the core's own
(``raildyn_core.schema.scenario``); this module adds the envelopes around them. Request models forbid unknown
fields; units are in the field names or descriptions.
"""

from __future__ import annotations

import itertools
import json
import math
from datetime import UTC, datetime
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    create_model,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from app.limits import BATCH_LIMIT
from app.table import COLUMNS
from raildyn_core.analysis import DomainRequest
from raildyn_core.analysis.ensemble import EnsembleSpec
from raildyn_core.analysis.results import (  # noqa: F401  (re-exported: the API's schemas by these names)
    CriticalSpeedResult,
    DomainResult,
    DomainRow,
    LeastDamped,
    Linearisation,
    Mode,
    ModesResult,
    Participation,
    StochasticValidity,
)
from raildyn_core.schema.scenario import LIMIT_EXCEEDED, Request, Result, Safety, Scenario
from service.analysis_requests import SpeedKmh, VehicleOverrides
from service.storage import FailureKind, Record, TaskStatus


def timestamp(t: float | None) -> datetime | None:
    return datetime.fromtimestamp(t, UTC) if t is not None else None


def iso(t: float | None) -> str | None:
    """A Unix time as pydantic writes a UTC datetime (``2026-01-31T12:00:00.123456Z``)."""
    ts = timestamp(t)
    return ts.isoformat().replace("+00:00", "Z") if ts is not None else None


# ---------------------------------------------------------------- health


class HealthPublic(BaseModel):
    status: Literal["ok", "unavailable"] = Field(description="ok when the job store answers")
    redis: Literal["ok", "unreachable"] = Field(description="reachability of Redis")
    detail: str | None = Field(default=None, description="why Redis is unreachable")
    workers: int | None = Field(default=None, description="live RQ workers on the service's queues (an RQ "
                                                          "heartbeat within the last 20 s by default)")
    queued_jobs: dict[str, int] | None = Field(default=None, description="jobs waiting, per queue")
    version: str


# ---------------------------------------------------------------- scenarios


class TaskAccepted(BaseModel):
    id: str = Field(description="task id: the fingerprint of the normalised request")
    status: TaskStatus
    deduplicated: bool = Field(description="an identical request was already stored: its job and result "
                                           "are shared instead of running again")


#: the failure fields of every status document that has an ``error``
FAILURE_KIND_DESCRIPTION = ("what made the run fail, when a worker failed it (null otherwise, and on records "
                            "older than the field): the core's failure status, timeout, storage (the blob store "
                            "failed: retryable, resubmit) or internal")
FAILURE_T_DESCRIPTION = "time into the simulated run at which it failed, s; null when not known"


class ScenarioPublic(BaseModel):
    id: str
    status: TaskStatus
    progress: float = Field(ge=0, le=1, description="fraction of the simulation done")
    scenario: Scenario = Field(description="the normalised scenario (defaults filled in)")
    result: Result | None = Field(default=None, description="result document, when finished")
    error: str | None = Field(default=None, description="reason of the failure, when failed")
    failure_kind: FailureKind | None = Field(default=None, description=FAILURE_KIND_DESCRIPTION)
    failure_t_s: float | None = Field(default=None, description=FAILURE_T_DESCRIPTION)
    attempts: int = Field(description="jobs enqueued for this scenario (more than 1 after a lost job or a "
                                      "resubmission of a failure)")
    data_lost: str | None = Field(default=None, description="why the stored time series or PSD of this finished "
                                  "run are gone (missing or unreadable in the blob store), when found so; "
                                  "resubmitting the scenario runs it again")
    created_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None

    @staticmethod
    def json_from_record(rec: Record, result_json: bytes | None) -> bytes:
        """This document, serialised straight from the stored JSON (validated when it was stored):
        the status poll is the hottest path of the API."""
        head = {"id": rec.id, "status": rec.status.value, "progress": rec.progress, "error": rec.error,
                "failure_kind": rec.failure_kind.value if rec.failure_kind is not None else None,
                "failure_t_s": rec.failure_t_s, "attempts": rec.attempts, "data_lost": rec.data_lost,
                "created_at": iso(rec.created_at),
                "started_at": iso(rec.started_at), "finished_at": iso(rec.finished_at)}
        result = result_json if rec.status == TaskStatus.FINISHED and result_json is not None else b"null"
        return (json.dumps(head)[:-1] + ', "scenario": ' + rec.request + ', "result": ').encode() + result + b"}"


class PointCompare(BaseModel):
    linear_max_ms2: float = Field(description="linear model, max |lateral acceleration|, m/s^2")
    nonlinear_max_ms2: float = Field(description="non-linear model, max |lateral acceleration|, m/s^2")
    max_diff_pct: float | None = Field(description="(linear - nonlinear) / nonlinear x 100 of max, %; null "
                                              "when the non-linear value is 0")
    linear_rms_ms2: float = Field(description="linear model, RMS lateral acceleration, m/s^2")
    nonlinear_rms_ms2: float = Field(description="non-linear model, RMS lateral acceleration, m/s^2")
    rms_diff_pct: float | None = Field(description="(linear - nonlinear) / nonlinear x 100 of RMS, %; null "
                                              "when the non-linear value is 0")


class ComparePublic(BaseModel):
    id: str
    max_diff_pct: dict[str, float | None] = Field(
        description="per point, (linear - nonlinear) / nonlinear x 100, %; null when the non-linear value is 0")
    rms_diff_pct: dict[str, float | None] = Field(description="per point, same for the RMS values, %")
    points: dict[str, PointCompare] = Field(description="centre, front, rear: both models' values")
    creepage_max: dict[str, float] = Field(description="largest creepage per model, -")
    linear_model_valid: bool = Field(description="creepage stays below the creepage limit and no flange contact "
                                                 "(judged on the non-linear run)")
    safety: dict[str, Safety | None] = Field(
        default_factory=dict, description="per model, wheel-rail forces against EN 14363 (Y/Q, sum Y, Q), "
        "raw and 2 m sliding mean")


class TimeseriesPublic(BaseModel):
    id: str
    model: Literal["linear", "nonlinear"]
    samples: int = Field(description="number of rows")
    offset: int = Field(default=0, description="stored sample of the first row")
    stride: int = Field(default=1, description="stored samples from one row to the next")
    total_samples: int | None = Field(default=None, description="samples of the whole stored series")
    columns: dict[str, list[float]] = Field(
        description="t_s (s), acc_{centre,front,rear}_ms2 (m/s^2), creepage_w1..w4 (-), zeta_w1..w4_mm (mm), "
        "y_w1_right_kn..q_w4_left_kn: lateral Y and vertical Q of each wheel (kN, Y > 0 toward the right rail)")


class PsdPublic(BaseModel):
    """Welch PSD of one model's carbody lateral accelerations (``raildyn_core.post.spectra.psd``)."""

    model_config = ConfigDict(extra="allow")
    resolution_hz: float = Field(description="frequency resolution, Hz")
    frequency_hz: list[float] = Field(description="frequencies, Hz")
    psd: dict[str, list[float]] = Field(description="centre, front, rear: PSD at each frequency, (m/s^2)^2/Hz")
    dominant_hz: dict[str, list[float]] = Field(description="centre, front, rear: dominant frequencies, Hz")


# ---------------------------------------------------------------- batches


AmplitudeMm = Annotated[float, Field(ge=0, le=100, description="amplitude zeta_0, mm")]


class Sweep(Request):
    """A base scenario and lists of values; the batch is their product (speeds outer, amplitudes inner)."""

    base: Scenario
    speeds_kmh: list[SpeedKmh] | None = Field(default=None, min_length=1, description="speeds, km/h")
    amplitudes_mm: list[AmplitudeMm] | None = Field(
        default=None, min_length=1, description="track amplitudes, mm (harmonic or isolated track)")
    _scenarios: list[Scenario] = PrivateAttr(default_factory=list)

    @model_validator(mode="after")
    def _expand(self) -> Sweep:
        if self.amplitudes_mm is not None and not hasattr(self.base.track, "amplitude_mm"):
            raise ValueError(f"amplitudes_mm: a {self.base.track.type} track has no amplitude_mm")
        base = self.base.model_dump(mode="json")
        for v, a in itertools.product(self.speeds_kmh or [base["speed_kmh"]],
                                      self.amplitudes_mm or [base["track"].get("amplitude_mm")]):
            data = {**base, "speed_kmh": v}
            if self.amplitudes_mm is not None:
                data["track"] = {**base["track"], "amplitude_mm": a}
            try:
                self._scenarios.append(Scenario.model_validate(data))
            except ValidationError as e:
                raise ValueError(f"speed_kmh={v}, amplitude_mm={a}: {e.errors()[0]['msg']}") from None
        return self

    def scenarios(self) -> list[Scenario]:
        return self._scenarios


def _check_batch_size(n: int, what: str) -> None:
    """413 (``LIMIT_EXCEEDED``) when a batch of ``n`` scenarios passes the app's ``RAILDYN_MAX_BATCH_SIZE``."""
    limit = BATCH_LIMIT.get()
    if limit is not None and n > limit:
        raise PydanticCustomError(LIMIT_EXCEEDED, "{what} exceed the batch limit of {limit} "
                                  "(RAILDYN_MAX_BATCH_SIZE); split the batch", {"what": what, "limit": limit})


class BatchCreate(Request):
    """Exactly one of ``scenarios`` (a list) or ``sweep`` (a product of values around a base scenario).

    Two optional fields, not a ``oneOf``: a client generator types both (the rule "exactly one" is checked
    by the service and answered with a 422)."""

    title: str = Field(default="", max_length=200, description="shown in the report")
    # absent means None; an explicit null is refused like any other non-list (hence the non-optional
    # annotations with a None default, which mypy cannot know pydantic does not validate)
    scenarios: list[Scenario] = Field(default=None, min_length=1,  # type: ignore[arg-type]
                                      description="the scenarios, in order")
    sweep: Sweep = Field(default=None,  # type: ignore[assignment]
                         description="a base scenario and the values to sweep")
    ensemble: EnsembleSpec = Field(default=None,  # type: ignore[assignment]
                                   description="N seeds of one random-track scenario; "
                                   "statistics at GET /batches/{id}/ensemble")

    # Counted from the raw body, before any scenario of it is validated or expanded: a 10 kB sweep of
    # 600 x 600 is 360000 scenarios, and a list of 100000 costs seconds to validate item by item.
    @field_validator("scenarios", mode="before")
    @classmethod
    def _list_size(cls, v: object) -> object:
        if isinstance(v, list):
            _check_batch_size(len(v), f"{len(v)} scenarios listed")
        return v

    @field_validator("sweep", mode="before")
    @classmethod
    def _sweep_size(cls, v: object) -> object:
        if isinstance(v, dict):
            axes = {k: len(v[k]) for k in ("speeds_kmh", "amplitudes_mm") if isinstance(v.get(k), list)}
            n = math.prod(axes.values())  # empty lists are refused by the sweep itself
            _check_batch_size(n, " x ".join(f"{m} {k}" for k, m in axes.items()) + f" = {n} scenarios")
        return v

    @field_validator("ensemble", mode="before")
    @classmethod
    def _ensemble_size(cls, v: object) -> object:
        if isinstance(v, dict):
            n = v.get("n_seeds") if "seeds" not in v else (len(v["seeds"]) if isinstance(v["seeds"], list) else None)
            if isinstance(n, float) and n.is_integer():  # JSON Schema's integer, as EnsembleSpec takes it
                n = int(n)
            if isinstance(n, int) and not isinstance(n, bool):
                _check_batch_size(n, f"{n} seeds")
        return v

    @model_validator(mode="after")
    def _one_source(self) -> BatchCreate:
        if sum(x is not None for x in (self.scenarios, self.sweep, self.ensemble)) != 1:
            raise ValueError("give exactly one of scenarios, sweep or ensemble")
        return self

    def expanded(self) -> list[Scenario]:
        if self.ensemble is not None:
            return self.ensemble.scenarios()
        return self.scenarios if self.scenarios is not None else self.sweep.scenarios()


class BatchAccepted(BaseModel):
    id: str
    status: TaskStatus
    total: int = Field(description="scenarios in the batch")
    new: int = Field(description="scenarios not stored before (the others reuse stored results)")
    scenario_ids: list[str] = Field(description="scenario ids, in submission order")


def _column_type(t: type) -> Any:
    return t | None


_ROW_FIELDS: dict[str, Any] = {name: (_column_type(t), Field(default=None, description=d)) for name, t, d in COLUMNS}
ResultRow = create_model(
    "ResultRow", __doc__="One scenario of a batch as a flat row; empty where a value does not apply.", **_ROW_FIELDS,
)


class BatchPublic(BaseModel):
    id: str
    title: str
    status: TaskStatus = Field(description="queued: none started; started: some running or waiting; "
                                       "finished: every scenario finished or failed")
    total: int
    queued: int
    started: int
    finished: int
    failed: int
    deleted: int = Field(description="scenarios deleted since the batch was submitted")
    progress: float = Field(ge=0, le=1, description="mean progress of the scenarios")
    created_at: datetime
    offset: int = Field(default=0, description="index of the first row in results")
    limit: int = Field(default=0, description="most rows in results; the page is offset to offset + limit - 1")
    results: list[ResultRow] | None = Field(
        default=None, description="one row per scenario of the page, in submission order (omitted with "
                                  "include_results=false); /batches/{id}/results streams the whole table")


# ---------------------------------------------------------------- vehicle and analyses

class VehicleRequest(Request):
    vehicle: VehicleOverrides


class Parameter(BaseModel):
    value: float
    unit: str


class VehicleReport(BaseModel):
    parameters: dict[str, Parameter] = Field(description="every parameter by symbol, with its SI unit")
    derived: dict[str, float] = Field(description="derived contact quantities; units in the names")


# the analyses' results are the core's (raildyn_core.analysis.results); the API's names for the top-level ones


class ModesPublic(ModesResult):
    pass


class CriticalSpeedPublic(CriticalSpeedResult):
    model_config = ConfigDict(extra="allow")  # a cached answer (store.cached) is served as it was stored


class DomainPublic(BaseModel):
    id: str
    status: TaskStatus
    progress: float = Field(ge=0, le=1)
    request: DomainRequest = Field(description="the normalised request")
    result: DomainResult | None = Field(default=None, description="the rows, when finished")
    error: str | None = None
    failure_kind: FailureKind | None = Field(default=None, description=FAILURE_KIND_DESCRIPTION)
    failure_t_s: float | None = Field(default=None, description=FAILURE_T_DESCRIPTION)
    created_at: datetime
    finished_at: datetime | None = None
