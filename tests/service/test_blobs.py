"""The blob store on a real directory (and fsspec's in-memory file system): atomic writes under a killed
writer, deletion, orphan sweep, retention; Storage's blob folders on real Redis."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from redis import Redis

from service.storage import NewTask, Storage, job_id_for, new_blob_token
from service.storage.blobs import FsspecBlobStore, LocalBlobStore, open_blob_store

from .utils import ROOT, wait_until

BLOB = 8 * 1024 * 1024  # large enough that a write takes many system calls


@pytest.fixture(params=["local", "memory"])
def store(request, tmp_path):
    if request.param == "local":
        return LocalBlobStore(tmp_path / "blobs")
    pytest.importorskip("fsspec")
    return FsspecBlobStore(f"memory://raildyn-test-{os.getpid()}-{time.monotonic_ns()}")


def test_put_get_delete_children_size(store):
    store.put("scenario/a/t1/timeseries/linear.npz", b"x" * 10)
    store.put("scenario/a/t1/psd.json", b"{}")
    store.put("scenario/b/t2/psd.json", b"[]")
    assert store.get("scenario/a/t1/psd.json") == b"{}"
    assert store.get("scenario/a/t1/missing") is None
    assert store.children("scenario") == ["a", "b"]
    assert store.children("scenario/a/t1") == ["psd.json", "timeseries"]
    assert store.size("scenario/a") == 12 and store.size() == 14
    store.put("scenario/a/t1/psd.json", b"{1}")  # replacing is allowed
    assert store.get("scenario/a/t1/psd.json") == b"{1}"
    store.delete("scenario/a")
    assert store.get("scenario/a/t1/psd.json") is None and store.children("scenario") == ["b"]
    store.delete("scenario/nothing")  # absent is fine


@pytest.mark.parametrize("key", ["", "/abs", "a/../b", "a//b", "./a"])
def test_keys_outside_the_store_are_refused(tmp_path, key):
    with pytest.raises(ValueError, match="blob key"):
        LocalBlobStore(tmp_path).put(key, b"")


def test_url_selects_the_store(tmp_path):
    assert isinstance(open_blob_store(str(tmp_path / "x")), LocalBlobStore)
    assert isinstance(open_blob_store(f"file://{tmp_path}/y"), LocalBlobStore)
    assert (tmp_path / "y").is_dir()
    pytest.importorskip("fsspec")
    assert isinstance(open_blob_store("memory://somewhere"), FsspecBlobStore)
    with pytest.raises(ValueError, match="RAILDYN_BLOB_URL"):
        open_blob_store("")


WRITER = """
import sys
from service.storage.blobs import LocalBlobStore
store = LocalBlobStore(sys.argv[1])
i = 0
print("ready", flush=True)
while True:  # each blob: one byte value repeated, so a torn file shows as mixed bytes or a short one
    store.put("k/blob", bytes([i % 251]) * int(sys.argv[2]))
    i += 1
