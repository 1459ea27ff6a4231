"""``run_chunk``: the RQ job of a chunk of a batch's scenarios (``app.chunking``), run one after another in
one work horse that keeps the vehicle's linear set-up and the compiled kernels between them.

Each scenario is claimed, run and stored on its own, as a single job does it (``worker.jobs.TaskRun``):
its record names the chunk's job, so a scenario that is already finished or failed (a chunk run again
after its work horse died: RQ's retry) is skipped, and one that was running is run again; none is
finished twice. A chunk whose whole worker is lost is noticed per scenario by the API's sweep, which
gives each unfinished one a job of its own.

Storage, group-committed (``service.blob_group``): a finished run's blob files are staged without a flush,
and every ``GROUP_S`` (or ``GROUP_MAX`` runs, and at the end of the chunk) the staged files are made
durable together (syncfs, renames, syncfs); only then are those runs' records marked finished, one
Redis script each, all in one round trip with the group's metrics. So a status poll sees a scenario
finished at most ``GROUP_S`` after its run ended, and never before its data is on disk.

Budget: the chunk's job time-out is computed from the sum of its scenarios' estimates. When it runs out
(RQ's JobTimeoutException), the scenario running then and those not started yet fail with that reason
and the kind ``timeout``; the runs already staged are committed and finished.
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from rq import get_current_job
from rq.job import Job
from rq.timeouts import JobTimeoutException

from service.blob_group import GroupWriter
from service.config import get_settings
from service.logging_json import job_event
from service.metrics import JobMetrics
from service.storage import FailureKind, Storage, new_blob_token
from service.storage.blobs import BlobUnavailable, retry
from service.storage.records import split_psd_of
from worker.jobs import TaskRun, failure_reason, with_stored_track

if TYPE_CHECKING:
    from raildyn_core.schema.scenario import Result

log = logging.getLogger(__name__)

GROUP_S = 0.5  # most time a finished run waits for its group's commit, s
GROUP_MAX = 64  # most runs in one group
CLAIM_AHEAD = 4  # scenarios claimed in one round trip while runs are short
CLAIM_AHEAD_BELOW_S = 0.1  # a run this short (from one claim to the next) is short, s


class _Run(TaskRun):
    """A scenario of the chunk; a job time-out is the chunk's business (``run_chunk``), not this run's.

    Its Redis writes are the chunk's: the start is counted at the group's commit, in the round trip that
    finishes the group, and progress is written at most once per ``progress_interval_s`` for the whole
    chunk, not once per scenario (a 20 s sweep scenario runs in 30 ms; each round trip on a loaded machine
    costs milliseconds of waiting for Redis and then for a core)."""

    def __init__(self, kind: str, task_id: str, group: _Group, claimed: tuple[str, str | None]) -> None:
        super().__init__(kind, task_id, group.store)
        self.group, self.claimed = group, claimed

    def __enter__(self) -> _Run:
        self.outcome, self.request = self.claimed  # claimed by run_chunk (_Claims)
        if self.request is not None:
            self._t0 = time.monotonic()
            self.group.started += 1
            job_event(log, "job_started", self.kind, self.task_id, self.job.id, queue=self.job.origin)
        return self

    def progress(self, fraction: float) -> None:
        now = time.monotonic()
        if now - self.group.last_progress < self.settings.progress_interval_s:
            return
        self.group.last_progress = now
        self._last_progress = 0.0  # TaskRun's own throttle: this one decides
        super().progress(fraction)

    def __exit__(self, exc_type, exc, tb) -> bool:
        if isinstance(exc, JobTimeoutException):
            return False
        return super().__exit__(exc_type, exc, tb)


@dataclass
class _Part:
    """One group's share of the chunk: its staged files and finished runs, and the counters since the last."""

    writer: GroupWriter
    runs: list[tuple[str, str, str]] = field(default_factory=list)  # (scenario id, result JSON, blob token)
    started: int = 0  # runs claimed: counted at the commit
    blob_bytes: int = 0  # bytes staged: counted at the commit


