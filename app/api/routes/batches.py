from __future__ import annotations

import asyncio
import contextlib
import json
import struct
import threading
import time
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated, Literal, cast

from fastapi import APIRouter, Body, Query, Request, Response
from fastapi.responses import HTMLResponse, StreamingResponse
from redis.exceptions import RedisError
from starlette.concurrency import run_in_threadpool

from app import examples, table
from app.api import listing
from app.api.common import WHOLE, location
from app.api.deps import SettingsDep, StoreDep, TasksDep
from app.api.listing import LimitQuery, OffsetQuery, OwnedPage, owned_page
from app.models import BatchAccepted, BatchCreate, BatchPublic, ResultRow, timestamp
from app.problems import responses
from app.quota import current_owner
from app.tasks import TaskQueue, batch_scenario_tasks
from raildyn_core.schema.scenario import fingerprint
from service.problems import ProblemError
from service.storage import Batch, Storage, TaskStatus
from service.storage import tracks as storage_tracks

router = APIRouter(prefix="/batches", tags=["batches"])


def batch_id_for(scenario_ids: list[str], title: str) -> str:
    """Batches are identified, like scenarios, by their content: the same list twice is one batch."""
    return fingerprint([title, scenario_ids])


@router.post("", status_code=202, response_model=BatchAccepted, responses=responses(413, 422, 503))
def submit_batch(
    body: Annotated[BatchCreate, Body(openapi_examples=examples.BATCHES)],
    request: Request, response: Response, tasks: TasksDep, settings: SettingsDep,
) -> BatchAccepted:
    """Store and queue many scenarios at once (a list, or a sweep expanded into the product of its
    lists). Scenarios already stored are shared, not run again."""
    scenarios = body.expanded()
    if len(scenarios) > settings.max_batch_size:
        raise ProblemError(413, f"scenarios: {len(scenarios)} scenarios exceed the batch limit of "
                                f"{settings.max_batch_size}; split the batch")
    source = "scenarios" if body.scenarios is not None else "sweep" if body.sweep is not None else "ensemble"
    originals = list(scenarios)  # resolve puts the stored samples in; the records keep the track_id
    used = storage_tracks.resolve(tasks.store, current_owner.get(), scenarios, listed=body.scenarios is not None)
    new_tasks = storage_tracks.by_reference(batch_scenario_tasks(
        scenarios, settings.batch_queue, settings, listed=body.scenarios is not None, source=source), originals, used)
    created = tasks.submit(new_tasks, chunked=True)
    ids = [t.id for t in new_tasks]
    storage_tracks.record_users(tasks.store, used, ids)
    batch = Batch(id=batch_id_for(ids, body.title), title=body.title, created_at=time.time(), scenario_ids=ids)
    if (owner := current_owner.get()) is not None:  # before the batch exists: it is never without owners
        tasks.store.claim_owner(owner, "batch", batch.id)
    tasks.store.put_batch(batch)
    response.headers["Location"] = location(request, "get_batch", batch_id=batch.id)
    # a resubmitted batch may share only finished scenarios: say what it is, not "queued"
    status = TaskStatus.QUEUED if all(created) else _state(tasks.store, tasks, batch, False)[0].status
    return BatchAccepted(id=batch.id, status=status, total=len(ids), new=sum(created), scenario_ids=ids)


@router.get("", response_model=OwnedPage, responses=responses(503))
def list_batches(store: StoreDep, offset: OffsetQuery = 0, limit: LimitQuery = listing.DEFAULT_LIMIT) -> OwnedPage:
    """Ids of the batches the calling API key submitted and has not deleted, oldest first."""
    return owned_page(store, "batch", offset, limit)


def _load(store: Storage, batch_id: str) -> Batch:
    """The batch; 404 when unknown or another key's (``service.storage.owners``)."""
    batch = store.get_batch(batch_id) if store.owns(current_owner.get(), "batch", batch_id) else None
    if batch is None:
        raise ProblemError(404, f"no batch with id {batch_id!r}")
    return batch


@dataclass
class Entry:
    """One scenario of a batch as the table and the report need it."""

    index: int
    scenario_id: str
    status: str
    scenario: dict | None
    result: dict | None
    error: str | None
    failure_kind: str | None = None

    def row(self) -> dict:
        return table.row(self.index, self.scenario_id, self.status, self.scenario, self.result, self.error,
                         failure_kind=self.failure_kind)


