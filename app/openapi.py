"""The app's OpenAPI document: FastAPI's, made exact where the generated schema cannot be.

- every error response is ``application/problem+json`` (``problems.document``);
- ``vehicle`` overrides, a plain ``dict[str, float]`` in the models, are documented with every parameter
  symbol, its unit, default and plausible range (``raildyn_core.vehicle.RANGES``: minimum/maximum), and
  no other key (unknown symbols are refused);
- with API keys set (RAILDYN_API_KEYS), the bearer scheme ``ApiKey`` (``app.api.deps.bearer``) is on every
  operation but /health, so Swagger UI's Authorize button sends the key; without keys no operation
  declares security (none is checked), and the scheme is left out. openapi/openapi.json is the keys-set
  document (scripts/export_openapi.py);
- the request models' rules that JSON Schema can state (exactly one of two fields here, the rest in
  ``app.openapi_rules``), so that a schema-valid body is one the service accepts.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from fastapi.routing import APIRoute

from app import openapi_rules, problems
from app.openapi_rules import given

VEHICLE_REF = {"$ref": "#/components/schemas/VehicleOverrides"}


def vehicle_overrides_schema() -> dict[str, Any]:
    from raildyn_core.vehicle import DEFAULT_VEHICLE, UNITS

    return {
        "type": "object", "title": "VehicleOverrides", "additionalProperties": False,
        "description": "Overrides of the default vehicle (paper Tables 1-2) by the paper's symbols, SI units. "
                       "Each parameter has a plausible range for a passenger vehicle (minimum/maximum, the "
                       "source in its description; docs/vehicle-parameters.md); a value outside it is a 422 "
                       "naming the parameter, its unit and the range. Relations between parameters (rho_w > "
                       "rho_r, a Hertz contact that exists) JSON Schema cannot state: they are answered 422.",
        "properties": {name: _vehicle_property(name, unit, getattr(DEFAULT_VEHICLE, name))
                       for name, unit in UNITS.items()},
    }


def _vehicle_property(name: str, unit: str, default: float) -> dict[str, Any]:
    """One parameter: its plausible range (``raildyn_core.vehicle.RANGES``) as minimum/maximum."""
    from raildyn_core.vehicle import RANGES

    r = RANGES[name]
    description = f"{unit}, default {default:g}; plausible {r.lo:g} to {r.hi:g}: {r.source}"
    if r.zero:  # 0 means "derived from the masses": 0 or a value in the range
        return {"description": description, "anyOf": [{"type": "number", "minimum": 0.0, "maximum": 0.0},
                                                       {"type": "number", "minimum": r.lo, "maximum": r.hi}]}
    return {"type": "number", "description": description, "minimum": r.lo, "maximum": r.hi}


#: Models whose validator asks for exactly one of some optional fields (null counts as absent). The models
#: keep them as plain optional fields, so generated clients type each; the document adds the rule as
#: if/then/else, which client generators ignore and schema-driven generators (schemathesis) honour, so
#: that a schema-valid body is one the service accepts.
EXACTLY_ONE = {
    "BatchCreate": ("scenarios", "sweep", "ensemble"),
    "EnsembleSpec": ("seeds", "n_seeds"),
    "HarmonicTrack": ("wavelength_m", "frequency_hz"),
    "HarmonicDomainTrack": ("frequencies_hz", "wavelengths_m"),
    "RecordingMapping": ("alignment_columns", "alignment_column"),
}


def _exactly_one(components: dict[str, Any]) -> None:
    for name, fields in EXACTLY_ONE.items():
        component = components.get(name)
        if component is None or not set(fields) <= set(component.get("properties", {})):
            raise RuntimeError(f"app.openapi.EXACTLY_ONE names {name}{fields}, which the document lacks")
        component.update(_one_of(fields, component["properties"]))


def _is_given(field: str) -> dict[str, Any]:  # the condition: a validator, not a generator, reads it
    return {"required": [field], "properties": {field: {"not": {"type": "null"}}}}


def _absent(fields: tuple[str, ...]) -> dict[str, Any]:
    return {"properties": {f: {"type": "null"} for f in fields}}  # absent or null


def _one_of(fields: tuple[str, ...], props: dict[str, Any]) -> dict[str, Any]:
    """Exactly one of ``fields`` given, as if/then/else: a generator of typed clients ignores it (a
    ``oneOf`` would turn the model into a union), schemathesis generates by it."""
    first, rest = fields[0], fields[1:]
    then = given(first, props)
    then["properties"].update(_absent(rest)["properties"])
    return {"if": _is_given(first), "then": then,
            "else": given(rest[0], props) if len(rest) == 1 else _one_of(rest, props)}


def operation_id(route: APIRoute) -> str:
    """The route function's name (``submit_scenario``, ``get_batch``): short names in generated clients
    instead of FastAPI's ``get_batch_batches__batch_id__get``. Route names are unique across the app."""
    return route.name


def _is_overrides(prop: dict[str, Any]) -> bool:
    return prop.get("type") == "object" and prop.get("additionalProperties", {}).get("type") == "number"


def build(app: FastAPI) -> dict[str, Any]:
    schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes,
                         tags=app.openapi_tags)
    if not _keys_set(app):
        _drop_security(schema)
    problems.document(schema)  # after the security decision: it documents 401 where security is declared
    components = schema["components"]["schemas"]
    components["VehicleOverrides"] = vehicle_overrides_schema()
    _exactly_one(components)
    openapi_rules.apply(schema)  # the models' rules JSON Schema can state, the random-track bodies
    for component in components.values():
        vehicle = component.get("properties", {}).get("vehicle")
        if vehicle is not None and _is_overrides(vehicle):
            component["properties"]["vehicle"] = VEHICLE_REF
    return schema


def _keys_set(app: FastAPI) -> bool:
    settings = getattr(app.state, "settings", None)
    return bool(settings is not None and settings.api_key_list)


def _drop_security(schema: dict[str, Any]) -> None:
    """Without RAILDYN_API_KEYS nothing is checked (``app.api.deps.require_key``): no operation may claim a
    key, or generated clients and schemathesis would send one and expect 401 without it."""
    for path_item in schema.get("paths", {}).values():
        for op in path_item.values():
            op.pop("security", None)
    schemes = schema.get("components", {}).get("securitySchemes", {})
    schemes.pop("ApiKey", None)
    if not schemes:
        schema.get("components", {}).pop("securitySchemes", None)


def install(app: FastAPI) -> None:
    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = build(app)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
