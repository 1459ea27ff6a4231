"""``Storage``'s bulk side: results, the blobs of a run, batches and their reports, cached analyses.

Faults of the blob store on the read side (``service.storage.blobs``): an ``OSError`` is ``BlobUnavailable`` (503);
a blob a finished record names that is missing or unreadable is ``BlobMissing`` / ``BlobCorrupt`` (410), and
the record is marked (``data_lost``, ``data_lost_at``) so its status says the data is gone and a
resubmission runs it again (``rerun``). A cache write (figure, report) that fails is logged and
forgotten: the bytes just rendered are served all the same.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from typing import TypeVar

from service.storage.base import StorageBase
from service.storage.blobs import BlobCorrupt, BlobError, BlobMissing, BlobUnavailable
from service.storage.records import Batch, Record
from service.storage.series import NpzSeries

log = logging.getLogger(__name__)
T = TypeVar("T")

# KEYS: record, doc. ARGV: blob token, reason, now, channel, member. Mark the data of that run gone.
_DATA_LOST = """
if redis.call('HGET', KEYS[1], 'blobs') ~= ARGV[1] then return 0 end
redis.call('HSET', KEYS[1], 'data_lost', ARGV[2], 'data_lost_at', ARGV[3])
redis.call('DEL', KEYS[2])
redis.call('PUBLISH', ARGV[4], ARGV[5])
return 1
"""

# KEYS: record, pending, doc. ARGV: attempts read, new job id, now, channel, member. A failed record, or a
# finished one whose data is gone, queued again under a new job: deduplication never pins a failure.
_RERUN = """
local f = redis.call('HMGET', KEYS[1], 'status', 'attempts', 'data_lost')
if not f[1] then return 0 end
if not (f[1] == 'failed' or (f[1] == 'finished' and f[3])) then return 0 end
if f[2] ~= ARGV[1] then return 0 end
redis.call('HSET', KEYS[1], 'job_id', ARGV[2], 'status', 'queued', 'enqueued_at', ARGV[3], 'progress', '0',
           'attempts', tonumber(f[2]) + 1, 'attempts_before_rerun', f[2])
redis.call('HDEL', KEYS[1], 'started_at', 'heartbeat_at', 'finished_at', 'error', 'failure_kind', 'failure_t_s',
           'requeue_reason', 'data_lost', 'data_lost_at')
