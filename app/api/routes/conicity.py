"""EN 15302 equivalent conicity of a wheel/rail profile pair (a table and an integral), answered from a
cache a queued job fills (``service.deferred``); the request and answer built by the core
(``raildyn_core.analysis.conicity``)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body

from app import deferred
from app.api.deps import SettingsDep, StoreDep
from app.deferred import deferred_responses
from raildyn_core.analysis.conicity import ConicityRequest
from raildyn_core.schema.scenario import fingerprint

router = APIRouter(prefix="/analysis", tags=["analysis"])

_EXAMPLE = {"wheel_profile": "S1002", "rail_profile": "60E1", "track_gauge_mm": 1435, "rail_inclination": 0.025,
            "flange_back_spacing_mm": 1360, "wheel_diameter_mm": 920, "amplitudes_mm": [1, 2, 3, 4, 5, 6]}


_EXAMPLES = {"S1002 on 60E1 at 1:40": {"value": _EXAMPLE}}


@router.post("/conicity", responses=deferred_responses(422))
async def conicity(body: Annotated[ConicityRequest, Body(openapi_examples=_EXAMPLES)],
                   store: StoreDep, settings: SettingsDep) -> dict[str, Any]:
    """Equivalent conicity per EN 15302 Annex B against amplitude (half the peak-to-peak excursion), with
    Delta r = r_left - r_right against the wheelset displacement y (positive to the left), the contact
    points per side, and the flange contact displacement. A profile is a shipped name (`S1002`, `60E1`)
    or a point table `{"y_mm": [...], "z_mm": [...]}`; a bad table is a 422 naming the field and why.
    Cached per request; a miss is computed by a queued job (0.02-0.05 s of CPU, up to 0.1 s on a loaded
    machine) and waits up to RAILDYN_SYNC_WAIT_S, then answers 503 with Retry-After."""
    key = fingerprint(body.model_dump(mode="json"))
    return await deferred.answer(store, settings, deferred.CONICITY, key, body.model_dump_json())
