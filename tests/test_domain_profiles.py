"""The applicability domain on a profile contact geometry (issue #23 item 5).

The paper default must be untouched; a table built to the paper's small-displacement geometry
(tests/test_linear_on_table.py) must give the paper's domain; and on S1002 / 60E1 the linear model's
domain keeps the properties a linear model has: amplitude proportional to the creepage limit, the
flange criterion at the table's own flange onset.
"""

import math

import pytest
from pydantic import ValidationError

from raildyn_core.analysis import DomainRequest, domain
from raildyn_core.analysis.frequency_response import harmonic_response
from raildyn_core.analysis.modes import linear_system, vehicle_on
from tests.test_linear_on_table import _paper_equivalent_geometry

HARMONIC = {"speeds_kmh": [100, 200], "track": {"type": "harmonic", "frequencies_hz": [0.46, 0.78, 1.21]}}


def test_paper_default_request_and_rows_are_unchanged():
    req = DomainRequest.model_validate(HARMONIC)
    assert "contact_geometry" not in req.model_dump(mode="json")  # stored requests (and their ids) as before
    one = {"speeds_kmh": [100], "track": {"type": "harmonic", "frequencies_hz": [1.21]}, "model": "linear"}
    a, b = domain(one), domain({**one, "contact_geometry": "paper"})
    assert a["rows"] == b["rows"]  # bitwise: the same floats
    assert "linearisation" not in a and "linearisation_amplitude_mm" not in a["rows"][0]


def test_a_table_with_the_papers_small_displacement_geometry_gives_the_papers_domain():
    g = _paper_equivalent_geometry()
    req = {**HARMONIC, "model": "linear"}
    paper, table = domain(req), domain({**req, "contact_geometry": g})
    assert table["half_clearance_mm"] == paper["half_clearance_mm"]  # circles: no flange, the paper's sigma
    assert table["linearisation"]["linearisation_amplitude_mm"] == g["linearisation_amplitude_mm"]
    for p, t in zip(paper["rows"], table["rows"], strict=True):
        assert t["limited_by"] == p["limited_by"]
        assert t["max_valid_amplitude_mm"] == pytest.approx(p["max_valid_amplitude_mm"], rel=0.01)
        assert t["linearisation_amplitude_mm"] == g["linearisation_amplitude_mm"]


def test_the_nonlinear_model_on_that_table_gives_the_papers_creepage_bounded_limits():
    # a low creepage limit keeps the amplitudes small (2.6 and 6 mm), where the circles follow the cone;
    # 1.5 %: the non-linear runs on this table agree with the cone's to that (test_nonlinear_on_table.py).
    # Flange-bounded rows (5-11 mm at the default limit) differ more: measured 5-6 %
    req = {"speeds_kmh": [100, 200], "track": {"type": "harmonic", "frequencies_hz": [0.78]},
           "creepage_limit": 0.0003}
    paper, table = domain(req)["rows"], domain({**req, "contact_geometry": _paper_equivalent_geometry()})["rows"]
    for p, t in zip(paper, table, strict=True):
        assert p["limited_by"] == t["limited_by"] == "creepage"
        assert t["max_valid_amplitude_mm"] == pytest.approx(p["max_valid_amplitude_mm"], rel=0.015)


def test_linear_domain_on_s1002_scales_with_the_limit_and_uses_the_tables_flange():
    req = {**HARMONIC, "model": "linear", "contact_geometry": {}}
    tables = {lim: domain({**req, "creepage_limit": lim}) for lim in (0.0015, 0.00075)}
    v = vehicle_on(None, {})
    half = v.linearisation.flange_y_mm
    assert tables[0.0015]["half_clearance_mm"] == pytest.approx(half, rel=1e-12)
    for a, b in zip(tables[0.0015]["rows"], tables[0.00075]["rows"], strict=True):
        P, A, B = linear_system(a["speed_kmh"], v)
        fr = harmonic_response(P, A, B, a["frequency_hz"])
        c1, y1 = float(fr["creepage"].max()), float(fr["displacement_m"].max() * 1e3)
        # the linear estimate is the table vehicle's own frequency response, and the search confirms it
        assert a["linear_estimate_mm"] == pytest.approx(min(0.0015 / c1, half / y1), rel=1e-9)
        assert a["max_valid_amplitude_mm"] == pytest.approx(a["linear_estimate_mm"], rel=0.011)
        if b["limited_by"] == "creepage":  # halving the creepage limit halves a creepage-bounded amplitude
            assert a["limited_by"] == "creepage"
            assert b["max_valid_amplitude_mm"] == pytest.approx(0.5 * a["max_valid_amplitude_mm"], rel=0.011)
            assert b["creepage_at_limit"] < 0.00075
        else:
            assert b["displacement_mm_at_limit"] <= half
        assert a["linearisation_amplitude_mm"] == 3.0


def test_a_larger_linearisation_amplitude_lowers_the_conicity_and_moves_the_domain():
    # S1002 / 60E1 at 1435 mm: the EN 15302 conicity falls from 3 to 4 mm (a row's limit changes with it)
    req = {"speeds_kmh": [100], "track": {"type": "harmonic", "frequencies_hz": [0.78]}, "model": "linear"}
    d3 = domain({**req, "contact_geometry": {"linearisation_amplitude_mm": 3.0}})
    d4 = domain({**req, "contact_geometry": {"linearisation_amplitude_mm": 4.0}})
    assert d4["linearisation"]["equivalent_conicity"] < d3["linearisation"]["equivalent_conicity"]
    assert d4["rows"][0]["linearisation_amplitude_mm"] == 4.0
    assert not math.isclose(d4["rows"][0]["max_valid_amplitude_mm"], d3["rows"][0]["max_valid_amplitude_mm"],
                            rel_tol=1e-3)


@pytest.mark.parametrize(("name", "value"), [("gamma_e", 0.2), ("sigma", 0.01), ("r_w", 0.45)])
def test_overrides_the_geometry_replaces_are_refused_naming_them(name, value):
    with pytest.raises(ValidationError) as e:
        DomainRequest.model_validate({**HARMONIC, "vehicle": {name: value}, "contact_geometry": {}})
    (err,) = e.value.errors()
    assert name in err["msg"] and "contact_geometry" in err["msg"] and err["ctx"]["field"] == "vehicle"
    DomainRequest.model_validate({**HARMONIC, "vehicle": {name: value}})  # on the cone they are the vehicle's


def test_random_and_isolated_rows_run_on_the_table():
    # the random row's runs are scenarios on the profiles: their creepage is the table's, not the cone's
    req = {"speeds_kmh": [160], "track": {"type": "random", "qualities": ["QN1"], "length_m": 2000}}
    (p,), (t,) = domain(req)["rows"], domain({**req, "contact_geometry": {}})["rows"]
    assert t["linearisation_amplitude_mm"] == 3.0 and "linearisation_amplitude_mm" not in p
    assert t["max_creepage_linear"] != pytest.approx(p["max_creepage_linear"], rel=0.05)
    (row,) = domain({"speeds_kmh": [160], "track": {"type": "isolated"}, "model": "linear",
                     "contact_geometry": {}})["rows"]
    assert row["linearisation_amplitude_mm"] == 3.0 and row["limited_by"] in ("creepage", "flange")
    # the linear model is linear on the table too: its limit is its own 1 mm run scaled
    assert row["max_valid_amplitude_mm"] == pytest.approx(row["linear_estimate_mm"], rel=0.011)
