"""RQ job functions. Each takes a task id (plain data), reads its request from the task record, runs the
core and stores the outcome in the service's own keys (``service.storage``); the return value is only a
short JSON-serialisable summary for RQ.

A simulation that fails (``SimulationError``, a time-out, any exception) is stored as ``failed`` with a
readable reason, its kind and, when known, its simulated time (``failure_kind``), and the job itself ends
normally: retrying a deterministic failure cannot help. RQ's retries are thus left to jobs whose work
horse died or lost Redis.

The blob store is not deterministic: a write of the run's data that fails with an ``OSError``
(permission, a full disk, a network store's time-out) is tried again with back-off for
``RAILDYN_BLOB_RETRY_S`` (never past the job's time-out); if it still fails, the run is failed with the
kind ``storage``, which a resubmission runs again (``Storage.rerun``).

Liveness is not this module's business: the worker process (RQ) writes the job's ``last_heartbeat``
every monitoring interval while the work horse runs, whatever the horse does (the compiled loops also
release the GIL and return every ``CHUNK_STEPS`` steps, so RQ's time-out signal is acted on).
"""

from __future__ import annotations

import json
import logging
import math
import time
from datetime import UTC
from types import TracebackType
from typing import TYPE_CHECKING, Any

from redis.exceptions import ConnectionError as RedisConnectionError
from redis.exceptions import TimeoutError as RedisTimeoutError
from rq import get_current_job
from rq.job import Job
from rq.timeouts import JobTimeoutException

from service.config import get_settings
from service.deployment import DeploymentBlobs
from service.logging_json import job_event
from service.metrics import JobMetrics, MeteredBlobStore
from service.storage import FailureKind, Storage
from service.storage.blobs import BlobUnavailable, retry

if TYPE_CHECKING:
    from raildyn_core.schema.scenario import Scenario

log = logging.getLogger(__name__)


class TaskRun:
    """Context of one job run: claims the record, records progress and outcome.

    Use as ``with TaskRun(kind, task_id) as run:``; ``run.request`` is the request JSON, or None when
    there is nothing to do (``run.outcome`` says why). Exceptions raised in the block fail the task
    with a reason and are not propagated.
    """

    def __init__(self, kind: str, task_id: str, store: Storage | None = None) -> None:
        self.kind, self.task_id = kind, task_id
        self.settings = get_settings()
        job = get_current_job()
        if job is None:
            raise RuntimeError("TaskRun runs inside an RQ job")
        self.job: Job = job
        # the counters every API process serves at /metrics (service.metrics), kept in Redis
        self.metrics = JobMetrics(self.job.connection, self.settings.key_prefix)
        self.blob_bytes = 0
        # a chunk passes its store (group-committed writes, counted where they are staged)
        self.store = store or Storage(self.job.connection, self.settings.key_prefix, MeteredBlobStore(
            DeploymentBlobs(self.job.connection, self.settings.key_prefix, self.settings.blob_url), self._wrote))
        self.request: str | None = None
        self.outcome = "started"
        self._last_progress = 0.0
        self._t0 = time.monotonic()

    def _wrote(self, n: int) -> None:
        self.blob_bytes += n

    def __enter__(self) -> TaskRun:
        self.outcome, self.request = self.store.claim(self.kind, self.task_id, self.job.id)
        if self.request is not None:
            self._t0 = time.monotonic()
            self.metrics.started(self.kind)
            job_event(log, "job_started", self.kind, self.task_id, self.job.id, queue=self.job.origin)
        return self

    def _ended(self, outcome: str, **fields: Any) -> None:
        duration = time.monotonic() - self._t0
        self.metrics.ended(self.kind, outcome, duration, self.blob_bytes)
        reason = f": {fields['reason']}" if "reason" in fields else ""
        job_event(log, f"job_{outcome}", self.kind, self.task_id, self.job.id,
                  msg=f"{self.kind} {self.task_id}: {outcome} in {duration:.2f} s{reason}",
                  duration_s=round(duration, 4), blob_bytes=self.blob_bytes, **fields)

    def progress(self, fraction: float) -> None:
        """Progress callback for the core, throttled to one write per ``progress_interval_s``."""
        now = time.monotonic()
        if now - self._last_progress < self.settings.progress_interval_s:
            return
        self._last_progress = now
        self.job.meta["progress"] = float(fraction)
        self.job.save_meta()
        self.store.beat(self.kind, self.task_id, self.job.id, fraction)

    def finish(self, result_json: str, blobs: dict[str, bytes] | None = None) -> None:
        """Store the outcome; a blob store fault is retried with back-off (``RAILDYN_BLOB_RETRY_S``), each
        try in a folder of its own (a failed try removes its folder, or the orphan sweep does)."""
        stored = retry(lambda: self.store.finish(self.kind, self.task_id, self.job.id, result_json, blobs),
                       f"{self.kind} {self.task_id}: storing its results", self.retry_budget_s())
        self.outcome = "finished" if stored else "discarded"
        if stored:
            self._ended("finished")
        else:
            self.metrics.blob_bytes(self.blob_bytes)

    def retry_budget_s(self) -> float:
        """``blob_retry_s``, cut to leave 5 s of the job's time-out to store a failure in."""
        budget = self.settings.blob_retry_s
        started = self.job.started_at
        if self.job.timeout and started is not None:
            spent = time.time() - started.replace(tzinfo=started.tzinfo or UTC).timestamp()
            budget = min(budget, float(self.job.timeout) - spent - 5.0)
        return max(budget, 0.0)

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> bool:
        if exc is None or not isinstance(exc, Exception):
            return False
        if isinstance(exc, RedisConnectionError | RedisTimeoutError):
            # Redis went away under the run: not the scenario's fault, and nothing can be stored now;
            # let RQ retry the job (Retry), or the API re-enqueue it once the job is seen lost
            job_event(log, "job_retry", self.kind, self.task_id, self.job.id, logging.WARNING,
                      f"{self.kind} {self.task_id}: Redis unreachable, leaving the job to be retried: {exc}",
                      reason=str(exc), by="worker")
            self.metrics.retried(self.kind)  # lost too if Redis is still away
            return False
        reason = failure_reason(exc, self.job.timeout)
        kind, t_s = failure_kind(exc)
        self.store.fail(self.kind, self.task_id, reason, job_id=self.job.id, failure_kind=kind, failure_t_s=t_s)
        self.outcome = "failed"
        self._ended("failed", reason=reason, failure_kind=kind.value)
        if not _expected(exc):  # a fault of ours: its traceback too
            log.error("%s %s failed: %s", self.kind, self.task_id, reason, exc_info=True)
        return True