"""


@pytest.mark.slow  # a writer process killed mid-write, repeatedly: about 5 s
def test_a_reader_never_sees_a_partial_blob_when_the_writer_is_killed(tmp_path):
    root = tmp_path / "blobs"
    store = LocalBlobStore(root)
    for _ in range(3):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(root), str(BLOB)], cwd=ROOT,
                                stdout=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert proc.stdout.readline().strip() == b"ready"
        seen = 0
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            data = store.get("k/blob")
            if data is not None:
                assert len(data) == BLOB and data.count(data[:1]) == BLOB, "a torn blob was read"
                seen += 1
        proc.send_signal(signal.SIGKILL)  # mid-write, most likely: it does nothing else
        proc.wait(10)
        data = store.get("k/blob")
        assert data is not None and len(data) == BLOB and data.count(data[:1]) == BLOB
        assert seen > 0
    # what the killed writers left is only in the temporary folder, and the sweep removes it
    assert store.sweep_tmp(older_than_s=3600) == 0
    store.sweep_tmp(older_than_s=0)
    assert list((root / ".tmp").iterdir()) == []
    assert store.children("") == ["k"]


# ---------------------------------------------------------------- Storage on real Redis


def _task(i: int = 0) -> NewTask:
    return NewTask(kind="scenario", id=f"{i:032x}", request='{"speed_kmh": 100}', queue="q", timeout_s=60)


def _claimed(storage: Storage, task: NewTask) -> str:
    storage.create([task])
    job = job_id_for(task.kind, task.id, 1)
    assert storage.claim(task.kind, task.id, job)[0] == "ok"
    return job


RESULT = json.dumps({"models": {"linear": {"acceleration": {}, "psd": {"frequency_hz": [0.1] * 500}}},
                     "duration_s": 2})


def test_finish_writes_blobs_before_the_record_and_delete_removes_them(redis: Redis, tmp_path):
    blobs = LocalBlobStore(tmp_path / "blobs")
    storage = Storage(redis, blobs=blobs)
    t = _task()
    job = _claimed(storage, t)
    assert storage.finish(t.kind, t.id, job, RESULT, {"linear": b"npz bytes"})
    rec = storage.get(t.kind, t.id)
    assert rec.status == "finished" and rec.blobs
    assert storage.timeseries_blob(rec, "linear") == b"npz bytes"
    assert storage.psd(rec) == {"linear": {"frequency_hz": [0.1] * 500}}
    # Redis keeps the result without the PSD arrays
    assert storage.result(t.kind, t.id)["models"]["linear"]["psd"] is None
    storage.delete(t.kind, t.id)
    assert blobs.children("scenario") == [] and blobs.size() == 0
    assert redis.keys("raildyn:scenario:*") == []


def test_a_refused_run_removes_its_own_folder_only(redis: Redis, tmp_path):
    blobs = LocalBlobStore(tmp_path / "blobs")
    storage = Storage(redis, blobs=blobs)
    t = _task()
    job = _claimed(storage, t)
    rec = storage.get(t.kind, t.id)
    new_job = storage.replace_job(rec, "taken as lost")  # the first job is superseded...
    assert storage.claim(t.kind, t.id, new_job)[0] == "ok"
    assert storage.finish(t.kind, t.id, new_job, RESULT, {"linear": b"second"})
    assert not storage.finish(t.kind, t.id, job, RESULT, {"linear": b"first"})  # ...and refused late
    rec = storage.get(t.kind, t.id)
    assert blobs.children(f"scenario/{t.id}") == [rec.blobs]
    assert storage.timeseries_blob(rec, "linear") == b"second"


def test_sweep_removes_orphans_and_keeps_current_and_young_folders(redis: Redis, tmp_path):
    blobs = LocalBlobStore(tmp_path / "blobs")
    storage = Storage(redis, blobs=blobs)
    t = _task(1)
    job = _claimed(storage, t)
    storage.finish(t.kind, t.id, job, RESULT, {"linear": b"kept"})
    current = storage.get(t.kind, t.id).blobs
    old = f"{int((time.time() - 7200) * 1000):x}-000000000000"
    blobs.put(f"scenario/{t.id}/{old}/timeseries/linear.npz", b"a run killed before finishing")
    blobs.put(f"scenario/{'f' * 32}/{old}/psd.json", b"a record deleted while the API died")
    young = new_blob_token()
    blobs.put(f"scenario/{'e' * 32}/{young}/psd.json", b"a run about to finish")
    blobs.put(f"batch/{'d' * 32}/report-1-0-0.html", b"a deleted batch")

    assert storage.sweep_blobs(grace_s=3600) == 3
    assert blobs.children("scenario") == sorted([t.id, "e" * 32])
    assert blobs.children(f"scenario/{t.id}") == [current]
    assert blobs.children("batch") == []
    assert storage.timeseries_blob(storage.get(t.kind, t.id), "linear") == b"kept"


def test_retention_drops_time_series_but_keeps_result_and_psd(redis: Redis, tmp_path):
    blobs = LocalBlobStore(tmp_path / "blobs")
    storage = Storage(redis, blobs=blobs)
    t, u = _task(2), _task(3)
    for task in (t, u):
        storage.finish(task.kind, task.id, _claimed(storage, task), RESULT, {"linear": b"series"})
    rec = storage.get(t.kind, t.id)
    storage.put_figure(rec, "track.png", b"png")
    # only runs older than the retention lose their series: t is made 10 days old
    redis.zadd(storage.timeseries_key, {f"scenario:{t.id}": time.time() - 10 * 86400})
    assert storage.drop_timeseries(older_than_s=5 * 86400) == 1
    rec = storage.get(t.kind, t.id)
    assert rec.timeseries_dropped_at is not None
    assert storage.timeseries_blob(rec, "linear") is None and storage.figure(rec, "track.png") is None
    assert storage.psd(rec) and storage.result(t.kind, t.id) is not None
    assert storage.timeseries_blob(storage.get(u.kind, u.id), "linear") == b"series"
    assert storage.drop_timeseries(older_than_s=5 * 86400) == 0  # done once


def test_put_figure_after_delete_leaves_nothing(redis: Redis, tmp_path):
    blobs = LocalBlobStore(tmp_path / "blobs")
    storage = Storage(redis, blobs=blobs)
    t = _task(4)
    storage.finish(t.kind, t.id, _claimed(storage, t), RESULT, {"linear": b"series"})
    rec = storage.get(t.kind, t.id)
    storage.delete(t.kind, t.id)
    storage.put_figure(rec, "track.png", b"png rendered while it was deleted")
    wait_until(lambda: blobs.size() == 0, 2, what="no blob left")


# ---------------------------------------------------------------- the per-process status cache


def test_doc_cache_never_keeps_a_document_read_before_an_eviction():
    from service.storage import DocCache

    cache = DocCache(max_bytes=10)
    cache.put("scenario:a", b"x", cache.token())
    assert cache.get("scenario:a") is None  # not subscribed to invalidations: not used at all
    cache.reset(live=True)
    token = cache.token()  # a poll reads the document from Redis...
    cache.evict("scenario:a")  # ...while another process deletes it
    cache.put("scenario:a", b"stale", token)
    assert cache.get("scenario:a") is None
    cache.put("scenario:a", b"12345", cache.token())
    cache.put("scenario:b", b"67890", cache.token())
    cache.get("scenario:a")  # a is now the most recently used
    cache.put("scenario:c", b"abc", cache.token())  # over 10 bytes: b goes first
    assert (cache.get("scenario:a"), cache.get("scenario:b"), cache.get("scenario:c")) == (b"12345", None, b"abc")
    cache.reset(live=False)  # the subscription dropped: invalidations may be missed from now on
    assert len(cache) == 0 and cache.get("scenario:a") is None
