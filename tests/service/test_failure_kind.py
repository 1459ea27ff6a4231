"""A failed task's kind and time as fields: the worker's mapping from exception to (kind, t_s), and the
record fields through Redis (set by a worker's failure, absent on the API's own failures and old records)."""

from __future__ import annotations

import json
import math

import pytest
from rq.timeouts import JobTimeoutException

from app.models import ScenarioPublic
from raildyn_core.errors import SimulationError, error_for
from raildyn_core.simulation.integrate import failure
from raildyn_core.status import RunStatus
from service.storage import FailureKind, NewTask, Storage
from service.storage.blobs import BlobUnavailable
from worker.jobs import failure_kind

# every failure status has a kind of its own name; OK is no failure: an error carrying it is unclassified
FAILING = [s for s in RunStatus if s != RunStatus.OK]


@pytest.mark.parametrize("status", FAILING, ids=lambda s: s.name)
def test_every_failing_status_has_a_kind_of_its_own_name(status):
    kind, t_s = failure_kind(SimulationError("boom", status=status, t_s=1.25))
    assert kind is FailureKind(status.name.lower()) and kind.value == status.name.lower()
    assert t_s == 1.25


def test_the_kinds_are_the_statuses_and_the_three_of_the_service_nothing_else():
    assert {k.value for k in FailureKind} == {s.name.lower() for s in FAILING} | {"timeout", "storage", "internal"}


def test_the_error_types_of_the_core_map_by_their_status_and_keep_their_time():
    assert failure_kind(failure(RunStatus.DIVERGED, 12.34)) == (FailureKind.DIVERGED, 12.34)
    assert failure_kind(failure(RunStatus.WHEEL_LIFT, 0.205)) == (FailureKind.WHEEL_LIFT, 0.205)
    assert failure_kind(error_for(12345, "odd")) == (FailureKind.FAILED, None)  # unknown status, no time
    assert failure_kind(SimulationError("unclassified")) == (FailureKind.FAILED, None)
    assert failure_kind(SimulationError("odd", status=RunStatus.OK, t_s=3.0)) == (FailureKind.FAILED, 3.0)


def test_a_non_finite_time_is_not_known_rather_than_invalid_json():
    assert failure_kind(failure(RunStatus.NON_FINITE, math.nan)) == (FailureKind.NON_FINITE, None)


def test_a_time_out_and_any_other_exception():
    assert failure_kind(JobTimeoutException("late")) == (FailureKind.TIMEOUT, None)
    assert failure_kind(ZeroDivisionError("bug")) == (FailureKind.INTERNAL, None)
    assert failure_kind(ValueError("bug")) == (FailureKind.INTERNAL, None)
    # an OSError only counts as the store's once the blob store's retry gave up on it (service.storage.blobs.retry)
    assert failure_kind(PermissionError(13, "denied")) == (FailureKind.INTERNAL, None)
    assert failure_kind(BlobUnavailable("scenario/x", "full disk")) == (FailureKind.STORAGE, None)


def _task(store: Storage, sid: str = "a" * 32) -> str:
    request = json.dumps({"speed_kmh": 200, "track": {"type": "harmonic", "amplitude_mm": 0.5,
                                                      "wavelength_m": 71.22}})
    assert store.create([NewTask("scenario", sid, request, "raildyn", 60)]) == [True]
    return sid


def _doc(store: Storage, sid: str) -> dict:
    rec, raw = store.get_with_result("scenario", sid)
    assert rec is not None
    doc = json.loads(ScenarioPublic.json_from_record(rec, raw))
    ScenarioPublic.model_validate(doc)  # the hand-built document is the declared one
    return doc


def test_the_fields_go_through_the_record_into_the_status_document(redis):
    store = Storage(redis)
    sid = _task(store)
    job = store.get("scenario", sid).job_id
    assert store.fail("scenario", sid, "non-linear model failed at t = 0.205 s: ...", job_id=job,
                      failure_kind=FailureKind.WHEEL_LIFT, failure_t_s=0.205)
    rec = store.get("scenario", sid)
    assert (rec.failure_kind, rec.failure_t_s) == (FailureKind.WHEEL_LIFT, 0.205)
    light = store.get_many("scenario", [sid], light=True)[0]  # what a batch poll reads
    assert (light.failure_kind, light.failure_t_s) == (FailureKind.WHEEL_LIFT, 0.205)
    doc = _doc(store, sid)
    assert (doc["failure_kind"], doc["failure_t_s"], doc["error"]) == ("wheel_lift", 0.205, rec.error)


def test_a_failure_without_a_kind_leaves_none_behind(redis):
    # the API's own failures (a lost job, a dead work horse) pass no kind: no stale one may remain
    store = Storage(redis)
    sid = _task(store)
    key = store.key("scenario", sid)
    redis.hset(key, mapping={"failure_kind": "diverged", "failure_t_s": "1.5"})
    assert store.fail("scenario", sid, "lost 3 times; last: its job disappeared from Redis")
    assert not redis.hexists(key, "failure_kind") and not redis.hexists(key, "failure_t_s")
    doc = _doc(store, sid)
    assert doc["status"] == "failed" and doc["failure_kind"] is None and doc["failure_t_s"] is None


def test_a_record_older_than_the_fields_still_reads_with_nulls(redis):
    store = Storage(redis)
    sid = _task(store)
    # what the FAIL script wrote before the fields existed
    redis.hset(store.key("scenario", sid), mapping={"status": "failed", "finished_at": "1.0", "error": "old"})
    rec = store.get("scenario", sid)
    assert rec.error == "old" and rec.failure_kind is None and rec.failure_t_s is None
    doc = _doc(store, sid)
    assert doc["error"] == "old" and doc["failure_kind"] is None and doc["failure_t_s"] is None


def test_a_late_finish_clears_the_failure_fields_with_the_error(redis):
    store = Storage(redis)
    sid = _task(store)
    job = store.get("scenario", sid).job_id
    store.fail("scenario", sid, "exceeded the job time-out of 2 s", job_id=job, failure_kind=FailureKind.TIMEOUT)
    assert store.get("scenario", sid).failure_kind is FailureKind.TIMEOUT
    assert store.finish("scenario", sid, job, json.dumps({"models": {}}))
    rec = store.get("scenario", sid)
    assert rec.status == "finished" and (rec.error, rec.failure_kind, rec.failure_t_s) == (None, None, None)
