"""Storage faults heal (issue 21, item 4): a blob store that refuses writes for a while (read-only, full
disk, a network store's time-out) delays runs instead of failing them; one that keeps refusing fails them
with the retryable kind ``storage``, and a resubmission runs them again; a missing or truncated blob is a
410 problem document and the record says its data is gone; a cache write that fails never fails the read.

The fault is real to the code under test: the local blob store's own writes fail with the errno named in
the flag file ``RAILDYN_BLOB_FAULT_FILE`` while it exists (the tests run as root, for whom a read-only
``chmod`` changes nothing), in the worker processes and the API alike.
"""

from __future__ import annotations

import errno
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from redis import Redis

from app.main import create_app
from service.config import Settings
from service.deployment import open_deployment_store
from service.storage.blobs import FAULT_FILE_ENV, BlobUnavailable, LocalBlobStore, retry

from .utils import poll_status, short_scenario, wait_until

PROBLEM = "application/problem+json"


# ---------------------------------------------------------------- the retry itself


def test_retry_waits_out_a_passing_fault_with_doubling_waits() -> None:
    waits: list[float] = []
    failures = [PermissionError(errno.EACCES, "read-only"), OSError(errno.ENOSPC, "full")]

    def op() -> str:
        if failures:
            raise failures.pop(0)
        return "stored"

    assert retry(op, "w", deadline_s=30, sleep=waits.append) == "stored"
    assert waits == [0.2, 0.4]


def test_retry_gives_up_after_its_time_naming_the_last_error_and_passes_other_errors_at_once() -> None:
    waits: list[float] = []

    def full() -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(BlobUnavailable, match="No space left on device") as e:
        retry(full, "scenario x: storing", deadline_s=30, sleep=waits.append)
    assert "scenario x" in str(e.value) and "30 s" in str(e.value)
    assert sum(waits) <= 30 and max(waits) == 5.0 and sum(waits) > 30 - 5  # back-off capped at 5 s

    calls = []

    def bug() -> None:
        calls.append(1)
        raise ValueError("not the store's fault")

    with pytest.raises(ValueError):
        retry(bug, "w", deadline_s=30, sleep=waits.append)
    assert len(calls) == 1


def test_the_fault_flag_fails_local_writes_with_its_errno_only_while_it_exists(tmp_path, monkeypatch) -> None:
    flag = tmp_path / "fault"
    monkeypatch.setenv(FAULT_FILE_ENV, str(flag))
    store = LocalBlobStore(tmp_path / "blobs")
    store.put("a/b", b"1")
    flag.write_text("ENOSPC")
    with pytest.raises(OSError) as e:
        store.put("a/b", b"2")
    assert e.value.errno == errno.ENOSPC
    assert store.get("a/b") == b"1"  # reads go on; the old blob is whole
    flag.unlink()
    store.put("a/b", b"3")
    assert store.get("a/b") == b"3"


# ---------------------------------------------------------------- the service


