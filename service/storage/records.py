"""The records the service keeps (see ``service.storage`` for the keys): task records and their life cycle,
batches, and the names of a run's blob folder."""

from __future__ import annotations

import json
import time
import uuid
from dataclasses import dataclass
from enum import StrEnum

from pydantic import TypeAdapter

from raildyn_core.schema.result import Psd
from raildyn_core.schema.scenario import Result
from raildyn_core.status import RunStatus

_PSD_DOC = TypeAdapter(dict[str, Psd])


class TaskStatus(StrEnum):
    """Life cycle of a task record, as shown by the API (a run's outcome is the core's ``RunStatus``)."""

    QUEUED = "queued"
    STARTED = "started"
    FINISHED = "finished"
    FAILED = "failed"


TERMINAL = frozenset({TaskStatus.FINISHED, TaskStatus.FAILED})

#: the kinds of failure the service adds to the core's: its own names, in the order of the enum
SERVICE_FAILURES = ("timeout", "storage", "internal")

# every failing status of the core is a kind (its name in lower case), then the service's own: a status
# the core gains is a kind at once. Functional form: the members come from RunStatus
FailureKind = StrEnum(  # type: ignore[misc]
    "FailureKind", [(s.name, s.name.lower()) for s in RunStatus if s is not RunStatus.OK]
    + [(k.upper(), k) for k in SERVICE_FAILURES], module=__name__)
FailureKind.__doc__ = (
    """What made a run fail, for counting failures without reading the message. A numerical failure of
    the core is its status: ``diverged`` (a wheelset left the track), ``non_finite`` (a NaN or infinite
    state), ``wheel_lift`` (a wheel unloaded completely), ``no_convergence`` (the normal-load iteration),
    ``unstable`` (the linear model above its critical speed), ``step_too_large`` / ``step_too_small``
    (a user step out of range), ``failed`` (a core failure not classified further); ``timeout``: the
    job time-out; ``storage``: the blob store failed to take the run's data for ``RAILDYN_BLOB_RETRY_S``
    (permission, full disk, a time-out): retryable, a resubmission runs it again; ``internal``: any other
    exception (a bug: see the worker's log).""")


def job_id_for(kind: str, task_id: str, attempt: int) -> str:
    """RQ job id of the ``attempt``-th job (1-based) enqueued for a task."""
    return f"{kind}-{task_id}-{attempt}"


@dataclass(frozen=True)
class Record:
    """One task record as stored in ``P:{kind}:{id}``; times are Unix seconds."""

    kind: str
    id: str
    status: TaskStatus
    request: str
    job_id: str
    queue: str
    timeout_s: int
    attempts: int
    created_at: float
    enqueued_at: float
    progress: float = 0.0
    started_at: float | None = None
    heartbeat_at: float | None = None
    finished_at: float | None = None
    error: str | None = None
    # set by a worker that stored the failure (None on older records and on the API's own failures)
    failure_kind: FailureKind | None = None
    failure_t_s: float | None = None
    requeue_reason: str | None = None
    blobs: str | None = None
    timeseries_dropped_at: float | None = None
    # the run's stored data found missing or unreadable (why, and when it was found)
    data_lost: str | None = None
    data_lost_at: float | None = None
    # attempts made before the last resubmission of a failed record (lost jobs count from there)
    attempts_before_rerun: int = 0

    @property
    def member(self) -> str:
        return f"{self.kind}:{self.id}"

    @property
    def terminal(self) -> bool:
        return self.status in TERMINAL

    @property
    def blob_folder(self) -> str | None:
        """Blob store folder of this record's run (None when it stored no blobs)."""
        return f"{self.kind}/{self.id}/{self.blobs}" if self.blobs else None

    @classmethod
    def from_hash(cls, h: dict[bytes, bytes] | dict[bytes | str, bytes | str]) -> Record:
        """From HGETALL, or from HMGET of ``LIGHT_FIELDS`` (then ``request`` is empty)."""
        s = {reply_text(k): reply_text(v) for k, v in h.items()}

        def opt(name: str) -> float | None:
            return float(s[name]) if s.get(name) else None

        return cls(
            kind=s["kind"], id=s["id"], status=TaskStatus(s["status"]), request=s.get("request", ""),
            job_id=s["job_id"], queue=s["queue"], timeout_s=int(s["timeout_s"]),
            attempts=int(s["attempts"]), created_at=float(s["created_at"]),
            enqueued_at=float(s["enqueued_at"]), progress=float(s.get("progress") or 0.0),
            started_at=opt("started_at"), heartbeat_at=opt("heartbeat_at"), finished_at=opt("finished_at"),
            error=s.get("error") or None,
            failure_kind=FailureKind(s["failure_kind"]) if s.get("failure_kind") else None,
            failure_t_s=opt("failure_t_s"), requeue_reason=s.get("requeue_reason") or None,
            blobs=s.get("blobs") or None, timeseries_dropped_at=opt("timeseries_dropped_at"),
            data_lost=s.get("data_lost") or None, data_lost_at=opt("data_lost_at"),
            attempts_before_rerun=int(s.get("attempts_before_rerun") or 0),
        )


