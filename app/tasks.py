"""Job life cycle shared by the API and the workers: enqueue on RQ, reconcile records with their jobs.

RQ runs the jobs; the records in ``service.storage`` are the truth about a task. Three things can separate
them, and ``TaskQueue.reconcile`` repairs each so an accepted task always ends finished or failed:

- the RQ job is gone (Redis lost it, or the API stopped between storing and enqueueing): a new job is
  enqueued;
- the job is ``started`` but RQ's job heartbeat (``last_heartbeat``, written by the worker process every
  monitoring interval while its work horse runs) has been silent for ``lost_after_s`` (worker and work
  horse killed together, machine lost, worker cut off from Redis): a new job is enqueued; the old one,
  should it ever run again, finds itself superseded and does nothing;
- the job failed in RQ (its work horse died more often than ``job_retries``; RQ retries those itself):
  the record is failed with RQ's reason.

A task whose jobs were lost ``max_attempts`` times is failed with the last reason.
"""

from __future__ import annotations

import logging
import time
from collections import defaultdict
from typing import TYPE_CHECKING

from rq import Queue, Retry
from rq.command import send_stop_job_command
from rq.exceptions import InvalidJobOperation, NoSuchJobError
from rq.job import Job, JobStatus
from rq.serializers import JSONSerializer
from rq.utils import utcparse

from app import chunking
from app.quota import Quota, current_owner
from service.config import Settings
from service.logging_json import job_event
from service.metrics import JobMetrics
from service.queue import CHUNK_FUNCTION, JOB_FUNCTIONS, make_queue
from service.storage import NewTask, Record, Storage, job_id_for

if TYPE_CHECKING:
    from raildyn_core.analysis import DomainRequest
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import WorkEstimate

log = logging.getLogger(__name__)


def scenario_timeout_s(scenario: Scenario, settings: Settings) -> int:
    """Job timeout of one scenario, s: a multiple of the core's wall-time estimate plus a margin, never above
    ``max_job_timeout_s`` (admission refuses a scenario whose estimate asks for more)."""
    from app.admission import timeout_s
    from raildyn_core.simulation.simulate import estimate_wall_time_s

    return min(timeout_s(estimate_wall_time_s(scenario), settings), settings.max_job_timeout_s)


def domain_timeout_s(request: DomainRequest, settings: Settings) -> int:
    """Job timeout of an applicability-domain analysis, s (``domain_plan``)."""
    return domain_plan(request, settings)[0]


def domain_plan(request: DomainRequest, settings: Settings) -> tuple[int, int]:
    """Job timeout of an applicability-domain analysis, s, from the core's estimate like a scenario's,
    and the integration steps its runs plan together (counted against the key's cap, ``app.quota``).

    Refuses (422) what a scenario's admission refuses in one of its runs (``app.admission``): a vehicle
    with no meaningful linear model, a run of more than ``max_work_steps`` integration steps; and the
    analysis as a whole beyond ``max_planned_steps`` (rows x runs x steps) or a time-out beyond
    ``max_job_timeout_s``. A domain stores rows, no time series.
    """
    from pydantic import ValidationError

    from app.admission import check_planned, check_timeout
    from app.problems import field_errors
    from raildyn_core.analysis.domain import estimate_wall_time_s, planned_work
    from service.problems import FieldError, ProblemError, unprocessable

    try:
        work = planned_work(request, strict=True)
    except ValidationError as e:  # a run the rows would make is not a valid scenario (too short a run)
        errors = [FieldError(field=f.field if f.field in type(request).model_fields else "duration_s",
                             message=f"a run of this analysis: {f.message}", type=f.type)
                  for f in field_errors([dict(x) for x in e.errors()])]
        raise ProblemError(422, "; ".join(f"{f.field}: {f.message}" for f in errors), errors) from None
    except (ValueError, ArithmeticError) as e:  # each parameter in range, the vehicle as a whole is not
        raise unprocessable("vehicle", f"the vehicle has no meaningful linear model: {e}") from None
    worst = max((w.total_steps for w, _ in work), default=0)
    if worst > settings.max_work_steps:
        field = "vehicle" if request.vehicle else "duration_s"  # what sets the step, or the number of steps
        raise unprocessable(field, f"a run of this analysis takes {worst} integration steps, above the limit of "
                                   f"{settings.max_work_steps} steps per run: shorten the runs (duration_s), raise the "
                                   "lowest speed or check the vehicle's parameters", "work_budget")
    runs = sum(n for _, n in work)
    steps = sum(n * w.total_steps for w, n in work)
    # the planned work's field: what the caller turns down first (runs per row, else their length)
    field = "max_runs" if request.max_runs > type(request).model_fields["max_runs"].default else "duration_s"
    check_planned(field, f"{runs} runs at most, over the rows", steps, 0, settings)  # it keeps rows, not series
    return check_timeout(field, estimate_wall_time_s(request, work), settings), steps


