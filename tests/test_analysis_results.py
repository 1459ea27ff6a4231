"""The typed results of the analyses (raildyn_core/analysis/results.py) are their documents key by key: each
analysis's output validates with every key declared (extra keys refused), and the model gives the same
JSON document back (nothing dropped or renamed; a key given only where it applies stays absent)."""

from __future__ import annotations

import json

import pytest
from pydantic import ValidationError

from raildyn_core.analysis import critical_speed, modes
from raildyn_core.analysis.results import (
    CriticalSpeedResult,
    ModesResult,
    SensitivityResult,
    StochasticResult,
)
from raildyn_core.analysis.stochastic import StochasticRequest, stochastic


def _json(doc: dict) -> dict:
    return json.loads(json.dumps(doc))


def _round_trip(model, doc: dict) -> None:
    typed = model.model_validate(doc)
    assert typed.model_dump(mode="json", by_alias=True, exclude_unset=True) == _json(doc)
    # the service's document (to_dict, what the response models write) adds only the nulls of keys it
    # has always declared (an unset ``below``, ``linearisation``...), never a value
    assert _less_added_nulls(typed.to_dict(), _json(doc)) == _json(doc)


def _less_added_nulls(served, doc):
    """``served`` without the null keys ``doc`` does not have, at every depth; any other difference stays."""
    if isinstance(served, dict) and isinstance(doc, dict):
        return {k: _less_added_nulls(v, doc.get(k)) for k, v in served.items() if k in doc or v is not None}
    if isinstance(served, list) and isinstance(doc, list) and len(served) == len(doc):
        return [_less_added_nulls(a, b) for a, b in zip(served, doc, strict=True)]
    return served


@pytest.mark.parametrize("geometry", ["paper", {}])  # the paper's cone; the default profile pair
def test_modes_document_is_its_model(geometry):
    doc = {"speed_kmh": 150.0, **modes(150.0, None, contact_geometry=geometry)}
    _round_trip(ModesResult, doc)
    assert (geometry == "paper") == ("linearisation" not in doc)


@pytest.mark.parametrize("kwargs", [
    {},  # found: bracket, below and above
    {"v_min_kmh": 150.0, "v_max_kmh": 200.0},  # every mode damped up to v_max: least_damped_at_v_max
    {"v_min_kmh": 300.0, "v_max_kmh": 350.0},  # unstable at v_min already: least_damped_at_v_min
    {"contact_geometry": {"linearisation_amplitude_mm": 2.0}},  # on a profile pair: linearisation
])
def test_critical_speed_document_is_its_model(kwargs):
    doc = critical_speed(None, **kwargs)
    _round_trip(CriticalSpeedResult, doc)


@pytest.mark.parametrize("track", [
    {"type": "random", "quality": "QN1", "length_m": 4500, "scaling": "spectrum"},
    {"type": "random", "quality": "QN2", "length_m": 2000},  # 'paper' scaling: the Monte Carlo K keys
    {"type": "random", "quality": "QN1", "length_m": 60000},  # beyond the Monte Carlo length: Gaussian K
])
def test_stochastic_document_is_its_model(track):
    doc = stochastic(StochasticRequest.model_validate({"speed_kmh": 160, "track": track}))
    _round_trip(StochasticResult, doc)


def test_sensitivity_document_is_its_model():
    from raildyn_core.analysis.sensitivity import sensitivity

    _round_trip(SensitivityResult, sensitivity(None, 300.0))  # above V_cr: comfort null, the cheap path


def test_a_key_the_model_does_not_declare_is_refused():
    doc = {"speed_kmh": 150.0, **modes(150.0, None)}
    with pytest.raises(ValidationError, match="extra"):
        ModesResult.model_validate({**doc, "undeclared": 1})
    with pytest.raises(ValidationError, match="extra"):
        ModesResult.model_validate({**doc, "modes": [{**doc["modes"][0], "undeclared": 1}]})
