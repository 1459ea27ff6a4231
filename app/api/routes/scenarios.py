from __future__ import annotations

import json
from collections.abc import Iterator
from itertools import chain
from typing import Annotated, Literal

from fastapi import APIRouter, Body, Path, Query, Request, Response
from fastapi.responses import JSONResponse, StreamingResponse
from starlette.concurrency import run_in_threadpool

from app import examples
from app.api.common import FIGURE_MEDIA, WHOLE, accept, figure_response, finished_result, location
from app.api.deps import SettingsDep, StoreDep, TasksDep
from app.api.listing import DEFAULT_LIMIT, LimitQuery, OffsetQuery, OwnedPage, owned_page
from app.models import ComparePublic, PointCompare, PsdPublic, ScenarioPublic, TaskAccepted, TimeseriesPublic, iso
from app.problems import responses
from app.quota import current_owner
from app.table import POINTS
from app.tasks import TaskQueue, scenario_task
from raildyn_core.post.timeseries import TimeSeries
from raildyn_core.report.figure_names import FIGURE_NAMES
from raildyn_core.schema.scenario import Result, Scenario
from service.problems import ProblemError
from service.storage import Record, Storage
from service.storage import tracks as storage_tracks
from service.storage.series import NpzSeries, page

router = APIRouter(prefix="/scenarios", tags=["scenarios"])

KIND = "scenario"
FigureFormat = Literal["png", "svg"]


def load(tasks: TaskQueue, scenario_id: str) -> Record:
    """The scenario's record, reconciled with its job; 404 when unknown."""
    rec = tasks.load(KIND, scenario_id)
    if rec is None:
        raise ProblemError(404, f"no scenario with id {scenario_id!r}")
    return rec


def load_finished(store: Storage, tasks: TaskQueue, scenario_id: str) -> tuple[Record, Result]:
    """The record and result of a finished scenario; 409 while it is not finished."""
    rec, result = finished_result(store, tasks, KIND, scenario_id, "scenario")
    return rec, Result.model_validate(result)


@router.post("", status_code=202, response_model=TaskAccepted, responses=responses(413, 422, 503))
def submit_scenario(
    scenario: Annotated[Scenario, Body(openapi_examples=examples.SCENARIOS)],
    request: Request, response: Response, tasks: TasksDep, settings: SettingsDep,
) -> TaskAccepted:
    """Store a scenario and queue its simulation. An identical scenario (same normalised JSON) gets the
    same id and shares the stored job and result instead of running again."""
    resolved = [scenario]
    used = storage_tracks.resolve(tasks.store, current_owner.get(), resolved, listed=False)  # a track_id
    (task,) = storage_tracks.by_reference([scenario_task(resolved[0], settings.queue, settings)], [scenario], used)
    accepted = accept(tasks, task, response, location(request, "get_scenario", scenario_id=task.id))
    storage_tracks.record_users(tasks.store, used, [task.id])
    return accepted


@router.get("", response_model=OwnedPage, responses=responses(503))
def list_scenarios(store: StoreDep, offset: OffsetQuery = 0, limit: LimitQuery = DEFAULT_LIMIT) -> OwnedPage:
    """Ids of the scenarios the calling API key submitted and has not deleted, oldest first."""
    return owned_page(store, KIND, offset, limit)


@router.get("/{scenario_id}", response_model=ScenarioPublic, responses=responses(404, 503))
async def get_scenario(scenario_id: str, request: Request) -> Response:
    """Status and progress of a scenario; its result when finished (without the PSD arrays: those are
    at /scenarios/{id}/psd), its error when failed.

    The hottest path of the API: async, no dependencies. A finished or failed scenario's document is
    serialised once, kept in Redis and in this process's memory (evicted through Redis pub/sub whenever
    any process or worker changes or deletes the record), and served from memory after that.
    """
    tasks: TaskQueue = request.app.state.tasks
    store = tasks.store
    member = f"{KIND}:{scenario_id}"
    owner = current_owner.get()  # another key's scenario is 404, like one that does not exist
    if not (await store.owns_async(store.aredis, owner, KIND, scenario_id) if store.aredis is not None
            else await run_in_threadpool(store.owns, owner, KIND, scenario_id)):
        raise ProblemError(404, f"no scenario with id {scenario_id!r}")
    doc = store.doc_cache.get(member)
    if doc is not None:
        return Response(doc, media_type="application/json")
    token = store.doc_cache.token()
    if store.aredis is None:  # app not started by a server (no lifespan): the synchronous reads
        rec, result = await run_in_threadpool(store.get_with_result, KIND, scenario_id)
    else:
        doc = await store.doc(KIND, scenario_id)
        if doc is not None:
            store.doc_cache.put(member, doc, token)
            return Response(doc, media_type="application/json")
        rec, result = await store.get_with_result_async(KIND, scenario_id)
    if rec is not None and not rec.terminal:  # not finished: no result to show; repair a lost job
        rec = (await run_in_threadpool(tasks.reconcile, [rec]))[0]
    if rec is None:
        raise ProblemError(404, f"no scenario with id {scenario_id!r}")
    body = ScenarioPublic.json_from_record(rec, result)
    if rec.terminal and store.aredis is not None and await store.put_doc(rec, body):
        store.doc_cache.put(member, body, token)
    return Response(body, media_type="application/json")


