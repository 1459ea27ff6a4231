"""Sensitivities on a profile contact geometry (issue #23 item 5): the geometry's own parameters (gauge,
rail inclination, flange-back spacing, wheel diameter) and the vehicle's, on S1002 / 60E1 at 1435 mm, 1:40.

Each derivative is checked against central differences of the critical-speed search itself, the steps
against halving them, and the sign of d V_cr / d gauge against the conicity function it comes from.
"""

import pytest

from raildyn_core.analysis import geometry_sensitivity as gs
from raildyn_core.analysis.critical_speed import critical_speed
from raildyn_core.analysis.geometry_sensitivity import PREFIX, OnGeometry, with_parameter
from raildyn_core.analysis.modes import vehicle_on
from raildyn_core.analysis.sensitivity import PARAMETERS, critical_speed_derivatives, sensitivity
from raildyn_core.models.table_vehicle import _linearise, linearise
from raildyn_core.schema.contact_geometry import REPLACED_BY_GEOMETRY, ContactGeometry
from raildyn_core.vehicle import DEFAULT_VEHICLE

S1002 = ContactGeometry()


def _v_cr(geometry: ContactGeometry, vehicle: dict | None = None) -> float:
    return critical_speed(vehicle, contact_geometry=geometry)["critical_speed_kmh"]


@pytest.fixture(scope="module")
def doc():
    return sensitivity(contact_geometry={})


def _row(doc, name):
    (row,) = [r for r in doc["rows"] if r["parameter"] == name]
    return row


def test_wider_gauge_lowers_the_conicity_near_3_mm_and_raises_the_critical_speed(doc):
    # the conicity function first: EN 15302 at 2, 3 and 4 mm falls as the gauge widens about 1435 mm
    for amp in (2.0, 3.0, 4.0):
        g = [linearise(ContactGeometry(track_gauge_mm=x, linearisation_amplitude_mm=amp)).gamma_e
             for x in (1434.8, 1435.0, 1435.2)]
        assert g[0] > g[1] > g[2]
    # hence (Klingel: a lower conicity hunts later) a positive d V_cr / d gauge
    row = _row(doc, PREFIX + "track_gauge_mm")
    assert row["critical_speed_derivative"] > 0 and row["critical_speed_elasticity"] > 0
    assert row["unit"] == "mm" and row["value"] == 1435.0 and row["note"] == ""


def test_gauge_elasticity_agrees_with_two_critical_speed_searches(doc):
    h = 0.1
    lo, hi = (_v_cr(with_parameter(S1002, "track_gauge_mm", 1435.0 + s)) for s in (-h, h))
    fd = (hi - lo) / (2 * h) * 1435.0 / doc["critical_speed_kmh"]
    assert _row(doc, PREFIX + "track_gauge_mm")["critical_speed_elasticity"] == pytest.approx(fd, rel=0.01)


@pytest.mark.parametrize("name", ["rail_inclination", "flange_back_spacing_mm", "wheel_diameter_mm"])
def test_other_geometry_elasticities_agree_with_critical_speed_searches(doc, name):
    p0, h = getattr(S1002, name), gs.GEOMETRY_STEPS[name]
    lo, hi = (_v_cr(with_parameter(S1002, name, p0 + s)) for s in (-h, h))
    fd = (hi - lo) / (2 * h) * p0 / doc["critical_speed_kmh"]
    assert _row(doc, PREFIX + name)["critical_speed_elasticity"] == pytest.approx(fd, rel=0.02, abs=1e-3)


def test_halving_the_geometry_steps_changes_the_elasticities_by_less_than_the_stated_tolerance(monkeypatch):
    v = vehicle_on(None, S1002)
    v_cr = _v_cr(S1002)
    on = OnGeometry(DEFAULT_VEHICLE, S1002)
    full = critical_speed_derivatives(v, v_cr, on)["derivatives"]
    monkeypatch.setattr(gs, "GEOMETRY_STEPS", {k: 0.5 * s for k, s in gs.GEOMETRY_STEPS.items()})
    half = critical_speed_derivatives(v, v_cr, on)["derivatives"]
    # the inclination's V_cr steps every 1e-4 or so (geometry_sensitivity): known to about 10 %
    for name, tol in (("track_gauge_mm", 0.01), ("flange_back_spacing_mm", 0.01), ("wheel_diameter_mm", 0.01),
                      ("rail_inclination", 0.15)):
        assert half[PREFIX + name] == pytest.approx(full[PREFIX + name], rel=tol)


