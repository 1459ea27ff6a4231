"""The app's OpenAPI document: FastAPI's, made exact where the generated schema cannot be.

- every error response is ``application/problem+json`` (``problems.document``);
- ``vehicle`` overrides, a plain ``dict[str, float]`` in the models, are documented with every parameter
  symbol, its unit, default and bounds, and no other key (unknown symbols are refused);
- the bearer scheme ``ApiKey`` (``app.api.deps.bearer``) is on every operation but /health, so Swagger
  UI's Authorize button sends the key.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from fastapi.routing import APIRoute

from app import problems

VEHICLE_REF = {"$ref": "#/components/schemas/VehicleOverrides"}


def vehicle_overrides_schema() -> dict[str, Any]:
    from raildyn_core.vehicle import DEFAULT_VEHICLE, UNITS

    return {
        "type": "object", "title": "VehicleOverrides", "additionalProperties": False,
        "description": "Overrides of the default vehicle (paper Tables 1-2) by the paper's symbols, SI units.",
        "properties": {name: {"type": "number", "description": f"{unit}, default {getattr(DEFAULT_VEHICLE, name)}",
                              **_vehicle_bounds(name)}
                       for name, unit in UNITS.items()},
    }


def _vehicle_bounds(name: str) -> dict[str, float]:
    """The one-parameter bounds of ``Vehicle.check`` (relations between parameters, such as rho_w > rho_r,
    JSON Schema cannot state: they are answered 422)."""
    if name in ("Q_w", "k_phic", "h_b2", "h_ref"):
        return {"minimum": 0.0}
    if name == "nu":
        return {"minimum": 0.0, "exclusiveMaximum": 0.5}
    if name == "gamma_w":
        return {"exclusiveMinimum": 0.0, "exclusiveMaximum": 0.5}
    if name == "mu":
        return {"exclusiveMinimum": 0.0, "maximum": 1.0}
    return {"exclusiveMinimum": 0.0}


def operation_id(route: APIRoute) -> str:
    """The route function's name (``submit_scenario``, ``get_batch``): short names in generated clients
    instead of FastAPI's ``get_batch_batches__batch_id__get``. Route names are unique across the app."""
    return route.name


def _is_overrides(prop: dict[str, Any]) -> bool:
    return prop.get("type") == "object" and prop.get("additionalProperties", {}).get("type") == "number"


def build(app: FastAPI) -> dict[str, Any]:
    schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes,
                         tags=app.openapi_tags)
    problems.document(schema)
    components = schema["components"]["schemas"]
    components["VehicleOverrides"] = vehicle_overrides_schema()
    for component in components.values():
        vehicle = component.get("properties", {}).get("vehicle")
        if vehicle is not None and _is_overrides(vehicle):
            component["properties"]["vehicle"] = VEHICLE_REF
    return schema


def install(app: FastAPI) -> None:
    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = build(app)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