@router.delete("/{scenario_id}", status_code=204, responses=responses(404, 503))
def delete_scenario(scenario_id: str, tasks: TasksDep) -> Response:
    """Remove a scenario, its result, time series, PSD and figures (Redis and blob store); stop its job
    if running."""
    if not tasks.delete(KIND, scenario_id):
        raise ProblemError(404, f"no scenario with id {scenario_id!r}")
    return Response(status_code=204)


@router.get("/{scenario_id}/result", response_model=Result, responses=responses(404, 409, 503))
def get_result(scenario_id: str, store: StoreDep, tasks: TasksDep) -> Result:
    """The result document of a finished scenario; 409 while not finished."""
    return load_finished(store, tasks, scenario_id)[1]


@router.get("/{scenario_id}/compare", response_model=ComparePublic, responses=responses(404, 409, 503))
def compare(scenario_id: str, store: StoreDep, tasks: TasksDep) -> ComparePublic:
    """Linear versus non-linear model at the three carbody points; 409 while not finished or when the
    scenario did not run both models."""
    _, result = load_finished(store, tasks, scenario_id)
    missing = [m for m in ("linear", "nonlinear") if m not in result.models]
    if missing or result.compare is None:
        raise ProblemError(409, f"scenario {scenario_id} did not run the {' and '.join(missing)} model; "
                                "compare needs both (models: [\"linear\", \"nonlinear\"])")
    lin, non = result.models["linear"], result.models["nonlinear"]
    points = {p: PointCompare(
        linear_max_ms2=lin.acceleration[p].max, nonlinear_max_ms2=non.acceleration[p].max,
        max_diff_pct=result.compare.max_diff_pct[p], linear_rms_ms2=lin.acceleration[p].rms,
        nonlinear_rms_ms2=non.acceleration[p].rms, rms_diff_pct=result.compare.rms_diff_pct[p],
    ) for p in POINTS}
    return ComparePublic(id=scenario_id, max_diff_pct=result.compare.max_diff_pct,
                         rms_diff_pct=result.compare.rms_diff_pct, points=points,
                         creepage_max={"linear": lin.creepage.max, "nonlinear": non.creepage.max},
                         linear_model_valid=result.validity.linear_model_valid,
                         safety={"linear": lin.safety, "nonlinear": non.safety})


def _dropped(rec: Record) -> ProblemError:
    return ProblemError(410, f"scenario {rec.id}: its time series and figures were dropped on "
                             f"{iso(rec.timeseries_dropped_at)} (RAILDYN_TIMESERIES_RETENTION_DAYS); its result, "
                             "comparison and PSD are kept")


def _reader(store: Storage, rec: Record, result: Result, model: str) -> NpzSeries:
    """One model's stored series opened for reading in parts; 410 when dropped (retention) or gone
    (missing, corrupt: ``app.problems``), 409 when the model did not run."""
    if rec.timeseries_dropped_at is not None:
        raise _dropped(rec)
    reader = store.timeseries_reader(rec, model, ran=model in result.models)
    if reader is None:
        raise ProblemError(409, f"scenario {rec.id} has no {model} time series; it ran {list(result.models)}")
    return reader


def _series(store: Storage, rec: Record, result: Result) -> dict[str, TimeSeries]:
    """Every model's whole series (mapped, not read, where the store is local)."""
    out = {}
    for m in result.models:
        reader = _reader(store, rec, result, m)
        out[m] = reader.part(0, reader.samples)
        reader.close()  # the mapped arrays keep their own mapping
    return out