def scenario_task(scenario: Scenario, queue: str, settings: Settings) -> NewTask:
    """The task of one validated scenario; its id is the scenario's fingerprint. Refuses (422) what cannot
    run within the service's limits (``app.admission``)."""
    return scenario_task_and_work(scenario, queue, settings)[0]


def scenario_task_and_work(scenario: Scenario, queue: str, settings: Settings) -> tuple[NewTask, WorkEstimate]:
    """``scenario_task`` and the scenario's work estimate (a batch sums them)."""
    from app.admission import check_scenario, timeout_s

    work = check_scenario(scenario, settings)
    estimate = work.wall_time_s()
    task = NewTask(kind="scenario", id=scenario.fingerprint(), request=scenario.canonical_json(), queue=queue,
                   timeout_s=min(timeout_s(estimate, settings), settings.max_job_timeout_s),
                   planned_steps=work.total_steps, estimate_s=estimate)
    return task, work


def batch_scenario_tasks(scenarios: list[Scenario], queue: str, settings: Settings,
                         listed: bool = True, source: str = "scenarios") -> list[NewTask]:
    """``scenario_task`` of each scenario of a batch; a refusal names the scenario: ``scenarios.3.step_s``
    for a listed batch, the scenario's index in the expansion for a sweep or ensemble. The batch as a whole
    is refused (422 on ``source``) beyond ``max_planned_steps`` or ``max_batch_stored_samples``, its distinct
    scenarios counted once."""
    from app.admission import check_planned, stored_samples
    from service.problems import FieldError, ProblemError

    out = []
    steps = samples = 0
    seen: set[str] = set()
    for i, sc in enumerate(scenarios):
        try:
            task, work = scenario_task_and_work(sc, queue, settings)
        except ProblemError as e:
            if not e.errors:
                raise
            where = f"scenarios.{i}." if listed else ""
            errors = [FieldError(field=where + f.field, message=(f.message if listed else
                                 f"expanded scenario {i} (speed {sc.speed_kmh:g} km/h): {f.message}"), type=f.type)
                      for f in e.errors]
            raise ProblemError(e.status, "; ".join(f"{f.field}: {f.message}" for f in errors), errors) from None
        out.append(task)
        if task.id not in seen:
            seen.add(task.id)
            steps += work.total_steps
            samples += stored_samples(work)
    check_planned(source, f"{len(seen)} distinct scenarios", steps, samples, settings)
    return out