redis.call('SADD', KEYS[2], ARGV[5])
redis.call('DEL', KEYS[3])
redis.call('PUBLISH', ARGV[4], ARGV[5])
return 1
"""


class ResultsAndBatches(StorageBase):
    """Results, the blobs of a run and batches: what the API reads back for its users."""

    def result(self, kind: str, task_id: str) -> dict | None:
        raw = self.redis.get(self.key(kind, task_id, "result"))
        return json.loads(raw) if raw is not None else None

    def results(self, kind: str, task_ids: list[str]) -> list[dict | None]:
        if not task_ids:
            return []
        raws = self.redis.mget([self.key(kind, i, "result") for i in task_ids])
        return [json.loads(r) if r is not None else None for r in raws]

    def _read(self, key: str, op: Callable[[], T]) -> T:
        """``op`` on the store, its ``OSError`` a ``BlobUnavailable`` naming ``key``."""
        try:
            return op()
        except OSError as e:
            raise BlobUnavailable(key, f"{type(e).__name__}: {e}") from e

    def timeseries_blob(self, rec: Record, model: str) -> bytes | None:
        """Compressed time series of one model's run (None: not run, or dropped by retention)."""
        if not rec.blob_folder:
            return None
        key = f"{rec.blob_folder}/timeseries/{model}.npz"
        return self._read(key, lambda: self.blobs.get(key))

    def timeseries_reader(self, rec: Record, model: str, ran: bool) -> NpzSeries | None:
        """One model's stored series opened for reading in parts (close it); None when the model did not
        run (``ran`` False). Missing or unreadable although it ran: the record is marked and
        ``BlobMissing`` / ``BlobCorrupt`` raised."""
        key = f"{rec.blob_folder}/timeseries/{model}.npz"
        f = self._read(key, lambda: self.blobs.open(key)) if rec.blob_folder else None
        if f is None:
            if not ran:
                return None
            raise self.data_lost(rec, BlobMissing(key, "the blob store has no such blob"))
        try:
            return self._read(key, lambda: NpzSeries(f, key, self.blobs.local_path(key)))
        except BlobCorrupt as e:
            raise self.data_lost(rec, e) from None

    def data_lost(self, rec: Record, err: BlobError) -> BlobError:
        """Mark ``rec`` as having lost the data of its run (if the record still names that run) and
        return ``err`` to raise."""
        log.error("%s %s: its stored data is gone: %s", rec.kind, rec.id, err)
        if rec.blobs:
            self._data_lost_script()(keys=[self.key(rec.kind, rec.id), self.key(rec.kind, rec.id, "doc")],
                                     args=[rec.blobs, str(err), repr(time.time()), self.invalidation_channel,
                                           rec.member])
            cache = getattr(self, "doc_cache", None)
            if cache is not None:
                cache.evict(rec.member)
        return err

    def _data_lost_script(self):  # registered on first use: the script lives with its one caller
        if not hasattr(self, "_data_lost_lua"):
            self._data_lost_lua = self.redis.register_script(_DATA_LOST)
        return self._data_lost_lua

    def rerun(self, members: list[tuple[str, str]]) -> dict[tuple[str, str], str]:
        """Queue again, under a new job, each (kind, id) whose record failed or lost its data: a
        resubmission runs it again. Returns the new job id of each one queued (what to enqueue)."""
        from service.storage.records import job_id_for

        if not members:
            return {}
        pipe = self.redis.pipeline(transaction=False)
        for kind, task_id in members:
            pipe.hmget(self.key(kind, task_id), "status", "attempts", "data_lost")
        todo = []
        for (kind, task_id), (status, attempts, lost) in zip(members, pipe.execute(), strict=True):
            if status == b"failed" or (status == b"finished" and lost):
                todo.append((kind, task_id, attempts.decode(), job_id_for(kind, task_id, int(attempts) + 1)))
        if not todo:
            return {}
        if not hasattr(self, "_rerun_lua"):
            self._rerun_lua = self.redis.register_script(_RERUN)
        now = repr(time.time())
        pipe = self.redis.pipeline(transaction=False)
        for kind, task_id, attempts, job in todo:
            self._rerun_lua(keys=[self.key(kind, task_id), self.pending_key, self.key(kind, task_id, "doc")],
                            args=[attempts, job, now, self.invalidation_channel, f"{kind}:{task_id}"], client=pipe)
        out = {}
        cache = getattr(self, "doc_cache", None)
        for (kind, task_id, _, job), ok in zip(todo, pipe.execute(), strict=True):
            if ok:
                out[(kind, task_id)] = job
                if cache is not None:
                    cache.evict(f"{kind}:{task_id}")
        return out

    def psd(self, rec: Record) -> dict[str, dict]:
        """The PSDs of a finished scenario by model (empty when it has none)."""
        if not rec.blob_folder:
            return {}
        key = f"{rec.blob_folder}/psd.json"
        raw = self._read(key, lambda: self.blobs.get(key))
        if raw is None:
            return {}  # a run without PSDs stores none (and a lost folder shows in its series first)
        try:
            return json.loads(raw)
        except ValueError as e:
            raise self.data_lost(rec, BlobCorrupt(key, f"not readable JSON (truncated or damaged): {e}")) from None

    def _cached_blob(self, key: str, what: str, redo: str) -> bytes | None:
        """A cache blob (a figure, a report), or None when absent or unreadable: the caller makes it again."""
        try:
            return self.blobs.get(key)
        except OSError as e:
            log.warning("%s cache %s unreadable, %s it again: %s", what, key, redo, e)
            return None

    def figure(self, rec: Record, name: str) -> bytes | None:
        if not rec.blob_folder:
            return None
        return self._cached_blob(f"{rec.blob_folder}/figures/{name}", "figure", "rendering")

    def put_figure(self, rec: Record, name: str, data: bytes) -> None:
        """Cache a rendered figure in the record's blob folder, only while the record still names it. A
        write that fails (disk full, read-only) is logged, never raised: the caller serves ``data``."""
        if not rec.blob_folder:
            return
        key = f"{rec.blob_folder}/figures/{name}"
        try:
            self.blobs.put(key, data)
            if self.redis.hget(self.key(rec.kind, rec.id), "blobs") != (rec.blobs or "").encode():
                self.blobs.delete(key)  # deleted or re-run meanwhile: leave no orphan
        except OSError as e:
            log.warning("figure %s not cached (served all the same): %s", key, e)

    # ------------------------------------------------------------ batches

    def put_batch(self, batch: Batch) -> bool:
        """Store a batch unless one with its id exists; True where created."""
        return bool(self._create_batch(keys=[self.batch_key(batch.id), self.batch_key(batch.id, "ids")],
                                       args=[repr(batch.created_at), batch.title, *batch.scenario_ids]))

    def get_batch(self, batch_id: str) -> Batch | None:
        pipe = self.redis.pipeline(transaction=False)
        pipe.hgetall(self.batch_key(batch_id))
        pipe.lrange(self.batch_key(batch_id, "ids"), 0, -1)
        h, ids = pipe.execute()
        if not h:
            return None
        return Batch(id=batch_id, title=h.get(b"title", b"").decode(), created_at=float(h[b"created_at"]),
                     scenario_ids=[i.decode() for i in ids])

    def delete_batch(self, batch_id: str) -> bool:
        existed = bool(self.redis.delete(self.batch_key(batch_id), self.batch_key(batch_id, "ids")))
        self.blobs.delete(f"batch/{batch_id}")
        return existed

    def report(self, batch_id: str, digest: str) -> bytes | None:
        return self._cached_blob(f"batch/{batch_id}/report-{digest}.html", "report", "making")

    def put_report(self, batch_id: str, digest: str, html: bytes) -> None:
        """Keep a finished batch's report, only while the batch exists. A write that fails is logged,
        never raised: the caller serves ``html``."""
        key = f"batch/{batch_id}/report-{digest}.html"
        try:
            self.blobs.put(key, html)
            if not self.redis.exists(self.batch_key(batch_id)):
                self.blobs.delete(f"batch/{batch_id}")
        except OSError as e:
            log.warning("report %s not cached (served all the same): %s", key, e)

    # ------------------------------------------------------------ cache

    def cached(self, name: str, key: str) -> dict | None:
        raw = self.redis.get(self.cache_key(name, key))
        return json.loads(raw) if raw is not None else None

    def put_cached(self, name: str, key: str, value: dict) -> None:
        self.redis.set(self.cache_key(name, key), json.dumps(value))
