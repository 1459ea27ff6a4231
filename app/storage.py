"""The service's own keys: task records, small results and indexes in Redis; bulk data in the blob store.

A *task* is one unit of work run by a worker: a scenario (``kind="scenario"``) or an applicability-domain
analysis (``kind="domain"``). Its id is the fingerprint of its normalised request, so identical requests
share one record and one result. Redis keys (``P`` is ``Settings.key_prefix``), none with an expiry::

    P:{kind}:{id}             hash   the record (see ``Record``)
    P:{kind}:{id}:result      string result document, JSON, without the bulk PSD arrays
    P:{kind}:{id}:doc         string the serialised status document of a finished or failed record,
                                     written on its first poll (so later polls are one GET)
    P:pending                 set    "kind:id" of every record not yet finished or failed
    P:timeseries              zset   "kind:id" of finished records whose time series are kept, by finish time
    P:batch:{id}              hash   title, created_at, total
    P:batch:{id}:ids          list   scenario ids in submission order
    P:cache:{name}:{key}      string cached direct-call analyses (deterministic, small)

Blob store keys (``app.blobs``; one folder per finished run, ``{token}`` unique to the job run that wrote
it and named in the record's ``blobs`` field)::

    {kind}/{id}/{token}/timeseries/{model}.npz   compressed NumPy arrays (``TimeSeries.to_npz_bytes``)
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
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
import uuid
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, cast

from redis import Redis

from .blobs import BlobStore, open_blob_store

if TYPE_CHECKING:
    from redis.asyncio import Redis as AsyncRedis
    from redis.commands.core import AsyncScript

log = logging.getLogger(__name__)


class Status(StrEnum):
    """Life cycle of a task record, as shown by the API."""

    QUEUED = "queued"
    STARTED = "started"
    FINISHED = "finished"
    FAILED = "failed"


TERMINAL = frozenset({Status.FINISHED, Status.FAILED})

# KEYS: record, pending. ARGV: pending member, then field/value pairs of the new record.
_CREATE = """
if redis.call('EXISTS', KEYS[1]) == 1 then return 0 end
redis.call('HSET', KEYS[1], unpack(ARGV, 2))
redis.call('SADD', KEYS[2], ARGV[1])
return 1
"""

# KEYS: record. ARGV: job id, now. Returns {state, request}.
_CLAIM = """
local f = redis.call('HMGET', KEYS[1], 'job_id', 'status', 'request')
if not f[1] then return {'missing'} end
if f[1] ~= ARGV[1] then return {'superseded'} end
if f[2] == 'finished' or f[2] == 'failed' then return {'done'} end
redis.call('HSET', KEYS[1], 'status', 'started', 'started_at', ARGV[2], 'heartbeat_at', ARGV[2],
           'progress', '0')
return {'ok', f[3]}
"""

# KEYS: record. ARGV: job id, now, progress ('' to leave it).
_BEAT = """
if redis.call('HGET', KEYS[1], 'job_id') ~= ARGV[1] then return 0 end
redis.call('HSET', KEYS[1], 'heartbeat_at', ARGV[2])
if ARGV[3] ~= '' then redis.call('HSET', KEYS[1], 'progress', ARGV[3]) end
return 1
"""

# KEYS: record, pending, result, doc, timeseries index. ARGV: job id, pending member, now, result JSON,
# blob token ('' when the run stored no blobs), invalidation channel.
_FINISH = """
if redis.call('HGET', KEYS[1], 'job_id') ~= ARGV[1] then return 0 end
redis.call('SET', KEYS[3], ARGV[4])
redis.call('HSET', KEYS[1], 'status', 'finished', 'finished_at', ARGV[3], 'progress', '1')
redis.call('HDEL', KEYS[1], 'error', 'timeseries_dropped_at')
if ARGV[5] ~= '' then
  redis.call('HSET', KEYS[1], 'blobs', ARGV[5])
  redis.call('ZADD', KEYS[5], ARGV[3], ARGV[2])
