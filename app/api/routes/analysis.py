"""Linear-model analyses. Modes (milliseconds) and the critical speed (about a second, cached per
vehicle) are direct calls; the applicability domain (minutes) is a job like a scenario."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Annotated, Any

from fastapi import APIRouter, Body, Query, Request, Response

from app import examples
from app.api.common import accept, location
from app.api.deps import SettingsDep, StoreDep, TasksDep
from app.api.listing import DEFAULT_LIMIT, LimitQuery, OffsetQuery, OwnedPage, owned_page
from app.models import (
    CriticalSpeedPublic,
    CriticalSpeedRequest,
    DomainPublic,
    ModesPublic,
    ModesRequest,
    TaskAccepted,
    timestamp,
)
from app.problems import FieldError, ProblemError, responses
from app.storage import NewTask, Status, Storage
from app.tasks import domain_plan
from raildyn_core.analysis import DomainRequest
from raildyn_core.schema.scenario import MAX_SPEED_KMH, MIN_SPEED_KMH, fingerprint

router = APIRouter(prefix="/analysis", tags=["analysis"])

KIND = "domain"


def _call(field: str, fn: Callable[..., dict], *args: Any) -> dict:
    """Run a core analysis; a ValueError (inputs the linear model cannot use) is a 422 on ``field``."""
    try:
        return fn(*args)
    except ValueError as e:
        raise ProblemError(422, f"{field}: {e}", [FieldError(field=field, message=str(e),
                                                             type="value_error")]) from None


def _modes(speed_kmh: float, vehicle: dict[str, float], geometry: Any = "paper") -> ModesPublic:
    from raildyn_core.analysis import modes

    # with the default vehicle only the speed can be at fault
    field = "vehicle" if vehicle else "contact_geometry" if geometry != "paper" else "speed_kmh"
    return ModesPublic.model_validate({"speed_kmh": speed_kmh,
                                       **_call(field, modes, speed_kmh, vehicle or None, geometry)})


@router.get("/modes", response_model=ModesPublic, responses=responses(422))
def modes_default(
    speed_kmh: Annotated[float, Query(ge=MIN_SPEED_KMH, le=MAX_SPEED_KMH, description="speed, km/h")] = 200.0,
) -> ModesPublic:
    """Natural frequencies and damping ratios of the default vehicle's linear model at a speed."""
    return _modes(speed_kmh, {})


@router.post("/modes", response_model=ModesPublic, responses=responses(422))
def modes(body: Annotated[ModesRequest, Body(openapi_examples=examples.MODES)]) -> ModesPublic:
    """Natural frequencies and damping ratios of the linear model, with vehicle overrides."""
    return _modes(body.speed_kmh, body.vehicle, body.contact_geometry)


def _critical_speed(store: Storage, vehicle: dict[str, float], geometry: Any = "paper") -> CriticalSpeedPublic:
    from raildyn_core.analysis import critical_speed

    # the paper's key as before (entries cached earlier stay valid); a profile pair's key adds it
    key = fingerprint(vehicle) if geometry == "paper" else fingerprint(
        {"vehicle": vehicle, "contact_geometry": geometry.model_dump(mode="json")})
    found = store.cached("critical-speed", key)
    if found is None:
        field = "vehicle" if vehicle else "contact_geometry"
        found = _call(field, lambda: critical_speed(vehicle or None, contact_geometry=geometry))
        store.put_cached("critical-speed", key, found)
    return CriticalSpeedPublic.model_validate(found)


@router.get("/critical-speed", response_model=CriticalSpeedPublic, responses=responses(503))
def critical_speed_default(store: StoreDep) -> CriticalSpeedPublic:
    """Critical (hunting) speed of the default vehicle's linear model."""
    return _critical_speed(store, {})


@router.post("/critical-speed", response_model=CriticalSpeedPublic, responses=responses(422, 503))
def critical_speed(body: Annotated[CriticalSpeedRequest, Body(openapi_examples=examples.CRITICAL_SPEED)],
                   store: StoreDep) -> CriticalSpeedPublic:
    """Critical (hunting) speed of the linear model, with vehicle overrides and the contact geometry."""
    return _critical_speed(store, body.vehicle, body.contact_geometry)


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
                        result=store.result(KIND, rec.id) if rec.status == Status.FINISHED else None,
                        error=rec.error, failure_kind=rec.failure_kind, failure_t_s=rec.failure_t_s,
                        created_at=timestamp(rec.created_at),
                        finished_at=timestamp(rec.finished_at))


@router.delete("/domain/{analysis_id}", status_code=204, responses=responses(404, 503))
def delete_domain(analysis_id: str, tasks: TasksDep) -> Response:
    """Remove a domain analysis and its rows; stop its job if running."""
    if not tasks.delete(KIND, analysis_id):
        raise ProblemError(404, f"no domain analysis with id {analysis_id!r}")
    return Response(status_code=204)
