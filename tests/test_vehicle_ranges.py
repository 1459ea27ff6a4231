"""Plausible vehicle parameters (raildyn_core.vehicle.RANGES): every parameter has a documented range that
holds the paper's vehicle and every vehicle the project uses; a value outside it (a unit slip such as
tonnes for kg) is refused naming the parameter, its unit and the range; each bound on its own is accepted."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import pytest
from pydantic import ValidationError

from raildyn_core.cli.main import main
from raildyn_core.schema.scenario import Scenario
from raildyn_core.vehicle import DEFAULT_VEHICLE, PARAMETER_NAMES, RANGES, UNITS, validate_overrides

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = {"speed_kmh": 100, "track": {"type": "isolated", "amplitude_mm": 1}}
# the pairs whose relation JSON Schema cannot state (rho_w > rho_r for a concave wheel on a convex rail):
# a bound of one against the other's default breaks it, and is refused by the relation
RELATION = {("rho_w", "lo"), ("rho_r", "hi")}


def test_every_parameter_has_a_sourced_range_holding_the_paper_vehicle():
    assert set(RANGES) == set(PARAMETER_NAMES) and len(RANGES) == 44
    for name, value in asdict(DEFAULT_VEHICLE).items():
        r = RANGES[name]
        assert 0 <= r.lo < r.hi and math.isfinite(r.hi), name
        assert r.source.strip(), name
        assert r.contains(value), (name, value, r)
    # the derived wheel load of the paper's vehicle is a plausible Q_w too
    assert RANGES["Q_w"].contains(DEFAULT_VEHICLE.wheel_load)


def _vehicles_in(obj):
    if isinstance(obj, dict):
        if isinstance(obj.get("vehicle"), dict):
            yield obj["vehicle"]
        for v in obj.values():
            yield from _vehicles_in(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _vehicles_in(v)


def test_the_project_examples_are_plausible_vehicles():
    from app import examples
    from app.api.routes import sensitivity

    found = [v for f in sorted((ROOT / "examples").glob("*.json")) for v in _vehicles_in(json.loads(f.read_text()))]
    found += list(_vehicles_in(json.loads(json.dumps(vars(examples), default=lambda o: None))))
    found += list(_vehicles_in(sensitivity._EXAMPLES))
    assert {"gamma_e": 0.2} in found and {"k_yr": 1.0e8} in found  # app/examples.py
    for v in found:
        validate_overrides(v)


@pytest.mark.parametrize("name, value, unit, span, hint", [
    ("m_c", 40, "kg", "20000 to 70000 kg", "t for kg"),  # tonnes meant
    ("Q_w", 57.6, "N", "0 or 20000 to 130000 N", "kN for N"),  # kN meant
    ("sigma", 12, "m", "0.002 to 0.02 m", "mm for m"),  # millimetres meant
    ("mu", 0.9, "", "0.05 to 0.6", None),
    ("k_yb", -5.0, "N/m", "300000 to 5e+07 N/m", None),
    ("g", 6.25e16, "m/s^2", "9.78 to 9.84 m/s^2", None),
])
def test_a_value_outside_its_range_is_refused_naming_parameter_unit_and_range(name, value, unit, span, hint):
    with pytest.raises(ValueError) as e:
        validate_overrides({name: value})
    msg = str(e.value)
    assert msg.startswith(f"vehicle.{name} = {value:g}{' ' + unit if unit else ''} is outside the plausible range")
    assert span in msg
    assert RANGES[name].source in msg
    assert (hint in msg) if hint else "SI units" not in msg
    with pytest.raises(ValidationError, match=f"vehicle.{name}"):
        Scenario(**SCENARIO, vehicle={name: value})


def test_each_bound_alone_is_accepted_and_just_beyond_it_refused():
    for name, r in RANGES.items():
        for side, bound, beyond in (("lo", r.lo, r.lo - 1e-9 * max(r.lo, 1.0)), ("hi", r.hi, r.hi * (1 + 1e-9))):
            if (name, side) in RELATION:
                with pytest.raises(ValueError, match="rho_w"):
                    validate_overrides({name: bound})
            else:
                validate_overrides({name: bound})  # raises if refused
            if not (r.zero and side == "lo"):
                with pytest.raises(ValueError, match=f"vehicle.{name} = .* outside the plausible range"):
                    validate_overrides({name: beyond})
    validate_overrides({"Q_w": 0.0})  # 0: the wheel load from the masses
    with pytest.raises(ValueError, match="Q_w"):
        validate_overrides({"Q_w": 1.0})  # a 1 N wheel load is no vehicle


def test_all_bounds_together_still_make_a_contact():
    # the corners of the box (every parameter at its low, then at its high bound, the relation kept)
    for side in ("lo", "hi"):
        corner = {n: getattr(r, side) for n, r in RANGES.items() if n not in ("rho_w", "rho_r", "Q_w")}
        corner.update(rho_w=RANGES["rho_w"].hi if side == "hi" else 0.2, rho_r=0.1 if side == "hi" else 0.05)
        validate_overrides(corner)


def test_units_are_named_for_every_parameter():
    assert set(UNITS) == set(RANGES)


@pytest.mark.parametrize("command", [["run"], ["critical-speed", "--vehicle"], ["modes", "--speed-kmh", "100",
                                                                                   "--vehicle"]])
def test_cli_exits_2_naming_the_parameter_and_its_range(command, tmp_path, capsys):
    f = tmp_path / "in.json"
    f.write_text(json.dumps({**SCENARIO, "vehicle": {"m_c": 40}} if command == ["run"] else {"m_c": 40}))
    assert main([*command, str(f)]) == 2
    err = capsys.readouterr().err
    assert "vehicle.m_c = 40 kg is outside the plausible range 20000 to 70000 kg" in err


def test_the_documented_table_is_the_ranges():
    text = (ROOT / "docs" / "vehicle-parameters.md").read_text()
    for name, r in RANGES.items():
        row = next((line for line in text.splitlines() if line.startswith(f"| `{name}` |")), None)
        assert row is not None, name
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[3] == f"{'0 or ' if r.zero else ''}{r.lo:g}" and cells[4] == f"{r.hi:g}", (name, cells)
        assert cells[5] == r.source, name
