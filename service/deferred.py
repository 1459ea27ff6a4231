"""The synchronous analyses on a cache miss, the part both sides share (issue 22, item 5; docs/service.md,
"Synchronous analyses"): the cache and claim keys, the enqueueing of a fill and the job's work (``fill``).
The API's side, waiting for the answer, is ``app.deferred``.

A miss claims the fill (``SET NX`` of a pending key, so identical concurrent requests share one job),
enqueues ``worker.analyses.run_analysis`` on the queue workers serve first (``RAILDYN_SYNC_QUEUE``) under a job id
made of the cache key. A refusal by the core (422) or a failure of the job is stored beside the cache for a
while and served as the route's own problem, never as an endless 503.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from typing import Any

from rq.exceptions import NoSuchJobError
from rq.job import Job
from rq.serializers import JSONSerializer

from raildyn_core.errors import SimulationError
from service.analyses import COMPUTE
from service.config import Settings
from service.problems import FieldError, ProblemError, simulation_problem
from service.queue import make_queue
from service.storage import Storage

log = logging.getLogger(__name__)

FUNCTION = "worker.analyses.run_analysis"
#: a claimed fill lasts this long, s: a job queued behind busy workers, then its run; past it (a job lost
#: with its worker) the next miss queues another
CLAIM_S = 900
JOB_TIMEOUT_S = 300  # a cold sensitivity (compiling the kernels) took 7 s wall on the loaded machine
#: a refusal (422) is deterministic: kept as long as a claim; another failure (500) briefly, to be retried
REFUSED_TTL_S = CLAIM_S
FAILED_TTL_S = 30
#: answers first cached here (PSDs, profile tables' results, figures: up to ~100 kB each, one per distinct
#: request) expire, so that Redis does not grow with every request ever made
DAY_S = 86_400


@dataclass(frozen=True)
class Deferred:
    """One analysis answered this way: its cache name (``service.analyses.COMPUTE``), the Retry-After of its
    503, s (about its run on a loaded worker), and how long its answer is kept, s (None: for good)."""

    name: str
    retry_after_s: int
    ttl_s: int | None = DAY_S


MODES = Deferred("modes", 1)
# cached for good before (small, one per vehicle): kept so
CRITICAL_SPEED = Deferred("critical-speed", 2, None)
SENSITIVITY = Deferred("sensitivity", 3, None)
TORNADO = {"png": Deferred("tornado-png", 4), "svg": Deferred("tornado-svg", 4)}
STOCHASTIC = Deferred("stochastic", 1)
CONICITY = Deferred("conicity", 1)
SPECS = {d.name: d for d in (MODES, CRITICAL_SPEED, SENSITIVITY, *TORNADO.values(), STOCHASTIC, CONICITY)}


def job_id(name: str, key: str) -> str:
    return f"analysis-{name}-{key}"


def entry_keys(store: Storage, name: str, key: str) -> tuple[str, str, str]:
    """The answer's cache key, its stored failure's and its pending claim's."""
    return (store.cache_key(name, key), f"{store.prefix}:deferred:{name}:failed:{key}",
            f"{store.prefix}:deferred:{name}:pending:{key}")


def read(store: Storage, name: str, key: str) -> dict[str, Any] | None:
    """The cached answer, None while there is none; a stored failure is raised as its problem."""
    return parse_entry(*store.redis.mget(entry_keys(store, name, key)[:2]))


def parse_entry(answer: bytes | str | None, failed: bytes | str | None) -> dict[str, Any] | None:
    if answer is not None:
        return json.loads(answer)
    if failed is not None:
        doc = json.loads(failed)
        errors = [FieldError(**e) for e in doc.get("errors") or []]
        raise ProblemError(doc["status"], doc["detail"], errors or None)
    return None


def enqueue_once(store: Storage, settings: Settings, name: str, key: str, request: str) -> bool:
    """Queue the job that fills the entry unless one is claimed already; True when this call queued it."""
    pending = entry_keys(store, name, key)[2]
    jid = job_id(name, key)
    if not store.redis.set(pending, jid, nx=True, ex=CLAIM_S):
        try:
            status = Job.fetch(jid, connection=store.redis, serializer=JSONSerializer).get_status()
        except NoSuchJobError:
            return False  # claimed a moment ago, its job not saved yet (or done and expired)
        if status is None or status.value not in ("failed", "stopped", "canceled"):
            return False
        # the job died without storing anything (work horse killed): queue it again
        store.redis.set(pending, jid, ex=CLAIM_S)
    try:
        make_queue(store.redis, settings.sync_queue).enqueue(
            FUNCTION, name, key, request, job_id=jid, job_timeout=JOB_TIMEOUT_S, result_ttl=60,
            failure_ttl=CLAIM_S, description=f"{name} {key}")
    except BaseException:
        store.redis.delete(pending)
        raise
    return True


def _store_failure(store: Storage, name: str, key: str, status: int, detail: str,
                   errors: list[FieldError] | None) -> None:
    _, failed, pending = entry_keys(store, name, key)
    doc = {"status": status, "detail": detail, "errors": [e.model_dump() for e in errors or []]}
    with store.redis.pipeline() as pipe:  # MULTI: no reader sees the claim gone without the outcome
        pipe.set(failed, json.dumps(doc), ex=REFUSED_TTL_S if status < 500 else FAILED_TTL_S)
        pipe.delete(pending)
        pipe.execute()


def fill(store: Storage, name: str, key: str, request: str) -> str:
    """The job's work: compute the answer and cache it, or store why not; the outcome, for RQ."""
    entry, failed, pending = entry_keys(store, name, key)
    if store.redis.exists(entry):  # a request raced the job that filled it: nothing to do
        store.redis.delete(pending)
        return "cached"
    try:
        found = COMPUTE[name](request, store)
    except ProblemError as e:
        _store_failure(store, name, key, e.status, e.detail, e.errors)
        return "refused"
    except SimulationError as e:
        status, detail = simulation_problem(e)
        _store_failure(store, name, key, status, detail, None)
        return "refused" if status < 500 else "failed"
    except Exception as e:  # a fault of ours (or the job's time-out): a 500 for a while, then retried
        log.exception("%s %s failed", name, key)
        _store_failure(store, name, key, 500, f"the {name} analysis failed: {type(e).__name__}: {e}", None)
        return "failed"
    with store.redis.pipeline() as pipe:
        pipe.set(entry, json.dumps(found), ex=SPECS[name].ttl_s)  # what store.put_cached writes
        pipe.delete(failed, pending)
        pipe.execute()
    return "computed"
