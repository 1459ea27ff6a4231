"""Sensitivities of the linear model and their tornado figure, answered from a cache per vehicle, speed
and seed that a queued job fills on a miss (``service.deferred``: about 0.2 s of CPU warm, 3 s cold)."""

from __future__ import annotations

import base64
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Query, Response
from pydantic import ConfigDict

from app import deferred
from app.api.common import FIGURE_MEDIA, figure_response
from app.api.deps import SettingsDep, StoreDep
from app.deferred import deferred_responses
from raildyn_core.analysis.results import SensitivityResult
from raildyn_core.schema.scenario import MAX_SPEED_KMH, MIN_SPEED_KMH
from service.analyses import DEFAULT_SPEED_KMH, SensitivityRequest, sensitivity_key
from service.config import Settings
from service.storage import Storage

router = APIRouter(prefix="/analysis", tags=["analysis"])

__all__ = ["SensitivityRequest", "router"]


class SensitivityPublic(SensitivityResult):
    model_config = ConfigDict(extra="allow")  # a cached answer (store.cached) is served as it was stored


async def _sensitivity(store: Storage, settings: Settings, req: SensitivityRequest) -> dict[str, Any]:
    return await deferred.answer(store, settings, deferred.SENSITIVITY, sensitivity_key(req), req.model_dump_json())


def _paper(speed_kmh: float) -> SensitivityRequest:
    return SensitivityRequest(vehicle={}, speed_kmh=speed_kmh, contact_geometry="paper")


_SPEED_QUERY = Query(ge=MIN_SPEED_KMH, le=MAX_SPEED_KMH, description="speed of the comfort evaluation, km/h")
_EXAMPLES = {"softer primary lateral": {"value": {"vehicle": {"k_yb": 2.0e6}, "speed_kmh": 160}}}
_DEFERRED = (" Cached per request; a miss is computed by a queued job (about 0.2 s of CPU on a warm worker) "
             "and waits up to RAILDYN_SYNC_WAIT_S, then answers 503 with Retry-After.")


@router.get("/sensitivity", response_model=SensitivityPublic, responses=deferred_responses(422),
            description="Elasticities of the paper vehicle's linear critical speed and QN1 ride comfort to every "
                        "parameter." + _DEFERRED)
async def sensitivity_default(store: StoreDep, settings: SettingsDep,
                              speed_kmh: Annotated[float, _SPEED_QUERY] = DEFAULT_SPEED_KMH) -> dict[str, Any]:
    return await _sensitivity(store, settings, _paper(speed_kmh))


@router.post("/sensitivity", response_model=SensitivityPublic, responses=deferred_responses(422),
             description="Elasticities d ln y / d ln p of the linear critical speed (analytic eigenvalue "
                         "derivative and the implicit function theorem) and of the carbody ride comfort on a QN1 "
                         "track at ``speed_kmh`` (exact spectral response, central differences) to every vehicle "
                         "parameter, ranked." + _DEFERRED)
async def sensitivity(body: Annotated[SensitivityRequest, Body(openapi_examples=_EXAMPLES)], store: StoreDep,
                      settings: SettingsDep) -> dict[str, Any]:
    return await _sensitivity(store, settings, body)


_FIGURE_RESPONSES = {**deferred_responses(422), 200: figure_response("the tornado chart: PNG or SVG bytes, by the "
                                                                     "extension")}
_FIGURE_DEFERRED = (" Rendered (about 0.4 s of CPU) with its sensitivities by a queued job and cached; a miss "
                    "waits up to RAILDYN_SYNC_WAIT_S, then answers 503 with Retry-After.")


async def _tornado(store: Storage, settings: Settings, req: SensitivityRequest, fmt: str) -> Response:
    found = await deferred.answer(store, settings, deferred.TORNADO[fmt], sensitivity_key(req), req.model_dump_json())
    return Response(base64.b64decode(found["figure"]), media_type=FIGURE_MEDIA[fmt])


@router.get("/sensitivity/tornado.{fmt}", response_class=Response, responses=_FIGURE_RESPONSES,
            description="Tornado chart of the paper vehicle's largest elasticities (critical speed and ride "
                        "comfort)." + _FIGURE_DEFERRED)
async def tornado_default(fmt: Literal["png", "svg"], store: StoreDep, settings: SettingsDep,
                          speed_kmh: Annotated[float, _SPEED_QUERY] = DEFAULT_SPEED_KMH) -> Response:
    return await _tornado(store, settings, _paper(speed_kmh), fmt)


@router.post("/sensitivity/tornado.{fmt}", response_class=Response, responses=_FIGURE_RESPONSES,
             description="Tornado chart of the largest elasticities for a vehicle with overrides." + _FIGURE_DEFERRED)
async def tornado(fmt: Literal["png", "svg"], body: Annotated[SensitivityRequest, Body(openapi_examples=_EXAMPLES)],
                  store: StoreDep, settings: SettingsDep) -> Response:
    return await _tornado(store, settings, body, fmt)