#: Rows of GET /batches/{id} by default, and the most one page may have.
DEFAULT_LIMIT = 100
MAX_LIMIT = 1000
#: Scenarios read from Redis per round trip while streaming a table.
CHUNK = 500


#: Counts a batch's records inside Redis, in one round trip: KEYS[1] the batch's id list, ARGV[1] the
#: prefix of a scenario record's key. Returns queued, started, finished, failed, deleted (no record) and
#: the summed progress (as text: Lua would truncate a number), over the list with its repeats.
COUNT_LUA = """
local ids = redis.call('LRANGE', KEYS[1], 0, -1)
local q, s, f, x, d, progress = 0, 0, 0, 0, 0, 0
for _, id in ipairs(ids) do
  local r = redis.call('HMGET', ARGV[1] .. id, 'status', 'progress')
  local st = r[1]
  if not st then d = d + 1; progress = progress + 1
  elseif st == 'finished' then f = f + 1; progress = progress + 1
  elseif st == 'failed' then x = x + 1; progress = progress + 1
  else
    if st == 'started' then s = s + 1 else q = q + 1 end
    progress = progress + (tonumber(r[2]) or 0)
  end
end
return {q, s, f, x, d, string.format('%.17g', progress)}
"""


def _state(store: Storage, tasks: TaskQueue, batch: Batch, with_results: bool, offset: int = 0,
           limit: int | None = None) -> tuple[BatchPublic, list[Entry]]:
    """The batch's counts and progress over all its scenarios, and the entries of rows ``offset`` to
    ``offset + limit - 1`` (none unless ``with_results``; all with ``limit=None``).

    The counts are taken inside Redis (``COUNT_LUA``: two fields of each record, no record crosses the
    network: about 1 ms for 2000). The page's unfinished records are reconciled with their jobs as on any
    read; the others by the API's sweep (``RAILDYN_SWEEP_INTERVAL_S``), not by every poll.
    """
    script = store.redis.register_script(COUNT_LUA)
    q, st, f, x, d, p = script(keys=[store.batch_key(batch.id, "ids")], args=[store.key("scenario", "")])
    counts = {"queued": int(q), "started": int(st), "finished": int(f), "failed": int(x), "deleted": int(d)}
    total = len(batch.scenario_ids)
    if counts["queued"] + counts["started"] == 0:
        status = TaskStatus.FINISHED
    elif counts["queued"] == total:
        status = TaskStatus.QUEUED
    else:
        status = TaskStatus.STARTED
    end = total if limit is None else min(total, offset + limit)
    entries = _entries(store, batch, offset, end, tasks) if with_results else []
    return BatchPublic(id=batch.id, title=batch.title, status=status, total=total,
                       progress=min(1.0, float(p) / total) if total else 1.0, created_at=timestamp(batch.created_at),
                       offset=offset, limit=(end - offset if limit is None else limit), **counts), entries


def _entries(store: Storage, batch: Batch, start: int, end: int, tasks: TaskQueue | None = None) -> list[Entry]:
    """Rows ``start`` to ``end - 1``: full records (with requests) and results, one round trip each; with
    ``tasks``, the unfinished records reconciled with their jobs first."""
    ids = batch.scenario_ids[start:end]
    unique = list(dict.fromkeys(ids))
    found = store.get_many("scenario", unique)
    if tasks is not None:
        found = tasks.reconcile(found)
    records = dict(zip(unique, found, strict=True))
    done = [i for i, rec in records.items() if rec is not None and rec.status == TaskStatus.FINISHED]
    results = dict(zip(done, store.results("scenario", done), strict=True))
    out = []
    for index, sid in enumerate(ids, start):
        rec = records[sid]
        out.append(Entry(index, sid, rec.status.value if rec is not None else "deleted",
                         json.loads(rec.request) if rec else None, results.get(sid), rec.error if rec else None,
                         rec.failure_kind if rec else None))
    return out


def _chunks(xs: list, n: int) -> Iterator[list]:
    for i in range(0, len(xs), n):
        yield xs[i:i + n]


def _rows(store: Storage, batch: Batch) -> Iterator[list[dict]]:
    """The whole table, CHUNK rows at a time (what the streamed results read)."""
    for start in range(0, len(batch.scenario_ids), CHUNK):
        yield [e.row() for e in _entries(store, batch, start, min(start + CHUNK, len(batch.scenario_ids)))]


