"""A batch's new scenarios as chunks: RQ jobs of several scenarios each (``worker.chunks.run_chunk``).

One job per 2-second scenario cost a fork, RQ's bookkeeping and a job record each, several times the run.
``assign`` groups a batch's scenarios, in submission order, into chunks of about ``chunk_target_s`` of
estimated run time (their estimates without the fixed allowance every single job gets; at most
``chunk_max_scenarios``, and at least ``MIN_CHUNKS`` chunks a batch) and points each scenario's record
at its chunk's job: the record says which job may write it, as for a single job, so claims, heartbeats,
finishing and the lost-job sweep work per scenario unchanged. A chunk's time-out is the job time-out
of the sum of its scenarios' estimates.

Only scenarios created by this submission are put in a chunk's job (``chunk_jobs``): one already stored
keeps its record and job, a stored failure that runs again gets a job of its own (``Storage.rerun``).
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from dataclasses import replace

from service.config import Settings
from service.storage import NewTask

CHUNK_PREFIX = "chunk-"
#: A batch is cut into at least this many chunks (when it has as many scenarios), so that the workers
#: share a small batch too: one chunk per worker would leave all but one idle at its end.
MIN_CHUNKS = 16


def _timeout_s(estimate_s: float, settings: Settings) -> int:
    from app.admission import timeout_s

    return min(timeout_s(estimate_s, settings), settings.max_job_timeout_s)


def assign(tasks: Sequence[NewTask], settings: Settings) -> list[NewTask]:
    """The batch's tasks with their chunk's job id and time-out (tasks of other kinds stay as they are)."""
    from raildyn_core.simulation.simulate import WorkEstimate

    out = list(tasks)
    if settings.chunk_target_s <= 0:
        return out
    allowance_s = WorkEstimate(samples=0, steps={}).wall_time_s()  # what every single job's estimate adds
    total_s = sum(max(t.estimate_s - allowance_s, 0.0) for t in out if t.kind == "scenario")
    target_s = min(settings.chunk_target_s, total_s / MIN_CHUNKS)  # every worker of a small batch gets some
    members: list[int] = []
    run_s = 0.0

    def close() -> None:
        if not members:
            return
        job_id = f"{CHUNK_PREFIX}{uuid.uuid4().hex}"
        timeout = _timeout_s(sum(out[i].estimate_s for i in members), settings)
        for i in members:
            out[i] = replace(out[i], job_id=job_id, timeout_s=timeout)
        members.clear()

    seen: set[str] = set()
    for i, t in enumerate(out):
        if t.kind != "scenario" or t.id in seen:  # a repeated scenario is one record: its first place
            continue
        seen.add(t.id)
        own = max(t.estimate_s - allowance_s, 0.0)
        if members and (run_s + own > target_s or len(members) >= settings.chunk_max_scenarios):
            close()
            run_s = 0.0
        members.append(i)
        run_s += own
    close()
    return out


def chunk_jobs(tasks: Sequence[NewTask], created: Sequence[bool]) -> dict[str, tuple[str, int, list[str]]]:
    """job id -> (queue, time-out, scenario ids) of the chunks holding scenarios this submission created."""
    jobs: dict[str, tuple[str, int, list[str]]] = {}
    done: set[str] = set()
    for t, new in zip(tasks, created, strict=True):
        if new and t.job_id.startswith(CHUNK_PREFIX) and t.id not in done:
            done.add(t.id)
            jobs.setdefault(t.job_id, (t.queue, t.timeout_s, []))[2].append(t.id)
    return jobs
