"""The service's own keys: task records, small results and indexes in Redis; bulk data in the blob store.

A *task* is one unit of work run by a worker: a scenario (``kind="scenario"``) or an applicability-domain
analysis (``kind="domain"``). Its id is the fingerprint of its normalised request, so identical requests
share one record and one result. Redis keys (``P`` is ``Settings.key_prefix``), none with an expiry but the
deferred analyses' (``service.deferred``)::

    P:{kind}:{id}             hash   the record (see ``Record``)
    P:{kind}:{id}:result      string result document, JSON, without the bulk PSD arrays
    P:{kind}:{id}:doc         string the serialised status document of a finished or failed record,
                                     written on its first poll (so later polls are one GET)
    P:pending                 set    "kind:id" of every record not yet finished or failed
    P:timeseries              zset   "kind:id" of finished records whose time series are kept, by finish time
    P:batch:{id}              hash   title, created_at, total
    P:batch:{id}:ids          list   scenario ids in submission order
    P:{kind}:{id}:owners      set    owner names that submitted the object (``kind`` also ``batch``)
    P:owner:{owner}:index:{kind}  zset  "kind:id" of the objects of a kind the owner holds, by claim time
    P:owner:{owner}:reserved  zset   "kind:id" of the owner's unfinished tasks (``app.quota``), by reservation
    P:cache:{name}:{key}      string cached synchronous analyses (deterministic, small; some expire)
    P:deferred:{name}:pending:{key}  string  the job id filling that entry (``service.deferred``; expires)
    P:deferred:{name}:failed:{key}   string  why it could not be filled, a problem document (expires)

Blob store keys (``service.storage.blobs``; one folder per finished run, ``{token}`` unique to the job run that wrote
it and named in the record's ``blobs`` field)::

    {kind}/{id}/{token}/timeseries/{model}.npz   NumPy arrays (``TimeSeries.to_npz_bytes``)
    {kind}/{id}/{token}/psd.json                 {model: Welch PSD}, the arrays taken out of the result
    {kind}/{id}/{token}/figures/{name}.{fmt}     rendered figures, cached on first request
    batch/{id}/report-{digest}.html              HTML report of a finished batch

A worker writes its blobs *before* the record says finished, into a folder no other run writes, so a
reader never finds a finished record without its blobs, and a run that is refused (record deleted or
superseded) removes only its own folder. Folders no record names (a worker killed between writing and
finishing, an API killed between deleting the record and its blobs) are removed by ``sweep_blobs``.

Every write a worker makes goes through a Lua script that first checks that the record still exists and
still names the writing job, so a deleted record is never recreated and a superseded job (one taken as
lost and replaced) never overwrites its successor.

``Storage`` is assembled from ``storage_base`` (connection, keys, scripts), ``storage_data`` (results, blobs,
batches, cached analyses) and ``storage_maintenance`` (retention, orphans); the record types are in
``storage_records``, the Lua scripts in ``storage_scripts``, the status-document cache in ``storage_cache``.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, cast

from redis import Redis

from service.storage import scripts as lua
from service.storage.blobs import BlobStore
from service.storage.cache import DocCache
from service.storage.data import ResultsAndBatches
from service.storage.maintenance import Maintenance
from service.storage.owners import Owners
from service.storage.records import (
    LIGHT_FIELDS,
    TERMINAL,
    Batch,
    FailureKind,
    NewTask,
    Record,
    TaskStatus,
    job_id_for,
    new_blob_token,
    reply_text,
    split_psd,
    token_age_s,
)

if TYPE_CHECKING:
    from redis.asyncio import Redis as AsyncRedis
    from redis.client import Pipeline
    from redis.commands.core import AsyncScript

log = logging.getLogger(__name__)

# the names other modules import from here
__all__ = ["LIGHT_FIELDS", "TERMINAL", "Batch", "DocCache", "FailureKind", "NewTask", "Record", "Storage",
           "TaskStatus", "job_id_for", "new_blob_token", "split_psd", "token_age_s"]


class Storage(ResultsAndBatches, Maintenance, Owners):
    """Typed access to the service's keys on one Redis connection (``decode_responses=False``) and to
    its blob store (``RAILDYN_BLOB_URL``'s when not given).

    An asyncio client on the same Redis (``attach_async``, done by the API on start-up, in its event loop)
    serves the status poll (``doc``, ``get_with_result_async``, ``put_doc``) without a thread hop; the
    rest is synchronous.
    """

    def __init__(self, redis: Redis, prefix: str = "raildyn", blobs: BlobStore | None = None) -> None:
        super().__init__(redis, prefix, blobs)
        self.doc_cache = DocCache()
        self.aredis: AsyncRedis | None = None
        self._put_doc: AsyncScript | None = None

    def attach_async(self, aredis: AsyncRedis) -> None:
        self.aredis = aredis
        self._put_doc = aredis.register_script(lua.PUT_DOC)

    async def detach_async(self) -> None:
        self.doc_cache.reset(live=False)
        self.owner_cache.reset(live=False)
        if self.aredis is not None:
            aredis, self.aredis, self._put_doc = self.aredis, None, None
            await aredis.aclose()

    async def follow_invalidations(self, url: str) -> None:
        """Keep ``doc_cache`` in step with every process's writes: evict what the invalidation channel
        names; while not subscribed (Redis down, reconnecting) the cache is empty and unused. Runs until
        cancelled."""
        from redis.asyncio import Redis as AsyncRedis

        warned = False
        while True:
            conn = AsyncRedis.from_url(url, socket_connect_timeout=2, socket_timeout=None, health_check_interval=5)
            try:
                async with conn.pubsub() as ps:
                    await ps.subscribe(self.invalidation_channel)
                    while True:
                        msg = await ps.get_message(timeout=5.0)
                        if msg is None:
                            continue
                        if msg["type"] == "subscribe":
                            self.doc_cache.reset(live=True)  # nothing missed from here on
                            self.owner_cache.reset(live=True)
                            warned = False
                        elif msg["type"] == "message":
                            self.doc_cache.evict(msg["data"].decode())
                            self.owner_cache.evict(msg["data"].decode())
            except asyncio.CancelledError:
                raise
            except Exception as e:  # Redis unreachable or restarted: invalidations may have been missed
                if not warned:
                    log.warning("status cache off until Redis answers again: %s", e)
                    warned = True
            finally:
                self.doc_cache.reset(live=False)
                self.owner_cache.reset(live=False)
                await conn.aclose()
            await asyncio.sleep(1.0)

    # ------------------------------------------------------------ records

    def create(self, tasks: list[NewTask]) -> list[bool]:
        """Create each record unless one with its id exists; True where created. One round trip."""
        now = repr(time.time())
        shared = {"status": TaskStatus.QUEUED.value, "attempts": "1", "created_at": now, "enqueued_at": now,
                  "progress": "0"}
        head = [self.prefix, str(len(shared))] + [x for kv in shared.items() for x in kv]
        pipe = self.redis.pipeline(transaction=False)
        for k in range(0, len(tasks), 1000):  # a script call of 1000 records keeps Redis responsive
            args = list(head)
            for t in tasks[k:k + 1000]:
                args += [t.kind, t.id, t.request, t.job_id or job_id_for(t.kind, t.id, 1), t.queue, str(t.timeout_s)]
            self._create_many(keys=[self.pending_key], args=args, client=pipe)
        return [bool(x) for part in pipe.execute() for x in part]

    def get(self, kind: str, task_id: str) -> Record | None:
        h = self.redis.hgetall(self.key(kind, task_id))
        return Record.from_hash(h) if h else None

    def get_with_result(self, kind: str, task_id: str) -> tuple[Record | None, bytes | None]:
        """The record and its raw result JSON (None until finished), in one round trip."""
        pipe = self.redis.pipeline(transaction=False)
        pipe.hgetall(self.key(kind, task_id))
        pipe.get(self.key(kind, task_id, "result"))
        h, raw = pipe.execute()
        return (Record.from_hash(h) if h else None), raw

    def get_many(self, kind: str, task_ids: list[str], light: bool = False) -> list[Record | None]:
        """Records in one round trip; ``light``: without their requests (``LIGHT_FIELDS`` only)."""
        pipe = self.redis.pipeline(transaction=False)
        for i in task_ids:
            if light:
                pipe.hmget(self.key(kind, i), LIGHT_FIELDS)
            else:
                pipe.hgetall(self.key(kind, i))
        out = []
        for h in pipe.execute():
            if light:
                h = {f.encode(): v for f, v in zip(LIGHT_FIELDS, h, strict=True) if v is not None}
            out.append(Record.from_hash(h) if h else None)
        return out

    def pending(self) -> list[tuple[str, str]]:
        """(kind, id) of every record not finished or failed."""
        out = []
        for m in self.redis.smembers(self.pending_key):
            kind, _, task_id = reply_text(m).partition(":")
            out.append((kind, task_id))
        return out

    def forget_pending(self, members: list[str]) -> None:
        if members:
            self.redis.srem(self.pending_key, *members)

    def delete(self, kind: str, task_id: str) -> bool:
        """Remove a record and all its data, blobs included; False if there was none.

        Redis first: once the record is gone no run can finish into it, so the blobs removed next are
        not written again (a run refused at finish removes its own folder).
        """
        pipe = self.redis.pipeline()
        pipe.delete(self.key(kind, task_id))
        pipe.delete(self.key(kind, task_id, "result"), self.key(kind, task_id, "doc"))
        pipe.srem(self.pending_key, f"{kind}:{task_id}")
        pipe.zrem(self.timeseries_key, f"{kind}:{task_id}")
        pipe.publish(self.invalidation_channel, f"{kind}:{task_id}")
        existed = bool(pipe.execute()[0])
        self.doc_cache.evict(f"{kind}:{task_id}")  # this process at once; the others by the message
        self.owner_cache.evict(f"{kind}:{task_id}")
        self.blobs.delete(f"{kind}/{task_id}")
        return existed

    # ------------------------------------------------------------ status documents (async, hot path)

    def _async(self) -> AsyncRedis:
        if self.aredis is None:
            raise RuntimeError("Storage.attach_async() was not called")
        return self.aredis

    async def doc(self, kind: str, task_id: str) -> bytes | None:
        """The cached status document of a finished or failed record (None: build it)."""
        return cast("bytes | None", await self._async().get(self.key(kind, task_id, "doc")))

    async def get_with_result_async(self, kind: str, task_id: str) -> tuple[Record | None, bytes | None]:
        async with self._async().pipeline(transaction=False) as pipe:
            pipe.hgetall(self.key(kind, task_id))
            pipe.get(self.key(kind, task_id, "result"))
            h, raw = await pipe.execute()
        return (Record.from_hash(h) if h else None), raw

    async def put_doc(self, rec: Record, doc: bytes) -> bool:
        """Cache the status document of a terminal record, unless the record changed meanwhile."""
        if not rec.terminal or rec.finished_at is None:
            return False
        if self._put_doc is None:
            raise RuntimeError("Storage.attach_async() was not called")
        return bool(await self._put_doc(keys=[self.key(rec.kind, rec.id), self.key(rec.kind, rec.id, "doc")],
                                        args=[rec.status.value, repr(rec.finished_at), doc]))

    # ------------------------------------------------------------ worker side

    def claim(self, kind: str, task_id: str, job_id: str) -> tuple[str, str | None]:
        """Mark the record started by ``job_id``: ("ok", request JSON), or ("missing"|"superseded"|"done",
        None) when the job has nothing to do."""
        r = self._claim(keys=[self.key(kind, task_id)], args=[job_id, repr(time.time())])
        state = r[0].decode()
        return state, (r[1].decode() if state == "ok" else None)

    def claim_many(self, kind: str, task_ids: Sequence[str], job_id: str) -> list[tuple[str, str | None]]:
        """``claim`` of several records for one job, in one round trip."""
        pipe = self.redis.pipeline(transaction=False)
        now = repr(time.time())
        for task_id in task_ids:
            self._claim(keys=[self.key(kind, task_id)], args=[job_id, now], client=pipe)
        out: list[tuple[str, str | None]] = []
        for r in pipe.execute():
            state = r[0].decode()
            out.append((state, r[1].decode() if state == "ok" else None))
        return out

    def beat(self, kind: str, task_id: str, job_id: str, progress: float | None = None) -> bool:
        """Heartbeat (and progress, a fraction 0-1) of a running job; False if it no longer owns the record."""
        p = "" if progress is None else repr(min(max(float(progress), 0.0), 1.0))
        return bool(self._beat(keys=[self.key(kind, task_id)], args=[job_id, repr(time.time()), p]))

    def finish(self, kind: str, task_id: str, job_id: str, result_json: str,
               blobs: dict[str, bytes] | None = None) -> bool:
        """Store the outcome of a run and mark the record finished; False if the job no longer owns it.

        ``blobs`` are the time series by model (.npz). They, and the PSD arrays taken out of a scenario
        result, go to a blob folder of this run's own, written completely before the record says
        finished; the result left for Redis is small. A refused run removes its folder again.
        """
        result_json, files = self.run_files(kind, result_json, blobs)
        token = new_blob_token() if files else ""
        folder = f"{kind}/{task_id}/{token}"
        try:
            for name, data in files.items():
                self.blobs.put(f"{folder}/{name}", data)
            ok = self.mark_finished(kind, task_id, job_id, result_json, token)
        except BaseException:
            if token:
                self.blobs.delete(folder)
            raise
        if not ok and token:
            self.blobs.delete(folder)
        return ok

    @staticmethod
    def run_files(kind: str, result_json: str, blobs: dict[str, bytes] | None,
                  psd_json: bytes | None = None) -> tuple[str, dict[str, bytes]]:
        """(the result left for Redis, the run's blob files by name in its folder). ``psd_json``: the result
        was split already (``split_psd_of``), these are its PSDs."""
        files: dict[str, bytes] = {f"timeseries/{name}.npz": data for name, data in (blobs or {}).items()}
        if psd_json is not None:
            files["psd.json"] = psd_json
        elif kind == "scenario":
            result_json, psd = split_psd(result_json)
            if psd:
                files["psd.json"] = json.dumps(psd, separators=(",", ":")).encode()
        return result_json, files

    def mark_finished(self, kind: str, task_id: str, job_id: str, result_json: str, token: str) -> bool:
        """Mark the record finished with the run whose blobs are (durably) in folder ``token``; False if the
        job no longer owns it."""
        keys = [self.key(kind, task_id), self.pending_key, self.key(kind, task_id, "result"),
                self.key(kind, task_id, "doc"), self.timeseries_key]
        return bool(self._finish(keys=keys, args=[job_id, f"{kind}:{task_id}", repr(time.time()), result_json,
                                                  token, self.invalidation_channel, self.prefix]))

    def mark_finished_many(self, kind: str, job_id: str, runs: Sequence[tuple[str, str, str]],
                           also: Callable[[Pipeline], None] | None = None) -> list[bool]:
        """``mark_finished`` of several runs of one job, (task id, result JSON, token) each, in one round trip;
        ``also`` adds commands to the same pipeline (a chunk's metrics). Sent again (a commit cut short and
        resumed), it finishes the same runs again with the same data: the script checks only the job."""
        pipe = self.redis.pipeline(transaction=False)
        for task_id, result_json, token in runs:
            keys = [self.key(kind, task_id), self.pending_key, self.key(kind, task_id, "result"),
                    self.key(kind, task_id, "doc"), self.timeseries_key]
            self._finish(keys=keys, args=[job_id, f"{kind}:{task_id}", repr(time.time()), result_json, token,
                                          self.invalidation_channel, self.prefix], client=pipe)
        if also is not None:
            also(pipe)
        replies = pipe.execute(raise_on_error=False)
        for r in replies[:len(runs)]:  # a failed finish is the caller's business; a failed metric is not
            if isinstance(r, Exception):
                raise r
        return [bool(r) for r in replies[:len(runs)]]

    def fail(self, kind: str, task_id: str, reason: str, job_id: str = "", *,
             failure_kind: FailureKind | None = None, failure_t_s: float | None = None) -> bool:
        """Mark failed with a readable reason (only if ``job_id`` still owns it, when given) and, when
        known, the failure's kind and simulated time."""
        fk = "" if failure_kind is None else failure_kind.value
        ft = "" if failure_t_s is None else repr(float(failure_t_s))
        failed = bool(self._fail(keys=[self.key(kind, task_id), self.pending_key, self.key(kind, task_id, "doc")],
                                 args=[job_id, f"{kind}:{task_id}", repr(time.time()), reason,
                                       self.invalidation_channel, fk, ft, self.prefix]))
        self.doc_cache.evict(f"{kind}:{task_id}")
        return failed

    def replace_job(self, rec: Record, reason: str) -> str | None:
        """Point the record at a new job id (the next attempt) if ``rec.job_id`` is still current.

        Returns the new job id for the caller to enqueue, or None if another caller won or the record
        has meanwhile finished.
        """
        new = job_id_for(rec.kind, rec.id, rec.attempts + 1)
        ok = self._replace_job(keys=[self.key(rec.kind, rec.id)],
                               args=[rec.job_id, new, repr(time.time()), reason])
        return new if ok else None