class _Group:
    """Runs finished and staged, waiting for their commit.

    ``commit_behind`` hands the group to a thread of the work horse, which makes its files durable and then
    finishes its records while the next scenarios run: the flushes (``syncfs`` of a file system other
    sessions write to as well) and the round trip no longer hold the run loop. One such commit at a time:
    the next waits for it, so records are still finished in order. ``commit`` commits in this thread
    (the chunk's end, its time-out); a commit cut short by the time-out is resumed by the next call."""

    def __init__(self, store: Storage, job: Job, budget_s: float) -> None:
        self.store, self.job, self.budget_s = store, job, budget_s
        self.metrics = JobMetrics(job.connection, store.prefix)  # /metrics' counters (service.metrics)
        self.part = _Part(GroupWriter(store.blobs))
        self.since = 0.0
        self.last_progress = float("-inf")  # the chunk's last progress write (_Run.progress)
        self._pool: ThreadPoolExecutor | None = None
        self._behind: Future[dict[str, str]] | None = None  # the commit under way in the thread
        self._resume: _Part | None = None  # a commit in this thread cut short

    @property
    def started(self) -> int:
        return self.part.started

    @started.setter
    def started(self, n: int) -> None:
        self.part.started = n

    def add(self, sid: str, result: Result, blobs: dict[str, bytes]) -> None:
        result_json, psd_json = split_psd_of(result)
        result_json, files = self.store.run_files("scenario", result_json, blobs, psd_json)
        token = new_blob_token() if files else ""
        part = self.part

        def stage() -> None:
            for name, data in files.items():
                part.writer.stage(f"scenario/{sid}/{token}/{name}", data)
                part.blob_bytes += len(data)

        retry(stage, f"scenario {sid}: staging its results", self.budget_s)
        if not part.runs:
            self.since = time.monotonic()
        part.runs.append((sid, result_json, token))

    def due(self) -> bool:
        runs = self.part.runs
        return bool(runs) and (len(runs) >= GROUP_MAX or time.monotonic() - self.since >= GROUP_S)

    def _take(self) -> _Part:
        part, self.part = self.part, _Part(self.part.writer.sibling())
        return part

    def wait(self) -> dict[str, str]:
        """The outcomes of the commit under way in the thread, once it has ended (its error raised here)."""
        if self._behind is None:
            return {}
        out = self._behind.result()  # cut short by the time-out: kept, and waited for again
        self._behind = None
        return out

    def commit_behind(self) -> dict[str, str]:
        """Start committing the group in the thread; the outcomes of the previous such commit."""
        out = self.wait()
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="chunk-commit")
        self._behind = self._pool.submit(self._commit, self._take())
        return out

    def commit(self) -> dict[str, str]:
        """Commit everything staged, in this thread, after the commit under way."""
        out = self.wait()
        if self._resume is None:
            self._resume = self._take()
        out.update(self._commit(self._resume))
        self._resume = None
        return out

    def close(self, abort: bool = False) -> None:
        """End the thread (after its commit); ``abort``: remove what is staged and not committed."""
        if abort:
            try:
                self.wait()
            except Exception:  # noqa: BLE001  (the chunk is failing already: its own error is the one raised)
                log.warning("chunk %s: a group commit failed while the chunk failed", self.job.id, exc_info=True)
            self.part.writer.abort()
            if self._resume is not None:
                self._resume.writer.abort()
        if self._pool is not None:
            self._pool.shutdown(wait=True)

    def _count(self, part: _Part, pipe) -> None:
        """The part's counters into ``pipe``, and zeroed (a commit sent again may lose them, never count them
        twice)."""
        self.metrics.fill_counts(pipe, "scenario", part.started, part.blob_bytes)
        part.started = part.blob_bytes = 0

    def _commit(self, part: _Part) -> dict[str, str]:
        """Data durable first, then the records finished; the outcome of each run committed."""
        if not part.runs:
            started, blob_bytes, part.started, part.blob_bytes = part.started, part.blob_bytes, 0, 0
            self.metrics.counts("scenario", started, blob_bytes)
            return {}
        out = {}
        try:
            retry(part.writer.commit, f"a group of {len(part.runs)} runs: committing their results", self.budget_s)
        except BlobUnavailable as e:  # the store stayed unwritable: these runs fail as storage (retryable)
            part.writer.abort()
            for sid, _, _ in part.runs:
                self.store.fail("scenario", sid, failure_reason(e, self.job.timeout), job_id=self.job.id,
                                failure_kind=FailureKind("storage"))
                out[sid] = "failed"
            part.runs.clear()
            self.metrics.counts("scenario", part.started, part.blob_bytes)
            return out
        # every record of the group finished in one round trip, the counters with them; a commit cut short
        # (the time-out) before the reply is resumed by sending it again, which finishes the same runs again
        oks = self.store.mark_finished_many("scenario", self.job.id, part.runs, also=lambda p: self._count(part, p))
        for (sid, _, token), ok in zip(part.runs, oks, strict=True):
            if not ok and token:  # deleted or superseded meanwhile: leave no orphan
                self.store.blobs.delete(f"scenario/{sid}/{token}")
            out[sid] = "finished" if ok else "discarded"
        part.runs.clear()
        return out