@pytest.fixture
def fault(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The flag file, named in the environment of this process and of the workers it starts."""
    flag = tmp_path / "blob-fault"
    monkeypatch.setenv(FAULT_FILE_ENV, str(flag))
    return flag


def _statuses(client: TestClient, batch_id: str) -> dict:
    return client.get(f"/batches/{batch_id}", params={"include_results": "false"}).json()


@pytest.mark.slow
def test_a_store_unwritable_for_seconds_during_a_batch_delays_it_and_every_scenario_finishes(
        settings: Settings, workers, fault: Path, redis: Redis) -> None:
    settings = settings.model_copy(update={"blob_retry_s": 30.0})
    workers.settings = settings
    fault.write_text("EROFS")  # a read-only remount, from before the batch until a few seconds in
    with TestClient(create_app(settings)) as client:
        workers.start(2)
        scenarios = [short_scenario(speed_kmh=150 + 5 * i) for i in range(12)]
        batch = client.post("/batches", json={"scenarios": scenarios}).json()
        # the runs go on, their results cannot be stored: nothing finishes, nothing fails
        wait_until(lambda: _statuses(client, batch["id"])["started"] >= 2, 30, what="runs to start")
        time.sleep(3.0)
        during = _statuses(client, batch["id"])
        assert during["finished"] == 0 and during["failed"] == 0, during
        fault.unlink()  # the store is writable again
        done = wait_until(lambda: (s := _statuses(client, batch["id"]))["finished"] + s["failed"] == 12 and s,
                          60, 0.2, what="the batch to end")
        assert done["finished"] == 12 and done["failed"] == 0, done
        for sid in batch["scenario_ids"][:3]:
            assert client.get(f"/scenarios/{sid}/timeseries", params={"limit": 5}).status_code == 200
    # each failed try wrote into a folder of its own and removed it: one folder per scenario is left
    blobs = open_deployment_store(redis, settings.key_prefix, settings.blob_url)
    assert all(len(blobs.children(f"scenario/{sid}")) == 1 for sid in batch["scenario_ids"])


@pytest.mark.slow
def test_a_persistent_fault_fails_as_storage_and_a_resubmission_after_it_runs_again(
        settings: Settings, workers, fault: Path) -> None:
    settings = settings.model_copy(update={"blob_retry_s": 1.5})
    workers.settings = settings
    fault.write_text("ENOSPC")  # a full disk that stays full
    with TestClient(create_app(settings)) as client:
        workers.start(1)
        sid = client.post("/scenarios", json=short_scenario()).json()["id"]
        failed = poll_status(client, f"/scenarios/{sid}", 60)
        assert failed["status"] == "failed" and failed["failure_kind"] == "storage", failed
        assert "retryable" in failed["error"] and "No space left on device" in failed["error"]
        assert failed["attempts"] == 1

        fault.unlink()  # room again
        again = client.post("/scenarios", json=short_scenario())
        assert again.status_code == 202
        assert again.json() == {"id": sid, "status": "queued", "deduplicated": False}
        # a second resubmission while it is queued shares the queued run
        assert client.post("/scenarios", json=short_scenario()).json()["deduplicated"] is True
        done = poll_status(client, f"/scenarios/{sid}", 60)
        assert done["status"] == "finished" and done["error"] is None and done["failure_kind"] is None
        assert done["attempts"] == 2
        # and a finished one stays deduplicated
        assert client.post("/scenarios", json=short_scenario()).json() == {
            "id": sid, "status": "finished", "deduplicated": True}


def _blob_path(settings: Settings, redis: Redis, sid: str, name: str) -> Path:
    token = redis.hget(f"raildyn:scenario:{sid}", "blobs").decode()
    root = open_deployment_store(redis, settings.key_prefix, settings.blob_url).url
    return Path(root) / "scenario" / sid / token / name


@pytest.mark.slow
def test_a_truncated_or_missing_series_is_a_410_problem_the_record_says_so_and_a_resubmission_heals_it(
        client: TestClient, workers, settings: Settings, redis: Redis) -> None:
    workers.start(1)
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    poll_status(client, f"/scenarios/{sid}")
    whole = client.get(f"/scenarios/{sid}/timeseries").json()
    assert client.get(f"/scenarios/{sid}").json()["data_lost"] is None

    npz = _blob_path(settings, redis, sid, "timeseries/linear.npz")
    npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])  # truncated, as by a disk that filled up
    for fmt in ("json", "csv"):
        r = client.get(f"/scenarios/{sid}/timeseries", params={"format": fmt})
        assert r.status_code == 410 and r.headers["content-type"] == PROBLEM
        body = r.json()
        assert body["title"] == "Stored data gone" and body["status"] == 410
        assert "truncated or damaged" in body["detail"] and "linear.npz" in body["detail"]
    assert client.get(f"/scenarios/{sid}/figures/acceleration.png").status_code == 410
    status = client.get(f"/scenarios/{sid}").json()
    assert status["status"] == "finished" and "truncated or damaged" in status["data_lost"]

    _blob_path(settings, redis, sid, "timeseries/nonlinear.npz").unlink()  # gone altogether
    r = client.get(f"/scenarios/{sid}/timeseries", params={"model": "nonlinear"})
    assert r.status_code == 410 and r.headers["content-type"] == PROBLEM
    assert "no such blob" in r.json()["detail"]

    again = client.post("/scenarios", json=short_scenario()).json()
    assert again == {"id": sid, "status": "queued", "deduplicated": False}
    healed = poll_status(client, f"/scenarios/{sid}")
    assert healed["status"] == "finished" and healed["data_lost"] is None
    assert client.get(f"/scenarios/{sid}/timeseries").json() == whole  # a deterministic run, the same rows


@pytest.mark.slow
def test_a_cache_write_that_fails_never_fails_the_read_it_serves(
        settings: Settings, workers, fault: Path, redis: Redis) -> None:
    with TestClient(create_app(settings)) as client:
        workers.start(1)
        batch = client.post("/batches", json={"scenarios": [short_scenario(), short_scenario(160)]}).json()
        wait_until(lambda: _statuses(client, batch["id"])["finished"] == 2, 60, what="the batch to finish")
        sid = batch["scenario_ids"][0]
        fault.write_text("ENOSPC")  # the disk fills up after the runs
        for _ in range(2):  # not cached, rendered again: the same answer
            png = client.get(f"/scenarios/{sid}/figures/acceleration.png")
            assert png.status_code == 200 and png.content.startswith(b"\x89PNG")
            report = client.get(f"/batches/{batch['id']}/report")
            assert report.status_code == 200 and "<html" in report.text.lower()
        assert not _blob_path(settings, redis, sid, "figures").exists()
        fault.unlink()
        assert client.get(f"/scenarios/{sid}/figures/acceleration.png").content == png.content
        assert _blob_path(settings, redis, sid, "figures/acceleration.png").exists()  # cached now


class _TimingOutStore(LocalBlobStore):
    """The test's blob directory as a network store whose reads time out."""

    def open(self, key: str):
        raise TimeoutError(errno.ETIMEDOUT, "read timed out")

    def get(self, key: str):
        raise TimeoutError(errno.ETIMEDOUT, "read timed out")


def test_a_store_whose_reads_fail_is_a_503_problem_with_retry_after(client: TestClient, workers,
                                                                    settings: Settings) -> None:
    workers.start(1)
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    poll_status(client, f"/scenarios/{sid}")
    client.app.state.tasks.store.blobs = _TimingOutStore(settings.blob_url)
    for path in ("/timeseries", "/psd"):
        r = client.get(f"/scenarios/{sid}{path}")
        assert r.status_code == 503 and r.headers["content-type"] == PROBLEM and r.headers["retry-after"]
        assert r.json()["title"] == "Blob store unavailable" and "timed out" in r.json()["detail"]
    assert client.get(f"/scenarios/{sid}").json()["data_lost"] is None  # not lost: unavailable


def test_rerun_queues_failures_and_lost_data_only_once_and_lost_jobs_count_from_it(redis: Redis) -> None:
    from service.storage import FailureKind, NewTask, Storage

    store = Storage(redis)
    ids = {name: c * 32 for name, c in zip(("failed", "finished", "lost", "queued"), "abcd", strict=True)}
    assert store.create([NewTask("scenario", i, "{}", "raildyn", 60) for i in ids.values()]) == [True] * 4
    job1 = "scenario-{}-1".format
    store.fail("scenario", ids["failed"], "full disk", job_id=job1(ids["failed"]), failure_kind=FailureKind.STORAGE)
    for name in ("finished", "lost"):
        assert store.claim("scenario", ids[name], job1(ids[name]))[0] == "ok"
        assert store.finish("scenario", ids[name], job1(ids[name]), '{"models": {}}', {"linear": b"x"})
    lost = store.get("scenario", ids["lost"])
    store.data_lost(lost, BlobUnavailable("k", "gone"))
    assert store.get("scenario", ids["lost"]).data_lost

    members = [("scenario", i) for i in ids.values()]
    assert store.rerun(members) == {("scenario", ids["failed"]): job1(ids["failed"])[:-1] + "2",
                                    ("scenario", ids["lost"]): job1(ids["lost"])[:-1] + "2"}
    assert store.rerun(members) == {}  # queued now: a second resubmission shares the queued run
    for name in ("failed", "lost"):
        rec = store.get("scenario", ids[name])
        assert (rec.status, rec.attempts, rec.attempts_before_rerun) == ("queued", 2, 1)
        assert rec.error is None and rec.failure_kind is None and rec.data_lost is None and rec.finished_at is None
        assert ("scenario", ids[name]) in store.pending()
    assert store.get("scenario", ids["finished"]).status == "finished"

    # the rerun's job vanishes: with 2 attempts allowed it is enqueued again (1 lost since the rerun), not
    # failed for the attempt made before the rerun
    from app.tasks import TaskQueue

    tasks = TaskQueue(store, Settings(redis_url="redis://unused", max_attempts=2))
    rec = store.get("scenario", ids["failed"])
    assert tasks._recover(rec, None, None, now=time.time() + 100)
    rec = store.get("scenario", ids["failed"])
    assert (rec.status, rec.attempts, rec.job_id[-2:]) == ("queued", 3, "-3")
    assert tasks._recover(rec, None, None, now=time.time() + 100)
    assert store.get("scenario", ids["failed"]).status == "failed"  # 2 lost since the rerun