def _closing(reader: NpzSeries, parts: Iterator[bytes]) -> Iterator[bytes]:
    try:
        yield from parts
    finally:
        reader.close()


@router.get("/{scenario_id}/psd", response_model=dict[str, PsdPublic], responses=responses(404, 409, 503))
def psd(scenario_id: str, store: StoreDep, tasks: TasksDep) -> JSONResponse:
    """Welch PSD of the carbody lateral accelerations of a finished scenario, by model: the bulk arrays
    that the status and result documents leave out (their ``psd`` is null)."""
    rec, _ = load_finished(store, tasks, scenario_id)
    return JSONResponse(store.psd(rec))


@router.get("/{scenario_id}/timeseries", response_model=TimeseriesPublic,
            responses={**responses(404, 409, 410, 503), 200: {"content": {"text/csv": {}}, "description":
                       "JSON (format=json) or CSV with a header row (format=csv), streamed"}})
def timeseries(
    scenario_id: str, store: StoreDep, tasks: TasksDep,
    model: Annotated[Literal["linear", "nonlinear"], Query(description="which model's run")] = "linear",
    format: Annotated[Literal["json", "csv"], Query(description="json or csv")] = "json",
    stride: Annotated[int, Query(ge=1, le=10_000, description="keep every stride-th sample"), WHOLE] = 1,
    offset: Annotated[int, Query(ge=0, description="first stored sample of the page"), WHOLE] = 0,
    limit: Annotated[int | None,
                     Query(ge=1, description="stored samples of the page (default: to the end)"), WHOLE] = None,
    max_points: Annotated[int | None, Query(ge=1, description="at most this many rows: the stride is raised "
                                            "to ceil(samples of the page / max_points) where needed"), WHOLE] = None,
) -> Response:
    """Time, the three carbody accelerations and the creepage per wheelset of a finished scenario, streamed
    in chunks of rows. Without paging parameters the whole series; ``offset`` and ``limit`` (in stored
    samples) take a page of it, ``stride`` or ``max_points`` thin it (every n-th sample, no averaging)."""
    rec, result = load_finished(store, tasks, scenario_id)
    reader = _reader(store, rec, result, model)
    start, stop, step = page(reader.samples, offset, limit, stride, max_points)
    if format == "csv":
        return StreamingResponse(_closing(reader, reader.csv(start, stop, step)), media_type="text/csv", headers={
            "Content-Disposition": f'attachment; filename="{scenario_id}-{model}.csv"'})
    head = {"id": scenario_id, "model": model, "samples": len(range(start, stop, step)), "offset": start,
            "stride": step, "total_samples": reader.samples}
    body = chain([json.dumps(head)[:-1].encode() + b', "columns": '], reader.json_columns(start, stop, step), [b"}"])
    return StreamingResponse(_closing(reader, body), media_type="application/json")


@router.get("/{scenario_id}/figures/{name}.{fmt}", response_class=Response,
            responses={**responses(404, 409, 410, 503), 200: figure_response("the figure: PNG or SVG bytes, by the "
                                                                               "extension")})
def figure(scenario_id: str, name: Annotated[str, Path(json_schema_extra={"enum": list(FIGURE_NAMES)})],
           fmt: FigureFormat, store: StoreDep, tasks: TasksDep) -> Response:
    """A figure of a finished scenario (both models side by side): acceleration, creepage, track, psd,
    forces (Y/Q and sum Y against the EN 14363 limits); the two models on the same axes are at
    /scenarios/{id}/figures/compare.{fmt}."""
    from raildyn_core.report.figures import render

    if name not in FIGURE_NAMES:
        raise ProblemError(404, f"no figure {name!r}; figures: {', '.join(FIGURE_NAMES)}")
    rec, result = load_finished(store, tasks, scenario_id)
    key = f"{name}.{fmt}"
    data = store.figure(rec, key)
    if data is None:
        scenario = Scenario.model_validate_json(rec.request)
        data = render(name, _series(store, rec, result), scenario.title(),
                      fmt, creepage_limit=scenario.creepage_limit, start_s=result.evaluation_window_s[0],
                      speed_kmh=scenario.speed_kmh)
        store.put_figure(rec, key, data)
    return Response(data, media_type=FIGURE_MEDIA[fmt])
