"""The request models of the synchronous analyses that a worker's job computes too (``service.analyses``);
the API serves them under these names (``app.models``), so a route and its job validate the same way."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, Field

from raildyn_core.schema.contact_geometry import ContactGeometry
from raildyn_core.schema.scenario import MAX_SPEED_KMH, MIN_SPEED_KMH, Request

SpeedKmh = Annotated[float, Field(ge=MIN_SPEED_KMH, le=MAX_SPEED_KMH, description="speed, km/h")]


def _valid_overrides(v: dict[str, float]) -> dict[str, float]:
    from raildyn_core.vehicle import validate_overrides

    validate_overrides(v)
    return v


VehicleOverrides = Annotated[dict[str, float], AfterValidator(_valid_overrides), Field(
    default_factory=dict, description="parameter overrides by the paper's symbols, SI units")]


GeometryField = Annotated[Literal["paper"] | ContactGeometry, Field(
    default="paper", description='"paper" (the paper\'s constant cone) or a wheel and rail profile pair '
    '(docs/contact-geometry.md): both models then run on its contact table, the linear one linearised '
    'at linearisation_amplitude_mm; vehicle overrides of what the geometry gives are refused')]


class ModesRequest(Request):
    speed_kmh: SpeedKmh
    vehicle: VehicleOverrides
    contact_geometry: GeometryField


class CriticalSpeedRequest(Request):
    vehicle: VehicleOverrides
    contact_geometry: GeometryField