def _expected(exc: BaseException) -> bool:
    from raildyn_core.errors import SimulationError

    return isinstance(exc, SimulationError | JobTimeoutException | BlobUnavailable | StoredTrackGone)


def failure_reason(exc: BaseException, timeout_s: float | None) -> str:
    """The readable reason stored for a failed task."""
    from raildyn_core.errors import SimulationError

    if isinstance(exc, SimulationError):
        return str(exc)
    if isinstance(exc, JobTimeoutException):
        return timeout_reason(timeout_s)
    if isinstance(exc, BlobUnavailable):
        return f"the blob store could not take the run's data ({exc.reason}); retryable: submit it again"
    if isinstance(exc, StoredTrackGone):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


def failure_kind(exc: BaseException) -> tuple[FailureKind, float | None]:
    """The kind of a failure and its time in the simulated run (None when not known), stored beside the
    reason so that failures can be counted and filtered without reading it."""
    from raildyn_core.errors import SimulationError

    if isinstance(exc, SimulationError):
        try:
            kind = FailureKind(exc.status.name.lower())
        except ValueError:  # RunStatus.OK: the only status that is no kind (FailureKind is derived from the rest)
            kind = FailureKind("failed")
        t_s = exc.t_s
        # a NaN would make the status document invalid JSON
        return kind, (float(t_s) if t_s is not None and math.isfinite(t_s) else None)
    if isinstance(exc, JobTimeoutException):
        return FailureKind("timeout"), None
    if isinstance(exc, BlobUnavailable):
        return FailureKind("storage"), None
    if isinstance(exc, StoredTrackGone):
        return FailureKind("failed"), None
    return FailureKind("internal"), None


def timeout_reason(timeout_s: float | None) -> str:
    return f"exceeded the job time-out of {timeout_s} s"


def run_scenario(scenario_id: str) -> dict:
    """Simulate one stored scenario; store its result and time series."""
    with TaskRun("scenario", scenario_id) as run:
        if run.request is not None:
            from raildyn_core.schema.scenario import Scenario
            from raildyn_core.simulation.simulate import simulate

            scenario = Scenario.model_validate_json(run.request)
            sim = simulate(with_stored_track(run.store, scenario), progress=run.progress)
            sim.result.track = scenario.track  # a stored track's result echoes its reference, not the samples
            run.finish(sim.result.model_dump_json(),
                       {name: ts.to_npz_bytes() for name, ts in sim.timeseries.items()})
    return {"scenario_id": scenario_id, "outcome": run.outcome}


class StoredTrackGone(LookupError):
    """The stored track a queued scenario refers to is gone (deleted, or lost with Redis' data)."""


def with_stored_track(store: Storage, scenario: Scenario) -> Scenario:
    """The scenario with its stored track's samples put in (``service.storage.tracks``); itself otherwise."""
    from raildyn_core.schema.scenario import MeasuredTrack, Scenario

    t = scenario.track
    if not isinstance(t, MeasuredTrack) or t.track_id is None:
        return scenario
    from service.storage.tracks import stored_track

    samples = stored_track(store, t.track_id)
    if samples is None:
        raise StoredTrackGone(f"the stored track {t.track_id} this scenario refers to is gone: upload the "
                              "recording again (POST /tracks) and resubmit, or give the samples inline")
    return Scenario.model_validate(scenario.model_dump(mode="json") | {"track": samples})


def run_domain(analysis_id: str) -> dict:
    """Compute one stored applicability-domain request; store its rows."""
    with TaskRun("domain", analysis_id) as run:
        if run.request is not None:
            from raildyn_core.analysis import domain

            run.finish(json.dumps(domain(json.loads(run.request), progress=run.progress)))
    return {"analysis_id": analysis_id, "outcome": run.outcome}
