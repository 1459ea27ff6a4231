"""Units are declared in the result schema (issue 25 item 5): every number of a result document carries a
``unit`` in its JSON Schema, spelled as the exports spell it, so a client or generated code need not
guess what ``acceleration.front.max`` is in."""

from __future__ import annotations

from raildyn_core.report.export import units as export_units
from raildyn_core.schema.scenario import Result

#: Numbers without one unit, by schema path: a map of quantities in various units, and the auto
#: predictor's indicators (ratios against calibrated thresholds, described in their block).
WITHOUT_UNIT = {"Result.derived", "Fidelity.predicted"}
#: Blocks used for quantities of different units: the unit is on the property that uses them.
UNIT_AT_USE = {"PercentileAssessed": ("Percentiles", ("y_q_2m", "sum_y_2m_kn"))}


def _numeric(schema: dict, defs: dict) -> bool:
    """Whether a property holds numbers (itself, in a list, a map or a nullable of those)."""
    if "$ref" in schema:
        return False
    if schema.get("type") == "number":
        return True
    for key in ("anyOf", "oneOf"):
        if any(_numeric(s, defs) for s in schema.get(key, [])):
            return True
    for key in ("items", "additionalProperties"):
        if isinstance(schema.get(key), dict) and _numeric(schema[key], defs):
            return True
    return False


def _walk():
    root = Result.model_json_schema()
    defs = root.get("$defs", {})
    for name, model in [("Result", root), *defs.items()]:
        for prop, schema in (model.get("properties") or {}).items():
            yield name, prop, schema, _numeric(schema, defs)


def test_every_number_of_a_result_has_its_unit():
    missing = [f"{m}.{p}" for m, p, s, numeric in _walk()
               if numeric and "unit" not in s and f"{m}.{p}" not in WITHOUT_UNIT
               # the scenario's own track echoed in the result: the request schema's fields, units in names
               and not m.endswith("Track") and m != "ContactGeometry" and m not in UNIT_AT_USE]
    assert not missing, missing
    props = {(m, p): s for m, p, s, _ in _walk()}
    for owner, uses in UNIT_AT_USE.values():
        assert all("unit" in props[(owner, u)] for u in uses)


def test_units_match_the_exports_and_the_table():
    units = {(m, p): s["unit"] for m, p, s, _ in _walk() if "unit" in s}
    UNITS = export_units(["linear_acc_front_ms2", "linear_y_w1_right_kn", "linear_y_rel_w1_mm",  # noqa: N806
                          "linear_creepage_w1", "t_s"])
    # the same spelling as the time-series files' columns (export.UNITS: acc_front_ms2 in m/s^2, ...)
    assert units[("PointStats", "max")] == UNITS["linear_acc_front_ms2"] == "m/s^2"
    assert units[("SumYSummary", "max")] == UNITS["linear_y_w1_right_kn"] == "kN"
    assert units[("ModelResult", "max_lateral_displacement_mm")] == UNITS["linear_y_rel_w1_mm"] == "mm"
    assert units[("CreepageSummary", "max")] == UNITS["linear_creepage_w1"] == "1"
    assert units[("Result", "duration_s")] == UNITS["t_s"] == "s"
    # names that end in a unit say the same unit as the schema
    suffix = {"_ms2": "m/s^2", "_kn": "kN", "_mm": "mm", "_s": "s", "_hz": "Hz", "_m": "m", "_pct": "%", "_n": "N"}
    for (m, p), u in units.items():
        for suf, expected in suffix.items():
            if p.endswith(suf):
                assert u == expected, (m, p, u)
                break