def _status_body(store: Storage, tasks: TaskQueue, batch_id: str, include_results: bool, offset: int,
                 limit: int) -> bytes:
    state, entries = _state(store, tasks, _load(store, batch_id), include_results, offset, limit)
    body = state.model_dump(mode="json")
    if include_results:  # plain rows of fixed columns: no need to validate thousands of them again
        body["results"] = [e.row() for e in entries]
    return json.dumps(body).encode()


#: Status documents being built in this process, by (Redis key, page): concurrent polls of one batch
#: share the one build instead of each reading every record (100 clients on a 2000-scenario batch: 7.5
#: req/s, and Redis time-outs).
_building: dict[tuple[str, str], asyncio.Task[bytes]] = {}
_STAMP = struct.Struct("<d")  # the build time before each cached document, Unix s
#: The latest documents this process served, (build time, body) by (Redis key, page), least recently
#: used out first: a fresh one is served without reading its 150 kB from Redis again.
_memory: OrderedDict[tuple[str, str], tuple[float, bytes]] = OrderedDict()
MEMORY_ENTRIES = 256


_memory_lock = threading.Lock()  # DELETE runs in a worker thread, the polls in the event loop


def _remember(slot: tuple[str, str], stamp: float, body: bytes) -> None:
    with _memory_lock:
        _memory[slot] = (stamp, body)
        _memory.move_to_end(slot)
        while len(_memory) > MEMORY_ENTRIES:
            _memory.popitem(last=False)


def _recall(slot: tuple[str, str]) -> tuple[float, bytes] | None:
    with _memory_lock:
        return _memory.get(slot)


def _forget(key: str) -> None:
    with _memory_lock:
        for slot in [s for s in _memory if s[0] == key]:
            del _memory[slot]


async def _cached_status(request: Request, batch_id: str, include_results: bool, offset: int, limit: int) -> bytes:
    """The status document of one page: from Redis when one built at most ``batch_status_max_age_s`` ago is
    there (any API process may have built it). An older one is served while one request of this process
    builds the next (a build of a big batch under load takes longer than the age itself); with none
    stored, the poll waits for that build."""
    tasks: TaskQueue = request.app.state.tasks
    store = tasks.store
    max_age = request.app.state.settings.batch_status_max_age_s

    async def build() -> bytes:
        return await run_in_threadpool(_status_body, store, tasks, batch_id, include_results, offset, limit)

    aredis = store.aredis
    if max_age <= 0 or aredis is None:  # no cache, or the app not started by a server (no lifespan)
        return await build()
    # per owner (the caller's key name): a document built for one key is never served to another
    field = f"{current_owner.get() or '-'}:{int(include_results)}:{offset}:{limit}"
    key = store.batch_key(batch_id, "status")
    mem = _recall((key, field))
    if mem is not None and time.time() - mem[0] <= max_age:
        return mem[1]
    cached = cast(bytes | None, await aredis.hget(key, field))
    if cached is not None and time.time() - (stamp := _STAMP.unpack_from(cached)[0]) <= max_age:
        _remember((key, field), stamp, cached[_STAMP.size:])
        return cached[_STAMP.size:]

    async def build_and_keep() -> bytes:
        try:
            t0 = time.time()
            body = await build()
            with contextlib.suppress(RedisError):  # a cache that cannot be written never fails the read
                async with aredis.pipeline(transaction=False) as pipe:
                    pipe.hset(key, field, _STAMP.pack(t0) + body)
                    pipe.pexpire(key, max(1, int(1000 * (2 * max_age + 60))))  # ages are checked on read
                    await pipe.execute()
            _remember((key, field), t0, body)
            return body
        finally:
            _building.pop((key, field), None)

    flight = _building.get((key, field))
    if flight is None:
        flight = _building[(key, field)] = asyncio.get_running_loop().create_task(build_and_keep())
        # retrieved here: a failed build nobody waited for (a stale answer was served) logs no warning
        flight.add_done_callback(lambda t: t.cancelled() or t.exception())
    if cached is not None:
        return cached[_STAMP.size:]
    return await asyncio.shield(flight)


@router.get("/{batch_id}", response_model=BatchPublic, response_model_exclude_none=False,
            responses=responses(404, 503))