class TaskQueue:
    """Creates task records with their RQ jobs and keeps the two consistent."""

    def __init__(self, store: Storage, settings: Settings) -> None:
        self.store = store
        self.settings = settings
        self.redis = store.redis
        self.quota = Quota(self.redis, settings.key_prefix, settings.max_queued_per_key,
                           settings.queue_full_retry_after_s, settings.max_queued_steps_per_key)

    def submit(self, tasks: list[NewTask], chunked: bool = False) -> list[bool]:
        """Store each task (if new) and enqueue its first job; True where the task is new, or was stored
        failed (or finished with its data gone) and is queued again under a new job.

        With an owner (the request's API key, ``app.quota.current_owner``), the owner's cap is checked and
        its reservations taken and the tasks claimed for it in one atomic step first (``Quota.reserve``:
        429 taking nothing when over the cap), so the record is never without its owner. The record is
        written before its job, so a crash in between leaves a record without a job, which ``reconcile``
        re-enqueues; never a job without a record. ``chunked`` (a batch): new scenarios run in chunks
        (``app.chunking``).
        """
        owner = current_owner.get()  # None: no cap, no owner (workers, scripts)
        if chunked:
            tasks = chunking.assign(tasks, self.settings)
        steps = {f"{t.kind}:{t.id}": t.planned_steps for t in tasks}
        members = list(steps)
        reserved = self.quota.reserve(owner, members, steps) if owner is not None else []
        try:
            created = self.store.create(tasks)
        except BaseException:
            if owner is not None:
                self.quota.release(owner, reserved)
            raise
        chunks = chunking.chunk_jobs(tasks, created)  # before the reruns below: they get jobs of their own
        jobs = [(t.kind, t.id, t.job_id or job_id_for(t.kind, t.id, 1), t.queue, t.timeout_s)
                for t, new in zip(tasks, created, strict=True) if new and not t.job_id]
        # a stored failure (or a finished run whose data is gone) runs again: deduplication never pins it
        stored = list(dict.fromkeys((t.kind, t.id) for t, new in zip(tasks, created, strict=True) if not new))
        rerun = self.store.rerun(stored)
        if rerun:  # its job is not enqueued yet: the record runs this request (a stored track's own reference)
            pipe = self.redis.pipeline(transaction=False)
            for t in {(t.kind, t.id): t for t in tasks if (t.kind, t.id) in rerun}.values():
                pipe.hset(self.store.key(t.kind, t.id), "request", t.request)
            pipe.execute()
        for i, t in enumerate(tasks):
            if (t.kind, t.id) in rerun and not created[i]:
                jobs.append((t.kind, t.id, rerun.pop((t.kind, t.id)), t.queue, t.timeout_s))
                created[i] = True
        if reserved:  # reserved for a record that existed and has ended meanwhile (a failed one): give back
            self._release_ended(owner, reserved, {f"{t.kind}:{t.id}" for t, new in zip(tasks, created, strict=True)
                                                   if new})
        self._enqueue(jobs, chunks)
        return created

    def _release_ended(self, owner: str | None, reserved: list[str], created: set[str]) -> None:
        old = [m for m in reserved if m not in created]
        if owner is None or not old:
            return
        pipe = self.redis.pipeline(transaction=False)
        for m in old:
            kind, _, task_id = m.partition(":")
            pipe.hget(self.store.key(kind, task_id), "status")
        ended = [m for m, st in zip(old, pipe.execute(), strict=True) if st in (b"finished", b"failed")]
        if ended:
            self.quota.release(owner, ended)

    def _enqueue(self, jobs: list[tuple[str, str, str, str, int]],
                 chunks: dict[str, tuple[str, int, list[str]]] | None = None) -> None:
        """Enqueue (kind, task id, job id, queue, timeout) and the chunks (job id -> queue, timeout, scenario
        ids) in one round trip."""
        if not jobs and not chunks:
            return
        by_queue: dict[str, list] = defaultdict(list)
        retry = Retry(max=self.settings.job_retries) if self.settings.job_retries else None
        for kind, task_id, job_id, queue, timeout_s in jobs:
            by_queue[queue].append(Queue.prepare_data(
                JOB_FUNCTIONS[kind], args=[task_id], job_id=job_id, timeout=timeout_s, retry=retry,
                description=f"{kind} {task_id}"))
        for job_id, (queue, timeout_s, ids) in (chunks or {}).items():
            by_queue[queue].append(Queue.prepare_data(
                CHUNK_FUNCTION, args=[ids], job_id=job_id, timeout=timeout_s, retry=retry,
                description=f"chunk of {len(ids)} scenarios"))
        with self.redis.pipeline() as pipe:
            for name, datas in by_queue.items():
                make_queue(self.redis, name).enqueue_many(datas, pipeline=pipe)
            pipe.execute()

    # ------------------------------------------------------------ reconciliation

    def load(self, kind: str, task_id: str) -> Record | None:
        """A record, reconciled with its job first when unfinished (what every status read uses); None
        also when the request's owner (``app.quota.current_owner``) does not own it, so another key's
        object answers 404 like one that does not exist."""
        if not self.store.owns(current_owner.get(), kind, task_id):
            return None
        rec = self.store.get(kind, task_id)
        return self.reconcile([rec])[0] if rec is not None and not rec.terminal else rec

    def reconcile(self, records: list[Record | None]) -> list[Record | None]:
        """Repair the unfinished records among ``records``; return them re-read where changed."""
        live = [r for r in records if r is not None and not r.terminal]
        if not live:
            return records
        pipe = self.redis.pipeline(transaction=False)
        for r in live:
            pipe.hmget(Job.key_for(r.job_id), "status", "started_at", "last_heartbeat")
        now = time.time()
        changed = set()
        for rec, (job_status, job_started, job_beat) in zip(live, pipe.execute(), strict=True):
            if self._recover(rec, job_status, job_beat or job_started, now):
                changed.add(rec.member)
        if not changed:
            return records
        return [self.store.get(r.kind, r.id) if r is not None and r.member in changed else r for r in records]

    def sweep(self) -> int:
        """Reconcile every unfinished record; returns how many needed repair. Safe to run anywhere, any
        number of times at once (each repair is claimed atomically)."""
        pending = self.store.pending()
        by_kind: dict[str, list[str]] = defaultdict(list)
        for kind, task_id in pending:
            by_kind[kind].append(task_id)
        stale, repaired = [], 0
        for kind, ids in by_kind.items():
            records = self.store.get_many(kind, ids, light=True)  # reconciling needs no requests
            stale += [f"{kind}:{i}" for i, r in zip(ids, records, strict=True) if r is None or r.terminal]
            after = self.reconcile(records)
            repaired += sum(a is not b for a, b in zip(records, after, strict=True))
        self.store.forget_pending(stale)
        if repaired:
            log.warning("sweep repaired %d lost task(s)", repaired)
        return repaired

    def _recover(self, rec: Record, job_status: bytes | None, job_beat: bytes | None, now: float) -> bool:
        """Act on one unfinished record given its job's RQ status; True if the record changed."""
        if now - rec.enqueued_at < self.settings.enqueue_grace_s:
            return False
        status = job_status.decode() if job_status else None
        if status in (JobStatus.FAILED, JobStatus.STOPPED, JobStatus.CANCELED):
            reason = f"the job {status}: {self._failure_reason(rec.job_id)}"
            if status == JobStatus.FAILED and rec.started_at and now - rec.started_at >= rec.timeout_s:
                # RQ's worker killed a work horse that overran its time-out (it never does so earlier)
                reason = f"exceeded the job time-out of {rec.timeout_s} s"
            return self.store.fail(rec.kind, rec.id, reason, job_id=rec.job_id)
        if status is None:
            lost = "its job disappeared from Redis"
        elif status == JobStatus.FINISHED:
            lost = "its job ended without storing a result"
        elif status == JobStatus.STARTED:
            # RQ's own job heartbeat (written by the worker process while the work horse runs)
            beat = utcparse(job_beat.decode()).timestamp() if job_beat else 0.0
            silent_s = now - max(rec.heartbeat_at or 0.0, beat, rec.enqueued_at)
            if silent_s <= self.settings.lost_after_s:
                return False
            lost = f"its worker gave no sign of life for {silent_s:.0f} s"
        else:  # queued, deferred, scheduled: waiting for a worker
            return False
        if rec.attempts - rec.attempts_before_rerun >= self.settings.max_attempts:
            return self.store.fail(rec.kind, rec.id, f"lost {rec.attempts - rec.attempts_before_rerun} times; "
                                   f"last: {lost}", job_id=rec.job_id)
        new_job = self.store.replace_job(rec, lost)
        if new_job is None:
            return False
        job_event(log, "job_retry", rec.kind, rec.id, new_job, logging.WARNING,
                  f"{rec.kind} {rec.id}: {lost}; enqueued job {new_job}", reason=lost, replaces=rec.job_id, by="api")
        JobMetrics(self.redis, self.settings.key_prefix).retried(rec.kind)
        self._enqueue([(rec.kind, rec.id, new_job, rec.queue, rec.timeout_s)])
        return True

    def _failure_reason(self, job_id: str) -> str:
        try:
            res = Job.fetch(job_id, connection=self.redis, serializer=JSONSerializer).latest_result()
        except NoSuchJobError:
            return "no details left"
        text = (getattr(res, "exc_string", None) or "").strip()
        return text.splitlines()[-1] if text else "no details left"

    # ------------------------------------------------------------ removal

    def delete(self, kind: str, task_id: str) -> bool:
        """Take the request owner's claim on a task away; remove the task with its data and stop its job
        once no owner is left (at once without an owner, or for a task from before owners). False if
        there was nothing the caller owns."""
        owner = current_owner.get()
        left = -1 if owner is None else self.store.disown(owner, kind, task_id)
        if left == 0:  # another owner's only: 404, as if it did not exist
            return False
        if left == 1:  # the caller's claim is gone; the other owners keep the run and its result
            return True
        rec = self.store.get(kind, task_id)
        if rec is not None and self.store.delete(kind, task_id):
            self.cancel(rec)
        if left == 2:
            self.store.bury(kind, task_id)
        elif owner is None:
            self.redis.delete(self.store.owners_key(kind, task_id))
        return rec is not None or left == 2

    def cancel(self, rec: Record) -> None:
        """Stop or drop the record's current job (its writes are refused once the record is gone); a
        chunk's job is left to its other scenarios: it skips this one, or its finish is refused."""
        if rec.job_id.startswith(chunking.CHUNK_PREFIX):
            return
        try:
            job = Job.fetch(rec.job_id, connection=self.redis, serializer=JSONSerializer)
            if job.get_status() == JobStatus.STARTED:
                send_stop_job_command(self.redis, job.id, serializer=JSONSerializer)
            else:
                job.delete()
        except (NoSuchJobError, InvalidJobOperation):
            pass