def reply_text(v: bytes | str) -> str:
    """A Redis reply as text (the clients here do not decode, so it is bytes; str is passed through)."""
    return v.decode() if isinstance(v, bytes) else v


#: Every record field but the request: what a batch poll needs of each of its thousands of records.
LIGHT_FIELDS = ("kind", "id", "status", "job_id", "queue", "timeout_s", "attempts", "created_at", "enqueued_at",
                "progress", "started_at", "heartbeat_at", "finished_at", "error", "failure_kind", "failure_t_s",
                "requeue_reason", "blobs", "timeseries_dropped_at", "data_lost", "data_lost_at",
                "attempts_before_rerun")


def new_blob_token() -> str:
    """Name of one run's blob folder: its creation time (ms, hex, for the orphan sweep's grace) and a
    random part (no two runs share a folder)."""
    return f"{int(time.time() * 1000):x}-{uuid.uuid4().hex[:12]}"


def token_age_s(token: str, now: float) -> float:
    """Age of a blob folder from its name; infinite for a name this module did not make."""
    try:
        return now - int(token.split("-", 1)[0], 16) / 1000
    except ValueError:
        return float("inf")


def split_psd(result_json: str) -> tuple[str, dict[str, dict]]:
    """A scenario result without its PSD arrays (``psd`` left null), and the PSDs by model."""
    doc = json.loads(result_json)
    psd = {}
    for name, model in (doc.get("models") or {}).items():
        if isinstance(model, dict) and model.get("psd") is not None:
            psd[name] = model["psd"]
            model["psd"] = None
    return json.dumps(doc, separators=(",", ":")), psd


def split_psd_of(result: Result) -> tuple[str, bytes | None]:
    """``split_psd`` of a result still a model: the result's JSON with each model's ``psd`` null, and the
    PSDs' JSON by model (None without any), the same documents, each serialised once by pydantic instead of
    dumped, parsed and dumped again (a millisecond of a 20 s sweep scenario's 30)."""
    psd = {name: m.psd for name, m in result.models.items() if m.psd is not None}
    if not psd:
        return result.model_dump_json(), None
    bare = result.model_copy(update={"models": {name: m.model_copy(update={"psd": None}) if name in psd else m
                                                for name, m in result.models.items()}})
    return bare.model_dump_json(), _PSD_DOC.dump_json(psd)


@dataclass(frozen=True)
class NewTask:
    """A task to create: its id, normalised request JSON, the queue and job timeout of its job."""

    kind: str
    id: str
    request: str
    queue: str
    timeout_s: int
    planned_steps: int = 0  # integration steps it plans (app.quota counts them per key)
    estimate_s: float = 0.0  # its wall-time estimate (a batch's chunks are sized from them: app.chunking)
    job_id: str = ""  # its first job; "" for its own (job_id_for(kind, id, 1)), else its chunk's


@dataclass(frozen=True)
class Batch:
    id: str
    title: str
    created_at: float
    scenario_ids: list[str]
