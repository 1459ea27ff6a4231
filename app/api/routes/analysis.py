"""Linear-model analyses. Modes on the paper's cone (milliseconds) are direct calls; modes on profiles
and the critical speed are answered from a cache a queued job fills (``service.deferred``); the
applicability domain (minutes) is a job like a scenario."""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, Body, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from app import deferred, examples
from app.api.common import accept, location
from app.api.deps import SettingsDep, StoreDep, TasksDep
from app.api.listing import DEFAULT_LIMIT, LimitQuery, OffsetQuery, OwnedPage, owned_page
from app.deferred import Deferred, deferred_responses
from app.models import (
    CriticalSpeedPublic,
    DomainPublic,
    ModesPublic,
    TaskAccepted,
    timestamp,
)
from app.problems import responses
from app.tasks import domain_plan
from raildyn_core.analysis import DomainRequest
from raildyn_core.schema.scenario import MAX_SPEED_KMH, MIN_SPEED_KMH, fingerprint
from service.analyses import modes_answer
from service.analysis_requests import CriticalSpeedRequest, ModesRequest
from service.config import Settings
from service.problems import ProblemError
from service.storage import NewTask, Storage, TaskStatus

router = APIRouter(prefix="/analysis", tags=["analysis"])

KIND = "domain"


async def _deferred(store: Storage, settings: Settings, spec: Deferred, key: str, body: Any) -> dict[str, Any]:
    return await deferred.answer(store, settings, spec, key, body.model_dump_json())


@router.get("/modes", response_model=ModesPublic, responses=responses(422))
def modes_default(
    speed_kmh: Annotated[float, Query(ge=MIN_SPEED_KMH, le=MAX_SPEED_KMH, description="speed, km/h")] = 200.0,
) -> ModesPublic:
    """Natural frequencies and damping ratios of the default vehicle's linear model at a speed (the paper's
    cone: a few milliseconds, computed at once)."""
    return ModesPublic.model_validate(modes_answer(speed_kmh, {}))


@router.post("/modes", response_model=ModesPublic, responses=deferred_responses(422))
async def modes(body: Annotated[ModesRequest, Body(openapi_examples=examples.MODES)], store: StoreDep,
                settings: SettingsDep) -> ModesPublic:
    """Natural frequencies and damping ratios of the linear model, with vehicle overrides. On the paper's
    cone (a few milliseconds) computed at once; on a profile contact geometry (a contact table, about
    0.15 s of CPU) by a queued job, cached per request: a miss waits up to RAILDYN_SYNC_WAIT_S, then
    answers 503 with Retry-After."""
    if body.contact_geometry == "paper":
        return ModesPublic.model_validate(await run_in_threadpool(modes_answer, body.speed_kmh, body.vehicle))
    key = fingerprint(body.model_dump(mode="json"))
    return ModesPublic.model_validate(await _deferred(store, settings, deferred.MODES, key, body))


def _critical_speed_key(vehicle: dict[str, float], geometry: Any = "paper") -> str:
    # the paper's key as before (entries cached earlier stay valid); a profile pair's key adds it
    return fingerprint(vehicle) if geometry == "paper" else fingerprint(
        {"vehicle": vehicle, "contact_geometry": geometry.model_dump(mode="json")})


_CRITICAL_NOTE = (" Cached per vehicle and geometry; a miss is computed by a queued job (0.03 s of CPU on the "
                  "paper's cone, 0.15 s on profiles) and waits up to RAILDYN_SYNC_WAIT_S, then answers 503 "
                  "with Retry-After.")


@router.get("/critical-speed", response_model=CriticalSpeedPublic, responses=deferred_responses(),
            description="Critical (hunting) speed of the default vehicle's linear model." + _CRITICAL_NOTE)
async def critical_speed_default(store: StoreDep, settings: SettingsDep) -> CriticalSpeedPublic:
    body = CriticalSpeedRequest(vehicle={}, contact_geometry="paper")
    return CriticalSpeedPublic.model_validate(
        await _deferred(store, settings, deferred.CRITICAL_SPEED, _critical_speed_key({}), body))


@router.post("/critical-speed", response_model=CriticalSpeedPublic, responses=deferred_responses(422),
             description="Critical (hunting) speed of the linear model, with vehicle overrides and the contact "
                         "geometry." + _CRITICAL_NOTE)
async def critical_speed(body: Annotated[CriticalSpeedRequest, Body(openapi_examples=examples.CRITICAL_SPEED)],
                         store: StoreDep, settings: SettingsDep) -> CriticalSpeedPublic:
    key = _critical_speed_key(body.vehicle, body.contact_geometry)
    return CriticalSpeedPublic.model_validate(
        await _deferred(store, settings, deferred.CRITICAL_SPEED, key, body))


@router.post("/domain", status_code=202, response_model=TaskAccepted, responses=responses(422, 503))
def submit_domain(
    body: Annotated[DomainRequest, Body(openapi_examples=examples.DOMAIN)],
    request: Request, response: Response, tasks: TasksDep, settings: SettingsDep,
) -> TaskAccepted:
    """Queue an applicability-domain sweep (largest amplitude keeping the linear model valid, per speed
    and frequency). Identical requests share one job."""
    data = body.model_dump(mode="json")
    timeout, steps = domain_plan(body, settings)
    task = NewTask(kind=KIND, id=fingerprint(data), request=json.dumps(data, sort_keys=True),
                   queue=settings.queue, timeout_s=timeout, planned_steps=steps)
    return accept(tasks, task, response, location(request, "get_domain", analysis_id=task.id))


@router.get("/domain", response_model=OwnedPage, responses=responses(503))
def list_domains(store: StoreDep, offset: OffsetQuery = 0, limit: LimitQuery = DEFAULT_LIMIT) -> OwnedPage:
    """Ids of the domain analyses the calling API key submitted and has not deleted, oldest first."""
    return owned_page(store, KIND, offset, limit)


@router.get("/domain/{analysis_id}", response_model=DomainPublic, responses=responses(404, 503))
def get_domain(analysis_id: str, store: StoreDep, tasks: TasksDep) -> DomainPublic:
    """Status of an applicability-domain job; its rows when finished."""
    rec = tasks.load(KIND, analysis_id)
    if rec is None:
        raise ProblemError(404, f"no domain analysis with id {analysis_id!r}")
    return DomainPublic(id=rec.id, status=rec.status, progress=rec.progress, request=json.loads(rec.request),
                        result=store.result(KIND, rec.id) if rec.status == TaskStatus.FINISHED else None,
                        error=rec.error, failure_kind=rec.failure_kind, failure_t_s=rec.failure_t_s,
                        created_at=timestamp(rec.created_at),
                        finished_at=timestamp(rec.finished_at))


@router.delete("/domain/{analysis_id}", status_code=204, responses=responses(404, 503))
def delete_domain(analysis_id: str, tasks: TasksDep) -> Response:
    """Remove a domain analysis and its rows; stop its job if running."""
    if not tasks.delete(KIND, analysis_id):
        raise ProblemError(404, f"no domain analysis with id {analysis_id!r}")
    return Response(status_code=204)
