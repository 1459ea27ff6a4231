"""Rules of the request models that JSON Schema can state but pydantic's generated schema leaves out.

Each is a validator of the models (the service still checks it and answers 422 naming the field); stating it
in the document too makes a schema-valid body one the service accepts, which is what schema-driven tools
(schemathesis, form generators) rely on. Rules between fields are written as ``if``/``then``, which
generators of typed clients ignore (a ``oneOf`` would turn a model into a union of models).

What stays out is what JSON Schema cannot say (docs/service.md, "Schemathesis"): orderings (a measured
track's increasing x_m), equal list lengths, a profile table's shape, relations between vehicle parameters,
and anything that depends on the vehicle's dynamics or the work a request plans.
"""

from __future__ import annotations

import copy
from typing import Any

#: a measured track's x_m and zeta_mm: at least this many samples each (``MeasuredTrack._check_samples``)
MIN_MEASURED_SAMPLES = 4


def given(field: str, props: dict[str, Any]) -> dict[str, Any]:
    """``field`` present and not null. The branch states the property's non-null schema itself, not only
    ``not null``: a generator that merges ``anyOf [X, null]`` with ``not null`` can drop X's bounds (it sent
    ``n_seeds`` 0 against minimum 2)."""
    prop = props[field]
    branches = [b for b in prop.get("anyOf", [prop]) if b.get("type") != "null"]
    value = copy.deepcopy(branches[0]) if len(branches) == 1 else {"anyOf": copy.deepcopy(branches)}
    return {"required": [field], "properties": {field: value}}


def _models_auto_alone(models: dict[str, Any]) -> None:
    """``"auto"`` chooses the models itself: it comes alone (``Scenario._unique_models``)."""
    models["uniqueItems"] = True  # each model may be named once
    models["if"] = {"contains": {"const": "auto"}}
    models["then"] = {"maxItems": 1}


def _profile_geometry(scenario: dict[str, Any]) -> None:
    """On a profile ``contact_geometry`` the vehicle overrides may not name what the geometry gives
    (``Scenario._geometry``); both models run on it."""
    from raildyn_core.schema.contact_geometry import REPLACED_BY_GEOMETRY

    if "if" in scenario:
        raise RuntimeError("app.openapi_rules: the scenario schema already has an if/then")
    scenario["if"] = {"required": ["contact_geometry"], "properties": {"contact_geometry": {"type": "object"}}}
    scenario["then"] = {"properties": {
        "vehicle": {"propertyNames": {"not": {"enum": list(REPLACED_BY_GEOMETRY)}}}}}


def _scenario(component: dict[str, Any]) -> None:
    _models_auto_alone(component["properties"]["models"])
    _profile_geometry(component)


def _measured_track(track: dict[str, Any]) -> None:
    """Either ``track_id`` or both sample lists, each of at least 4 samples (``MeasuredTrack._check_samples``);
    every abscissa within +-MAX_MEASURED_ABS_X_M."""
    from raildyn_core.schema.scenario import MAX_MEASURED_ABS_X_M

    track["properties"]["x_m"]["items"].update(minimum=-MAX_MEASURED_ABS_X_M, maximum=MAX_MEASURED_ABS_X_M)
    samples = {"type": "array", "minItems": MIN_MEASURED_SAMPLES}
    track["if"] = {"required": ["track_id"], "properties": {"track_id": {"not": {"type": "null"}}}}
    track["then"] = given("track_id", track["properties"])
    track["then"]["properties"].update(x_m={"maxItems": 0}, zeta_mm={"maxItems": 0})
    track["else"] = {"required": ["x_m", "zeta_mm"], "properties": {"x_m": samples, "zeta_mm": samples}}


def _random_track(track: dict[str, Any]) -> None:
    """``wavelength_band_m``: two different wavelengths within 1-1000 m, in either order (``RandomTrack._band``)."""
    band = track["properties"]["wavelength_band_m"]
    band["items"].update(minimum=1.0, maximum=1000.0)
    band["uniqueItems"] = True