@pytest.mark.parametrize("name", ["a_b", "k_yb", "J_zb", "m_b", "E", "Q_w"])
def test_vehicle_elasticities_on_profiles_agree_with_critical_speed_searches(doc, name):
    # E and the wheel load act through the table's Hertz ellipse and Kalker coefficients (rebuilt)
    row = _row(doc, name)
    p0 = row["value"]
    lo, hi = (_v_cr(S1002, {name: p0 * (1 + s)}) for s in (-0.01, 0.01))
    fd = (hi - lo) / (0.02 * p0) * p0 / doc["critical_speed_kmh"]
    assert row["critical_speed_elasticity"] == pytest.approx(fd, rel=0.01, abs=2e-4)


def test_rows_on_profiles_leave_out_what_the_geometry_gives_and_say_where_it_linearised(doc):
    names = [r["parameter"] for r in doc["rows"]]
    assert not set(names) & set(REPLACED_BY_GEOMETRY)
    assert set(names) == ({p for p in PARAMETERS if p not in REPLACED_BY_GEOMETRY}
                          | {PREFIX + n for n in gs.GEOMETRY_STEPS})
    assert doc["linearisation"]["linearisation_amplitude_mm"] == 3.0
    assert doc["critical_speed_kmh"] == pytest.approx(_v_cr(S1002), rel=1e-9)
    assert "contact_geometry" in doc["method"]


def test_a_step_across_the_contact_point_jump_is_flagged():
    # 1434.6 mm is 0.06 mm above the gauge where the centred contact point jumps towards the flange root
    # (gamma_w 0.027 -> 0.063 at 1434.54 mm): the backward difference (to 1434.4 mm) crosses it
    g = ContactGeometry(track_gauge_mm=1434.6)
    assert linearise(with_parameter(g, "track_gauge_mm", 1434.5)).gamma_w > 2 * linearise(g).gamma_w
    d = critical_speed_derivatives(vehicle_on(None, g), _v_cr(g), OnGeometry(DEFAULT_VEHICLE, g))
    assert "jump" in d["notes"][PREFIX + "track_gauge_mm"]
    assert d["notes"][PREFIX + "wheel_diameter_mm"] == ""  # smooth: no jump


def test_paper_default_answers_unchanged_and_overrides_refused():
    a, b = sensitivity(), sensitivity(contact_geometry="paper")
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b and "linearisation" not in a
    assert [r["parameter"] for r in a["rows"]].count("gamma_e") == 1
    with pytest.raises(ValueError, match="gamma_e"):
        sensitivity({"gamma_e": 0.2}, contact_geometry={})


def test_the_gauge_step_spans_whole_periods_of_the_tables_grid(monkeypatch, doc):
    # on a table sampled 4x finer the staircase of the grid is 4x smaller: its central difference over
    # +-0.1 mm is the trend the 0.2 mm step of the default grid gives (half a period, 0.05 mm, is 1.3 % off)
    coarse = _row(doc, PREFIX + "track_gauge_mm")["critical_speed_derivative"]
    table = ContactGeometry.table
    monkeypatch.setattr(ContactGeometry, "table", lambda self, *, roll, y_max_mm=12.0, dy_mm=0.05:
                        table(self, roll=roll, y_max_mm=y_max_mm, dy_mm=dy_mm / 4))
    _linearise.cache_clear()  # the linearisations are cached by geometry: keep the fine ones to this test
    try:
        lo, hi = (_v_cr(ContactGeometry(track_gauge_mm=1435.0 + s)) for s in (-0.1, 0.1))
    finally:
        _linearise.cache_clear()
    assert (hi - lo) / 0.2 == pytest.approx(coarse, rel=0.005)


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_cli_sensitivity_on_profiles_and_the_tornado_shows_the_geometry(tmp_path, capsys, doc):
    import json

    from raildyn_core.cli.main import main

    geo = tmp_path / "g.json"
    geo.write_text(json.dumps({"contact_geometry": {}}))
    fig = tmp_path / "tornado.svg"
    assert main(["sensitivity", "--contact-geometry", str(geo), "--figure", str(fig)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["critical_speed_kmh"] == pytest.approx(doc["critical_speed_kmh"], abs=1e-9)
    assert _row(out, PREFIX + "track_gauge_mm")["critical_speed_elasticity"] > 0
    assert b"track_gauge_mm" in fig.read_bytes()
