"""The results page at ``GET /``: the caller's recent batches and scenarios with their status, headline
numbers and links to figures, reports and exports. Server-rendered HTML (jinja2), no build step.

Two parts: the page itself (``/``, public, never holds data) and its listing (``/recent``, protected like
every API route, an HTML fragment of the calling key's objects only). Without API keys the page embeds
the listing directly. With keys set the page asks for a key; its script keeps it in the tab's
``sessionStorage`` and sends it as ``Authorization: Bearer`` to ``/recent`` and to every link it opens
(fetched, then shown from a ``blob:`` URL), so a key never goes into a URL.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from functools import cache
from typing import Any

from fastapi import APIRouter, FastAPI, Query, Request
from fastapi.responses import HTMLResponse
from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

from app.api.deps import PROTECTED
from app.quota import current_owner
from app.tasks import TaskQueue
from raildyn_core.post.timeseries import MODEL_NAMES
from raildyn_core.report.figure_names import COMPARE_FIGURE, FIGURE_NAMES
from raildyn_core.report.rows import num
from raildyn_core.schema.scenario import Scenario
from raildyn_core.verdict import verdict_of
from service.storage import Storage, TaskStatus

#: Objects of each kind shown by default: the newest ones the key submitted.
RECENT = 20
MODELS = ("linear", "nonlinear")


@cache
def environment() -> Environment:
    env = Environment(loader=PackageLoader("app", "templates"), autoescape=select_autoescape(["html"]),
                       undefined=StrictUndefined, trim_blocks=True, lstrip_blocks=True,
                       finalize=lambda v: "" if v is None else v)
    env.filters.update(num=num, when=lambda t: time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(t)) + " UTC")
    return env


@dataclass
class ScenarioLine:
    id: str
    status: str
    title: str
    created_at: float
    error: str | None = None
    #: model -> (critical point, its max |a| m/s^2, its rms m/s^2), the headline of each model that ran
    models: dict[str, tuple[str, float | None, float | None]] = field(default_factory=dict)
    max_creepage: float | None = None
    linear_valid: bool | None = None
    diff_pct: float | None = None
    figures: list[str] = field(default_factory=list)
    exports: bool = False


@dataclass
class BatchLine:
    id: str
    title: str
    status: str
    total: int
    counts: dict[str, int]
    progress: float
    created_at: float
    sweep: bool = False


def _title(request_json: str) -> str:
    try:
        return Scenario.model_validate_json(request_json).title()
    except ValueError:  # a record stored under an older schema still gets listed
        return "scenario"


def _scenario_line(sid: str, rec: Any, result: dict | None) -> ScenarioLine:
    line = ScenarioLine(sid, rec.status.value, _title(rec.request), rec.created_at, rec.error)
    if rec.status != TaskStatus.FINISHED or result is None:
        return line
    for m, mr in (result.get("models") or {}).items():
        p = mr.get("critical_point") or "centre"
        acc = (mr.get("acceleration") or {}).get(p) or {}
        line.models[m] = (p, acc.get("max"), acc.get("rms"))
    validity = result.get("validity") or {}
    line.max_creepage = validity.get("max_creepage")
    line.linear_valid = verdict_of(validity) if validity else None
    compare = result.get("compare") or {}
    if "nonlinear" in line.models:
        line.diff_pct = (compare.get("max_diff_pct") or {}).get(line.models["nonlinear"][0])
    data = rec.timeseries_dropped_at is None
    line.figures = list(FIGURE_NAMES) if data else []
    if data and all(m in line.models for m in MODELS):
        line.figures.append(COMPARE_FIGURE)
    line.exports = data
    return line


def _newest(store: Storage, owner: str, kind: str, limit: int) -> tuple[int, list[str]]:
    """How many the owner holds, and the ids of the newest ``limit``, newest first."""
    total = store.owned(owner, kind, 0, 1)[0]
    if total == 0:
        return 0, []
    return total, store.owned(owner, kind, max(0, total - limit), limit)[1][::-1]


def recent_scenarios(store: Storage, owner: str, limit: int) -> tuple[int, list[ScenarioLine]]:
    total, ids = _newest(store, owner, "scenario", limit)
    recs = store.get_many("scenario", ids)
    done = [i for i, r in zip(ids, recs, strict=True) if r is not None and r.status == TaskStatus.FINISHED]
    results = dict(zip(done, store.results("scenario", done), strict=True))
    return total, [_scenario_line(i, r, results.get(i)) for i, r in zip(ids, recs, strict=True) if r is not None]


def recent_batches(store: Storage, tasks: TaskQueue, owner: str, limit: int) -> tuple[int, list[BatchLine]]:
    from app.api.routes.batches import _state

    total, ids = _newest(store, owner, "batch", limit)
    out = []
    for bid in ids:
        batch = store.get_batch(bid)
        if batch is None:
            continue
        state, _ = _state(store, tasks, batch, False)
        counts = {k: getattr(state, k) for k in ("queued", "started", "finished", "failed", "deleted")}
        out.append(BatchLine(bid, batch.title, state.status.value, state.total, counts, state.progress,
                             batch.created_at, sweep=state.total > 1))
    return total, out


def render_recent(store: Storage, tasks: TaskQueue, owner: str, root: str = "", limit: int = RECENT) -> str:
    n_batches, batches = recent_batches(store, tasks, owner, limit)
    n_scenarios, scenarios = recent_scenarios(store, owner, limit)
    return environment().get_template("recent.html").render(
        batches=batches, scenarios=scenarios, n_batches=n_batches, n_scenarios=n_scenarios, models=MODELS,
        model_names=MODEL_NAMES, root=root,
        pending=any(x in ("queued", "started") for x in [b.status for b in batches] + [s.status for s in scenarios]))


router = APIRouter()


@router.get("/recent", response_class=HTMLResponse, include_in_schema=False, dependencies=PROTECTED)
def recent(request: Request, limit: int = Query(RECENT, ge=1, le=200)) -> HTMLResponse:
    """The listing of the results page: the calling key's newest batches and scenarios, as HTML."""
    tasks: TaskQueue = request.app.state.tasks
    root = request.scope.get("root_path", "").rstrip("/")
    return HTMLResponse(render_recent(tasks.store, tasks, current_owner.get() or "anonymous", root, limit),
                        headers={"Cache-Control": "no-store"})


def install(app: FastAPI) -> None:
    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def results_page(request: Request) -> HTMLResponse:
        keys = bool(request.app.state.settings.api_key_list)
        root = request.scope.get("root_path", "").rstrip("/")
        listing = None
        if not keys:  # no keys: everything is the anonymous owner's, shown at once (works without script)
            tasks: TaskQueue = request.app.state.tasks
            listing = render_recent(tasks.store, tasks, "anonymous", root)
        html = environment().get_template("index.html").render(
            keys=keys, listing=listing, root=root, root_json=json.dumps(root))
        return HTMLResponse(html, headers={"Cache-Control": "no-store"})

    app.include_router(router)
