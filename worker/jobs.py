"""RQ job functions. Each takes a task id (plain data), reads its request from the task record, runs the
core and stores the outcome in the service's own keys (``app.storage``); the return value is only a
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

from redis.exceptions import ConnectionError as RedisConnectionError
from redis.exceptions import TimeoutError as RedisTimeoutError
from rq import get_current_job
from rq.job import Job
from rq.timeouts import JobTimeoutException

from app.core.config import get_settings
from app.storage import FailureKind, Storage
from app.storage.blobs import BlobUnavailable, retry

log = logging.getLogger(__name__)


class TaskRun:
    """Context of one job run: claims the record, records progress and outcome.

    Use as ``with TaskRun(kind, task_id) as run:``; ``run.request`` is the request JSON, or None when
    there is nothing to do (``run.outcome`` says why). Exceptions raised in the block fail the task
    with a reason and are not propagated.
    """

    def __init__(self, kind: str, task_id: str) -> None:
        self.kind, self.task_id = kind, task_id
        self.settings = get_settings()
        job = get_current_job()
        if job is None:
            raise RuntimeError("TaskRun runs inside an RQ job")
        self.job: Job = job
        self.store = Storage(self.job.connection, self.settings.key_prefix)
        self.request: str | None = None
        self.outcome = "started"
        self._last_progress = 0.0

    def __enter__(self) -> TaskRun:
        self.outcome, self.request = self.store.claim(self.kind, self.task_id, self.job.id)
        return self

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
            log.warning("%s %s: Redis unreachable, leaving the job to be retried: %s", self.kind, self.task_id, exc)
            return False
        reason = failure_reason(exc, self.job.timeout)
        kind, t_s = failure_kind(exc)
        self.store.fail(self.kind, self.task_id, reason, job_id=self.job.id, failure_kind=kind, failure_t_s=t_s)
        self.outcome = "failed"
        log.log(logging.INFO if _expected(exc) else logging.ERROR, "%s %s failed: %s", self.kind,
                self.task_id, reason, exc_info=not _expected(exc))
        return True


def _expected(exc: BaseException) -> bool:
    from raildyn_core.errors import SimulationError

    return isinstance(exc, SimulationError | JobTimeoutException | BlobUnavailable)


def failure_reason(exc: BaseException, timeout_s: float | None) -> str:
    """The readable reason stored for a failed task."""
    from raildyn_core.errors import SimulationError

    if isinstance(exc, SimulationError):
        return str(exc)
    if isinstance(exc, JobTimeoutException):
        return timeout_reason(timeout_s)
    if isinstance(exc, BlobUnavailable):
        return f"the blob store could not take the run's data ({exc.reason}); retryable: submit it again"
    return f"{type(exc).__name__}: {exc}"


def failure_kind(exc: BaseException) -> tuple[FailureKind, float | None]:
    """The kind of a failure and its time in the simulated run (None when not known), stored beside the
    reason so that failures can be counted and filtered without reading it."""
    from raildyn_core.errors import SimulationError

    if isinstance(exc, SimulationError):
        try:
            kind = FailureKind(exc.status.name.lower())
        except ValueError:  # OK, or a status newer than FailureKind (its test says so)
            kind = FailureKind.FAILED
        t_s = exc.t_s
        # a NaN would make the status document invalid JSON
        return kind, (float(t_s) if t_s is not None and math.isfinite(t_s) else None)
    if isinstance(exc, JobTimeoutException):
        return FailureKind.TIMEOUT, None
    if isinstance(exc, BlobUnavailable):
        return FailureKind.STORAGE, None
    return FailureKind.INTERNAL, None


def timeout_reason(timeout_s: float | None) -> str:
    return f"exceeded the job time-out of {timeout_s} s"


def run_scenario(scenario_id: str) -> dict:
    """Simulate one stored scenario; store its result and time series."""
    with TaskRun("scenario", scenario_id) as run:
        if run.request is not None:
            from raildyn_core.schema.scenario import Scenario
            from raildyn_core.simulation.simulate import simulate

            sim = simulate(Scenario.model_validate_json(run.request), progress=run.progress)
            run.finish(sim.result.model_dump_json(),
                       {name: ts.to_npz_bytes() for name, ts in sim.timeseries.items()})
    return {"scenario_id": scenario_id, "outcome": run.outcome}


def run_domain(analysis_id: str) -> dict:
    """Compute one stored applicability-domain request; store its rows."""
    with TaskRun("domain", analysis_id) as run:
        if run.request is not None:
            from raildyn_core.analysis import domain

            run.finish(json.dumps(domain(json.loads(run.request), progress=run.progress)))
    return {"analysis_id": analysis_id, "outcome": run.outcome}