def _profiles(geometry: dict[str, Any]) -> None:
    """A profile given by name is one of the shipped names (``profiles.profile_from_spec``)."""
    from raildyn_core.contact.profiles import RAIL_PROFILES, WHEEL_PROFILES

    for field, names in (("wheel_profile", WHEEL_PROFILES), ("right_wheel_profile", WHEEL_PROFILES),
                         ("rail_profile", RAIL_PROFILES), ("right_rail_profile", RAIL_PROFILES)):
        branches = list(geometry["properties"][field]["anyOf"])
        for branch in branches:
            branches += branch.get("anyOf", [])  # the optional right-hand profiles nest the union
            if branch.get("type") == "string":
                branch["enum"] = list(names)


def _random_scenario(components: dict[str, Any], source: str, title: str, description: str) -> dict[str, Any]:
    """A copy of the ``source`` scenario component whose track is a ``RandomTrack``, as ``title``."""
    spec = copy.deepcopy(components[source])
    spec["title"] = title
    spec["description"] = description
    spec["properties"]["track"] = {"$ref": "#/components/schemas/RandomTrack"}
    components[title] = spec
    return {"$ref": f"#/components/schemas/{title}"}


def _ensemble(components: dict[str, Any]) -> None:
    """An ensemble's scenario has a random track; its seeds are distinct 32-bit seeds (``EnsembleSpec._check``)."""
    spec = components["EnsembleSpec"]
    spec["properties"]["scenario"] = _random_scenario(
        components, "Scenario", "EnsembleScenario", "A scenario on a random track (an ensemble varies its seed).")
    listed = next(b for b in spec["properties"]["seeds"]["anyOf"] if b.get("type") == "array")
    listed["items"].update(minimum=0, maximum=2**32 - 1)
    listed["uniqueItems"] = True


def _upload_form(components: dict[str, Any]) -> None:
    """POST /track-files' form as one object: the mapping's fields and the file. A form field is text and
    cannot carry JSON null, so an optional field is absent by being left out (FastAPI's ``anyOf [X, null]``
    had a generator send the text "null"); the route refuses fields it does not know (FastAPI's ``allOf``
    of the form model let any in); exactly one of the two alignment fields is given."""
    form = components.pop("UploadForm")
    body = components["Body_upload_track_file"]
    props: dict[str, Any] = {}
    for name, prop in form["properties"].items():
        if "anyOf" in prop:
            (value,) = (b for b in prop["anyOf"] if b.get("type") != "null")
            prop = {k: v for k, v in prop.items() if k != "anyOf"} | value
        props[name] = prop
    del body["allOf"]  # FastAPI's reference to the form model, replaced by its fields
    body.update(properties=props | body["properties"], required=form["required"] + body["required"],
                additionalProperties=False,
                description="The recording as a file, its mapping as form fields (those of POST /tracks but csv).")
    # one at least (anyOf) and not both (dependentSchemas), not the models' if/then/else: schemathesis'
    # coverage phase judges a conditional against the generated file and failed ("Unsupported type:
    # 'Binary'"); a top-level oneOf or anyOf left the generated client's body untyped (Any)
    body["allOf"] = [{"anyOf": [{"required": ["alignment_columns"]}, {"required": ["alignment_column"]}]}]
    body["dependentSchemas"] = {"alignment_columns": {"properties": {"alignment_column": False}}}


def apply(schema: dict[str, Any]) -> None:
    """Add the rules to the document's components, and declare the bodies that take only a random-track
    scenario with a ``RandomTrack`` (POST /analysis/stochastic, a batch's ensemble)."""
    components = schema["components"]["schemas"]
    for name in ("Scenario", "StochasticRequest"):
        _scenario(components[name])
    _measured_track(components["MeasuredTrack"])
    _random_track(components["RandomTrack"])
    _profiles(components["ContactGeometry"])
    _profiles(components["ConicityRequest"])
    for name in ("DomainRequest", "SensitivityRequest"):  # their runs are scenarios on the same geometry
        _profile_geometry(components[name])
    components["RecordingMapping"]["properties"]["csv"]["minLength"] = 1  # a header row at least (recording.py)
    _upload_form(components)
    _ensemble(components)
    body = schema["paths"]["/analysis/stochastic"]["post"]["requestBody"]["content"]["application/json"]
    body["schema"] = _random_scenario(components, "StochasticRequest", "StochasticScenario",
                                      "A scenario on a random track (the spectral analysis needs one) and the "
                                      "confidence of the verdict.")
