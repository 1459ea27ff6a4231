"""Sensitivities of the linear model (synchronous: about 2 s on one core the first time, then cached per
vehicle, speed and seed like the critical speed) and their tornado figure."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Query, Response
from pydantic import ConfigDict, Field

from app.api.common import FIGURE_MEDIA, figure_response
from app.api.deps import StoreDep
from app.models import GeometryField, SpeedKmh, VehicleOverrides
from app.problems import FieldError, ProblemError, responses
from app.storage import Storage
from raildyn_core.analysis.results import SensitivityResult
from raildyn_core.request_base import JsonInt
from raildyn_core.schema.scenario import MAX_SPEED_KMH, MIN_SPEED_KMH, Request, fingerprint

router = APIRouter(prefix="/analysis", tags=["analysis"])

CACHE = "sensitivity"
DEFAULT_SPEED_KMH = 200.0


class SensitivityRequest(Request):
    # strict like the scenario: a JSON true is not a seed and "200" is not a speed
    vehicle: VehicleOverrides
    speed_kmh: SpeedKmh = Field(default=DEFAULT_SPEED_KMH, description="speed of the ride-comfort evaluation "
                                                                        "on a QN1 track, km/h")
    seed: JsonInt = Field(default=0, ge=0, le=2**32 - 1, description="seed of the QN1 track (sets only the comfort "
                                                                 "value's scale K, not the elasticities)")
    contact_geometry: GeometryField  # on a profile pair: also the elasticities to gauge, inclination, ...


class SensitivityPublic(SensitivityResult):
    model_config = ConfigDict(extra="allow")  # a cached answer (store.cached) is served as it was stored


def _sensitivity(store: Storage, req: SensitivityRequest) -> dict[str, Any]:
    from raildyn_core.analysis.sensitivity import sensitivity

    # the paper's key as before (answers cached earlier stay valid); a profile pair's key adds it
    data = req.model_dump(mode="json", exclude={"contact_geometry"} if req.contact_geometry == "paper" else None)
    key = fingerprint(data)
    found = store.cached(CACHE, key)
    if found is None:
        try:
            found = sensitivity(req.vehicle or None, req.speed_kmh, seed=req.seed,
                                contact_geometry=req.contact_geometry)
        except ValueError as e:  # a vehicle the linear model cannot use (no critical mode crossing ...)
            field = "contact_geometry" if str(e).startswith("contact_geometry") else "vehicle"
            msg = str(e) if str(e).startswith(field) else f"{field}: {e}"
            raise ProblemError(422, msg, [FieldError(field=field, message=str(e), type="value_error")]) from None
        found.pop("wall_time_s", None)  # the cached answer is not timed again
        store.put_cached(CACHE, key, found)
    return found


_SPEED_QUERY = Query(ge=MIN_SPEED_KMH, le=MAX_SPEED_KMH, description="speed of the comfort evaluation, km/h")
_EXAMPLES = {"softer primary lateral": {"value": {"vehicle": {"k_yb": 2.0e6}, "speed_kmh": 160}}}


@router.get("/sensitivity", response_model=SensitivityPublic, responses=responses(422, 503))
def sensitivity_default(store: StoreDep, speed_kmh: Annotated[float, _SPEED_QUERY] = DEFAULT_SPEED_KMH
                        ) -> dict[str, Any]:
    """Elasticities of the paper vehicle's linear critical speed and QN1 ride comfort to every parameter."""
    return _sensitivity(store, SensitivityRequest(vehicle={}, speed_kmh=speed_kmh, contact_geometry="paper"))


@router.post("/sensitivity", response_model=SensitivityPublic, responses=responses(422, 503))
def sensitivity(body: Annotated[SensitivityRequest, Body(openapi_examples=_EXAMPLES)], store: StoreDep
                ) -> dict[str, Any]:
    """Elasticities d ln y / d ln p of the linear critical speed (analytic eigenvalue derivative and the
    implicit function theorem) and of the carbody ride comfort on a QN1 track at ``speed_kmh`` (exact
    spectral response, central differences) to every vehicle parameter, ranked. Answers directly (about
    2 s, then cached)."""
    return _sensitivity(store, body)


_FIGURE_RESPONSES = {**responses(422, 503), 200: figure_response("the tornado chart: PNG or SVG bytes, by the "
                                                                   "extension")}


def _tornado(store: Storage, req: SensitivityRequest, fmt: str) -> Response:
    from raildyn_core.report.figures_analysis import render_tornado

    title = "paper vehicle" if not req.vehicle else "vehicle " + ", ".join(f"{k} = {v:g}" for k, v in
                                                                           sorted(req.vehicle.items()))
    return Response(render_tornado(_sensitivity(store, req), fmt, title=title), media_type=FIGURE_MEDIA[fmt])


@router.get("/sensitivity/tornado.{fmt}", response_class=Response, responses=_FIGURE_RESPONSES)
def tornado_default(fmt: Literal["png", "svg"], store: StoreDep,
                    speed_kmh: Annotated[float, _SPEED_QUERY] = DEFAULT_SPEED_KMH) -> Response:
    """Tornado chart of the paper vehicle's largest elasticities (critical speed and ride comfort)."""
    return _tornado(store, SensitivityRequest(vehicle={}, speed_kmh=speed_kmh, contact_geometry="paper"), fmt)


@router.post("/sensitivity/tornado.{fmt}", response_class=Response, responses=_FIGURE_RESPONSES)
def tornado(fmt: Literal["png", "svg"], body: Annotated[SensitivityRequest, Body(openapi_examples=_EXAMPLES)],
            store: StoreDep) -> Response:
    """Tornado chart of the largest elasticities for a vehicle with overrides."""
    return _tornado(store, body, fmt)