else
  redis.call('HDEL', KEYS[1], 'blobs')
end
redis.call('SREM', KEYS[2], ARGV[2])
redis.call('DEL', KEYS[4])
redis.call('PUBLISH', ARGV[6], ARGV[2])
return 1
"""

# KEYS: record, doc. ARGV: status, finished_at, document. Cache the document only if the record is
# still in the state it was built from (a delete, resubmission or late finish changes finished_at).
_PUT_DOC = """
local f = redis.call('HMGET', KEYS[1], 'status', 'finished_at')
if f[1] ~= ARGV[1] or f[2] ~= ARGV[2] then return 0 end
redis.call('SET', KEYS[2], ARGV[3])
return 1
"""

# KEYS: record, timeseries index. ARGV: member, blob token, now. Mark dropped if still that run's blobs.
_DROPPED = """
redis.call('ZREM', KEYS[2], ARGV[1])
if redis.call('HGET', KEYS[1], 'blobs') ~= ARGV[2] then return 0 end
redis.call('HSET', KEYS[1], 'timeseries_dropped_at', ARGV[3])
return 1
"""

# KEYS: record, pending, doc. ARGV: job id ('' for whichever job), pending member, now, reason, channel.
_FAIL = """
local job_id = redis.call('HGET', KEYS[1], 'job_id')
if not job_id then return 0 end
if ARGV[1] ~= '' and job_id ~= ARGV[1] then return 0 end
redis.call('HSET', KEYS[1], 'status', 'failed', 'finished_at', ARGV[3], 'error', ARGV[4])
redis.call('SREM', KEYS[2], ARGV[2])
redis.call('DEL', KEYS[3])
redis.call('PUBLISH', ARGV[5], ARGV[2])
return 1
"""

# KEYS: batch hash, batch id list. ARGV: created_at, title, then the scenario ids.
_CREATE_BATCH = """
if redis.call('EXISTS', KEYS[1]) == 1 then return 0 end
redis.call('HSET', KEYS[1], 'created_at', ARGV[1], 'title', ARGV[2], 'total', #ARGV - 2)
redis.call('DEL', KEYS[2])
for i = 3, #ARGV, 1000 do
  redis.call('RPUSH', KEYS[2], unpack(ARGV, i, math.min(i + 999, #ARGV)))
end
return 1
"""

# KEYS: record. ARGV: expected current job id, new job id, now, reason. Only one caller wins.
_REPLACE_JOB = """
local f = redis.call('HMGET', KEYS[1], 'job_id', 'status')
if f[1] ~= ARGV[1] then return 0 end
if f[2] == 'finished' or f[2] == 'failed' then return 0 end
redis.call('HSET', KEYS[1], 'job_id', ARGV[2], 'status', 'queued', 'enqueued_at', ARGV[3],
           'progress', '0', 'requeue_reason', ARGV[4])
redis.call('HDEL', KEYS[1], 'heartbeat_at', 'started_at')
redis.call('HINCRBY', KEYS[1], 'attempts', 1)
return 1
"""


def job_id_for(kind: str, task_id: str, attempt: int) -> str:
    """RQ job id of the ``attempt``-th job (1-based) enqueued for a task."""
    return f"{kind}-{task_id}-{attempt}"


@dataclass(frozen=True)
class Record:
    """One task record as stored in ``P:{kind}:{id}``; times are Unix seconds."""

    kind: str
    id: str
    status: Status
    request: str
    job_id: str
    queue: str
    timeout_s: int
    attempts: int
    created_at: float
    enqueued_at: float
    progress: float = 0.0
    started_at: float | None = None
    heartbeat_at: float | None = None
    finished_at: float | None = None
    error: str | None = None
    requeue_reason: str | None = None
    blobs: str | None = None
    timeseries_dropped_at: float | None = None

    @property
    def member(self) -> str:
        return f"{self.kind}:{self.id}"

    @property
    def terminal(self) -> bool:
        return self.status in TERMINAL

    @property
    def blob_folder(self) -> str | None:
        """Blob store folder of this record's run (None when it stored no blobs)."""
        return f"{self.kind}/{self.id}/{self.blobs}" if self.blobs else None

    @classmethod
    def from_hash(cls, h: dict[bytes, bytes] | dict[bytes | str, bytes | str]) -> Record:
        """From HGETALL, or from HMGET of ``LIGHT_FIELDS`` (then ``request`` is empty)."""
        s = {_text(k): _text(v) for k, v in h.items()}

        def opt(name: str) -> float | None:
            return float(s[name]) if s.get(name) else None

        return cls(
            kind=s["kind"], id=s["id"], status=Status(s["status"]), request=s.get("request", ""),
            job_id=s["job_id"], queue=s["queue"], timeout_s=int(s["timeout_s"]),
            attempts=int(s["attempts"]), created_at=float(s["created_at"]),
            enqueued_at=float(s["enqueued_at"]), progress=float(s.get("progress") or 0.0),
            started_at=opt("started_at"), heartbeat_at=opt("heartbeat_at"), finished_at=opt("finished_at"),
            error=s.get("error") or None, requeue_reason=s.get("requeue_reason") or None,
            blobs=s.get("blobs") or None, timeseries_dropped_at=opt("timeseries_dropped_at"),
        )


def _text(v: bytes | str) -> str:
    """A Redis reply as text (the clients here do not decode, so it is bytes; str is passed through)."""
    return v.decode() if isinstance(v, bytes) else v


#: Every record field but the request: what a batch poll needs of each of its thousands of records.
LIGHT_FIELDS = ("kind", "id", "status", "job_id", "queue", "timeout_s", "attempts", "created_at", "enqueued_at",
                "progress", "started_at", "heartbeat_at", "finished_at", "error", "requeue_reason", "blobs",
                "timeseries_dropped_at")


def new_blob_token() -> str:
    """Name of one run's blob folder: its creation time (ms, hex, for the orphan sweep's grace) and a
    random part (no two runs share a folder)."""
    return f"{int(time.time() * 1000):x}-{uuid.uuid4().hex[:12]}"


def token_age_s(token: str, now: float) -> float:
    """Age of a blob folder from its name; infinite for a name this module did not make."""
    try:
        return now - int(token.split("-", 1)[0], 16) / 1000
    except ValueError:
        return float("inf")


def split_psd(result_json: str) -> tuple[str, dict[str, dict]]:
    """A scenario result without its PSD arrays (``psd`` left null), and the PSDs by model."""
    doc = json.loads(result_json)
    psd = {}
    for name, model in (doc.get("models") or {}).items():
        if isinstance(model, dict) and model.get("psd") is not None:
            psd[name] = model["psd"]
            model["psd"] = None
    return json.dumps(doc, separators=(",", ":")), psd


@dataclass(frozen=True)
class NewTask:
    """A task to create: its id, normalised request JSON, the queue and job timeout of its job."""

    kind: str
    id: str
    request: str
    queue: str
    timeout_s: int


@dataclass(frozen=True)
class Batch:
    id: str
    title: str
    created_at: float
    scenario_ids: list[str]



class DocCache:
    """Serialised status documents of finished and failed records in this API process's memory, least
    recently used first out beyond ``max_bytes``.

    Correct across processes because it is used only while subscribed to the invalidation channel
    (``Storage.follow_invalidations``), which every change of a terminal record is published on, and
    because a document read before an eviction is never inserted after it (``token``/``put``).
    """

    def __init__(self, max_bytes: int = 64 * 1024 * 1024) -> None:
        self.max_bytes = max_bytes
        self.live = False
        self._gen = 0
        self._docs: OrderedDict[str, bytes] = OrderedDict()
        self._bytes = 0

    def get(self, member: str) -> bytes | None:
        doc = self._docs.get(member) if self.live else None
        if doc is not None:
            self._docs.move_to_end(member)
        return doc

    def token(self) -> int:
        """Take before reading a document from Redis; hand to ``put``."""
        return self._gen

    def put(self, member: str, doc: bytes, token: int) -> None:
        if not self.live or token != self._gen or len(doc) > self.max_bytes:
            return  # an eviction (or a reconnect) came in between: the document may be stale
        old = self._docs.pop(member, None)
        self._bytes += len(doc) - (len(old) if old is not None else 0)
        self._docs[member] = doc
        while self._bytes > self.max_bytes:
            self._bytes -= len(self._docs.popitem(last=False)[1])

    def evict(self, member: str) -> None:
        self._gen += 1
        old = self._docs.pop(member, None)
        if old is not None:
            self._bytes -= len(old)

    def reset(self, live: bool) -> None:
        self._gen += 1
        self._docs.clear()
        self._bytes = 0
        self.live = live

    def __len__(self) -> int:
        return len(self._docs)


class Storage:
    """Typed access to the service's keys on one Redis connection (``decode_responses=False``) and to
    its blob store (``RAILDYN_BLOB_URL``'s when not given).

    An asyncio client on the same Redis (``attach_async``, done by the API on start-up, in its event loop)
    serves the status poll (``doc``, ``get_with_result_async``, ``put_doc``) without a thread hop; the
    rest is synchronous.
    """

    def __init__(self, redis: Redis, prefix: str = "raildyn", blobs: BlobStore | None = None) -> None:
        if blobs is None:
            from .core.config import get_settings

            blobs = open_blob_store(get_settings().blob_url)
        self.redis = redis
        self.prefix = prefix
        self.blobs = blobs
        self.doc_cache = DocCache()
        self.aredis: AsyncRedis | None = None
        self._put_doc: AsyncScript | None = None
        self._create = redis.register_script(_CREATE)
        self._claim = redis.register_script(_CLAIM)
        self._beat = redis.register_script(_BEAT)
        self._finish = redis.register_script(_FINISH)
        self._fail = redis.register_script(_FAIL)
        self._replace_job = redis.register_script(_REPLACE_JOB)
        self._create_batch = redis.register_script(_CREATE_BATCH)
        self._dropped = redis.register_script(_DROPPED)

    def attach_async(self, aredis: AsyncRedis) -> None:
        self.aredis = aredis
        self._put_doc = aredis.register_script(_PUT_DOC)

    async def detach_async(self) -> None:
        self.doc_cache.reset(live=False)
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
                            warned = False
                        elif msg["type"] == "message":
                            self.doc_cache.evict(msg["data"].decode())
            except asyncio.CancelledError:
                raise
            except Exception as e:  # Redis unreachable or restarted: invalidations may have been missed
                if not warned:
                    log.warning("status cache off until Redis answers again: %s", e)
                    warned = True
            finally:
                self.doc_cache.reset(live=False)
                await conn.aclose()
            await asyncio.sleep(1.0)

    # ------------------------------------------------------------ keys

    def key(self, kind: str, task_id: str, part: str = "") -> str:
        return f"{self.prefix}:{kind}:{task_id}" + (f":{part}" if part else "")

    @property
    def pending_key(self) -> str:
        return f"{self.prefix}:pending"

    @property
    def timeseries_key(self) -> str:
        return f"{self.prefix}:timeseries"

    @property
    def invalidation_channel(self) -> str:
        """Pub/sub channel naming each record whose terminal status document changed or went."""
        return f"{self.prefix}:invalidate"

    def batch_key(self, batch_id: str, part: str = "") -> str:
        return f"{self.prefix}:batch:{batch_id}" + (f":{part}" if part else "")

    def cache_key(self, name: str, key: str) -> str:
        return f"{self.prefix}:cache:{name}:{key}"

    # ------------------------------------------------------------ records

    def create(self, tasks: list[NewTask]) -> list[bool]:
        """Create each record unless one with its id exists; True where created. One round trip."""
        now = repr(time.time())
        pipe = self.redis.pipeline(transaction=False)
        for t in tasks:
            fields = {
                "kind": t.kind, "id": t.id, "status": Status.QUEUED.value, "request": t.request,
                "job_id": job_id_for(t.kind, t.id, 1), "queue": t.queue, "timeout_s": str(t.timeout_s),
                "attempts": "1", "created_at": now, "enqueued_at": now, "progress": "0",
            }
            args = [f"{t.kind}:{t.id}"] + [x for kv in fields.items() for x in kv]
            self._create(keys=[self.key(t.kind, t.id), self.pending_key], args=args, client=pipe)
        return [bool(x) for x in pipe.execute()]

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
            kind, _, task_id = _text(m).partition(":")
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

    def beat(self, kind: str, task_id: str, job_id: str, progress: float | None = None) -> bool:
        """Heartbeat (and progress, a fraction 0-1) of a running job; False if it no longer owns the record."""
        p = "" if progress is None else repr(min(max(float(progress), 0.0), 1.0))
        return bool(self._beat(keys=[self.key(kind, task_id)], args=[job_id, repr(time.time()), p]))

    def finish(self, kind: str, task_id: str, job_id: str, result_json: str,
               blobs: dict[str, bytes] | None = None) -> bool:
        """Store the outcome of a run and mark the record finished; False if the job no longer owns it.

        ``blobs`` are compressed time series by model. They, and the PSD arrays taken out of a scenario
        result, go to a blob folder of this run's own, written completely before the record says
        finished; the result left for Redis is small. A refused run removes its folder again.
        """
        files: dict[str, bytes] = {f"timeseries/{name}.npz": data for name, data in (blobs or {}).items()}
        if kind == "scenario":
            result_json, psd = split_psd(result_json)
            if psd:
                files["psd.json"] = json.dumps(psd, separators=(",", ":")).encode()
        token = new_blob_token() if files else ""
        folder = f"{kind}/{task_id}/{token}"
        try:
            for name, data in files.items():
                self.blobs.put(f"{folder}/{name}", data)
            keys = [self.key(kind, task_id), self.pending_key, self.key(kind, task_id, "result"),
                    self.key(kind, task_id, "doc"), self.timeseries_key]
            ok = bool(self._finish(keys=keys, args=[job_id, f"{kind}:{task_id}", repr(time.time()), result_json,
                                                    token, self.invalidation_channel]))
        except BaseException:
            if token:
                self.blobs.delete(folder)
            raise
        if not ok and token:
            self.blobs.delete(folder)
        return ok

    def fail(self, kind: str, task_id: str, reason: str, job_id: str = "") -> bool:
        """Mark failed with a readable reason (only if ``job_id`` still owns it, when given)."""
        failed = bool(self._fail(keys=[self.key(kind, task_id), self.pending_key, self.key(kind, task_id, "doc")],
                                 args=[job_id, f"{kind}:{task_id}", repr(time.time()), reason,
                                       self.invalidation_channel]))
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

    # ------------------------------------------------------------ results and blobs

    def result(self, kind: str, task_id: str) -> dict | None:
        raw = self.redis.get(self.key(kind, task_id, "result"))
        return json.loads(raw) if raw is not None else None

    def results(self, kind: str, task_ids: list[str]) -> list[dict | None]:
        if not task_ids:
            return []
        raws = self.redis.mget([self.key(kind, i, "result") for i in task_ids])
        return [json.loads(r) if r is not None else None for r in raws]

    def timeseries_blob(self, rec: Record, model: str) -> bytes | None:
        """Compressed time series of one model's run (None: not run, or dropped by retention)."""
        return self.blobs.get(f"{rec.blob_folder}/timeseries/{model}.npz") if rec.blob_folder else None

    def psd(self, rec: Record) -> dict[str, dict]:
        """The PSDs of a finished scenario by model (empty when it has none)."""
        raw = self.blobs.get(f"{rec.blob_folder}/psd.json") if rec.blob_folder else None
        return json.loads(raw) if raw else {}

    def figure(self, rec: Record, name: str) -> bytes | None:
        return self.blobs.get(f"{rec.blob_folder}/figures/{name}") if rec.blob_folder else None

    def put_figure(self, rec: Record, name: str, data: bytes) -> None:
        """Cache a rendered figure in the record's blob folder, only while the record still names it."""
        if not rec.blob_folder:
            return
        key = f"{rec.blob_folder}/figures/{name}"
        self.blobs.put(key, data)
        if self.redis.hget(self.key(rec.kind, rec.id), "blobs") != (rec.blobs or "").encode():
            self.blobs.delete(key)  # deleted or re-run meanwhile: leave no orphan

    # ------------------------------------------------------------ retention and orphans

    def drop_timeseries(self, older_than_s: float, now: float | None = None, limit: int = 1000) -> int:
        """Remove the time series and figures of runs finished more than ``older_than_s`` ago, keeping
        their results, verdicts and PSDs; returns how many runs lost them."""
        now = time.time() if now is None else now
        # without withscores: a list of members (bytes, the client does not decode)
        members = cast("list[bytes]", self.redis.zrangebyscore(self.timeseries_key, "-inf", now - older_than_s,
                                                               start=0, num=limit))
        dropped = 0
        for m in members:
            kind, _, task_id = m.decode().partition(":")
            token = cast("bytes | None", self.redis.hget(self.key(kind, task_id), "blobs"))
            if token:
                folder = f"{kind}/{task_id}/{token.decode()}"
                self.blobs.delete(f"{folder}/timeseries")
                self.blobs.delete(f"{folder}/figures")
            dropped += self._dropped(keys=[self.key(kind, task_id), self.timeseries_key],
                                     args=[m, token or b"", repr(now)])
        return dropped

    def sweep_blobs(self, grace_s: float, kinds: tuple[str, ...] = ("scenario", "domain")) -> int:
        """Remove blob folders no record names (older than ``grace_s``, so a run between writing its
        blobs and finishing is never touched), reports of batches that are gone, and temporary files of
        interrupted writes; returns how many entries were removed."""
        now, removed = time.time(), 0
        for kind in kinds:
            ids = self.blobs.children(kind)
            for chunk in _chunks(ids, 500):
                pipe = self.redis.pipeline(transaction=False)
                for task_id in chunk:
                    pipe.hget(self.key(kind, task_id), "blobs")
                for task_id, current in zip(chunk, pipe.execute(), strict=True):
                    current = current.decode() if current else None
                    for token in self.blobs.children(f"{kind}/{task_id}"):
                        if token != current and token_age_s(token, now) > grace_s:
                            self.blobs.delete(f"{kind}/{task_id}/{token}")
                            removed += 1
                    self.blobs.prune(f"{kind}/{task_id}")
        for batch_id in self.blobs.children("batch"):
            if not self.redis.exists(self.batch_key(batch_id)):
                self.blobs.delete(f"batch/{batch_id}")
                removed += 1
        return removed + self.blobs.sweep_tmp(grace_s)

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
        return self.blobs.get(f"batch/{batch_id}/report-{digest}.html")

    def put_report(self, batch_id: str, digest: str, html: bytes) -> None:
        """Keep a finished batch's report, only while the batch exists."""
        key = f"batch/{batch_id}/report-{digest}.html"
        self.blobs.put(key, html)
        if not self.redis.exists(self.batch_key(batch_id)):
            self.blobs.delete(f"batch/{batch_id}")

    # ------------------------------------------------------------ cache

    def cached(self, name: str, key: str) -> dict | None:
        raw = self.redis.get(self.cache_key(name, key))
        return json.loads(raw) if raw is not None else None

    def put_cached(self, name: str, key: str, value: dict) -> None:
        self.redis.set(self.cache_key(name, key), json.dumps(value))


def _chunks(xs: list, n: int) -> Iterator[list]:
    for i in range(0, len(xs), n):
        yield xs[i:i + n]