async def get_batch(
    batch_id: str, request: Request,
    include_results: Annotated[bool, Query(description="false: counts and progress only")] = True,
    offset: Annotated[int, Query(ge=0, description="first row of the page"), WHOLE] = 0,
    limit: Annotated[int, Query(ge=1, le=MAX_LIMIT, description="rows in the page"), WHOLE] = DEFAULT_LIMIT,
) -> Response:
    """Progress of a batch (counts per status, over all its scenarios) and, unless include_results=false,
    one page of its results table: rows offset to offset + limit - 1 (default the first 100; at most
    1000 a page). The whole table streams from /batches/{id}/results.

    Polled by many clients at once: the document of each page is built by one request at a time, at most
    once per ``RAILDYN_BATCH_STATUS_MAX_AGE_S`` (1 s), and served from Redis to every other poll, so
    counts may lag the records by that age plus the time of one build."""
    return Response(await _cached_status(request, batch_id, include_results, offset, limit),
                    media_type="application/json")


@router.get("/{batch_id}/results", response_model=list[ResultRow],
            responses={**responses(404, 503), 200: {"content": {"text/csv": {}},
                                                    "description": "the table as JSON rows or CSV"}})
def batch_results(
    batch_id: str, store: StoreDep, tasks: TasksDep,
    format: Annotated[Literal["json", "csv"], Query(description="json or csv")] = "json",
) -> Response:
    """The results table of a batch, one row per scenario, in submission order, streamed: rows are read
    from Redis 500 at a time while the body is sent (in a worker thread, not the event loop)."""
    batch = _load(store, batch_id)
    tasks.reconcile(store.get_many("scenario", list(dict.fromkeys(batch.scenario_ids)), light=True))
    if format == "csv":
        def csv_body() -> Iterator[str]:
            yield table.csv_header(table.COLUMN_NAMES)
            for rows in _rows(store, batch):
                yield table.csv_rows(rows)

        return StreamingResponse(csv_body(), media_type="text/csv", headers={
            "Content-Disposition": f'attachment; filename="batch-{batch_id}.csv"'})

    def json_body() -> Iterator[str]:
        yield "["
        sep = ""
        for rows in _rows(store, batch):
            if rows:
                yield sep + ",".join(json.dumps(r) for r in rows)
                sep = ","
        yield "]"

    return StreamingResponse(json_body(), media_type="application/json")


@router.get("/{batch_id}/report", response_class=HTMLResponse, responses=responses(404, 503))
def batch_report(batch_id: str, store: StoreDep, tasks: TasksDep) -> HTMLResponse:
    """An HTML report of the batch: its table and the linear/non-linear comparison. The report of a
    finished batch is made once and kept in the blob store."""
    from raildyn_core.report.batch import batch_report_html

    batch = _load(store, batch_id)
    state, _ = _state(store, tasks, batch, False)
    digest = f"{state.finished}-{state.failed}-{state.deleted}"
    if state.status == TaskStatus.FINISHED and (cached := store.report(batch_id, digest)) is not None:
        return HTMLResponse(cached)
    rows = [{"scenario_id": e.scenario_id, "status": e.status, "scenario": e.scenario, "result": e.result,
             "error": e.error} for e in _entries(store, batch, 0, len(batch.scenario_ids))]
    from raildyn_core.report.batch import default_title
    from raildyn_core.report.figures_sweep import is_sweep, points, render_sweep

    title = batch.title or default_title(rows)  # the id goes under it, not in place of it
    finished = [r for r in rows if r["result"] is not None]
    figures = {"sweep": render_sweep(finished, "png", title)} if is_sweep(points(finished)) else None
    html = batch_report_html(rows, title, figures=figures, subtitle=f"batch {batch_id}")
    if state.status == TaskStatus.FINISHED:
        store.put_report(batch_id, digest, html.encode())
    return HTMLResponse(html)


@router.delete("/{batch_id}", status_code=204, responses=responses(404, 503))
def delete_batch(batch_id: str, store: StoreDep) -> Response:
    """Forget a batch (for the calling key: a batch other keys submitted too stays theirs). Its scenarios
    stay (other batches may share them); delete them one by one."""
    owner = current_owner.get()
    left = -1 if owner is None else store.disown(owner, "batch", batch_id)
    if left == 0 or (left == -1 and not store.delete_batch(batch_id)):  # another key's, or none
        raise ProblemError(404, f"no batch with id {batch_id!r}")
    if left == 2:  # the last owner: the batch goes
        store.delete_batch(batch_id)
        store.bury("batch", batch_id)
    # its status documents: 404 at once here, within RAILDYN_BATCH_STATUS_MAX_AGE_S on other API processes
    store.redis.delete(store.batch_key(batch_id, "status"))
    _forget(store.batch_key(batch_id, "status"))
    return Response(status_code=204)