class _Claims:
    """The chunk's claims, made ahead in one round trip for ``CLAIM_AHEAD`` scenarios while the runs are short
    (under ``CLAIM_AHEAD_BELOW_S``: then a scenario shows started at most a few tenths of a second before it
    runs), one at a time otherwise, as a single job claims its own."""

    def __init__(self, store: Storage, job_id: str, ids: list[str]) -> None:
        self.store, self.job_id, self.ids = store, job_id, ids
        self.ahead: dict[str, tuple[str, str | None]] = {}
        self.short = False  # whether the last run was short
        self._t = 0.0

    def take(self, i: int) -> tuple[str, str | None]:
        now = time.monotonic()
        self.short, self._t = now - self._t < CLAIM_AHEAD_BELOW_S, now
        sid = self.ids[i]
        if sid not in self.ahead:
            batch = self.ids[i:i + (CLAIM_AHEAD if self.short else 1)]
            self.ahead.update(zip(batch, self.store.claim_many("scenario", batch, self.job_id), strict=True))
        return self.ahead.pop(sid)


def _budget_reason(job: Job, n: int, started: bool) -> str:
    what = "ran out while it ran" if started else "ran out before it started"
    return (f"exceeded the job time-out of {job.timeout} s of its chunk of {n} scenarios (the sum of their "
            f"estimates): the budget {what}")


def run_chunk(scenario_ids: list[str]) -> dict:
    """Run the chunk's scenarios in order; store each (group-committed) as it finishes."""
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import simulate

    job = get_current_job()
    if job is None:
        raise RuntimeError("run_chunk runs inside an RQ job")
    settings = get_settings()
    store = Storage(job.connection, settings.key_prefix)
    group = _Group(store, job, settings.blob_retry_s)
    outcomes: dict[str, str] = {}
    claims = _Claims(store, job.id, scenario_ids)
    current = -1
    try:
        for i, sid in enumerate(scenario_ids):
            current = i
            with _Run("scenario", sid, group, claims.take(i)) as run:
                if run.request is not None:
                    scenario = Scenario.model_validate_json(run.request)
                    sim = simulate(with_stored_track(store, scenario), progress=run.progress)
                    sim.result.track = scenario.track  # a stored track's result echoes its reference
                    group.add(sid, sim.result, {name: ts.to_npz_bytes() for name, ts in sim.timeseries.items()})
                    run.outcome = "staged"
            outcomes[sid] = run.outcome
            if group.due():
                outcomes.update(group.commit_behind())
        outcomes.update(group.commit())
    except JobTimeoutException:
        outcomes.update(group.commit())  # what ran is kept
        for i, sid in enumerate(scenario_ids[current:], start=current):
            if outcomes.get(sid) in (None, "started"):
                store.fail("scenario", sid, _budget_reason(job, len(scenario_ids), i == current), job_id=job.id,
                           failure_kind=FailureKind("timeout"))
                outcomes[sid] = "failed"
        log.info("chunk %s: out of its budget of %s s after %d of %d scenarios", job.id, job.timeout,
                 current, len(scenario_ids))
    except BaseException:
        group.close(abort=True)
        raise
    group.close()
    counts: dict[str, int] = {}
    for o in outcomes.values():
        counts[o] = counts.get(o, 0) + 1
    return {"scenarios": len(scenario_ids), "outcomes": counts}
