"""The linear model on a contact table (issue #23 item 4, linear part).

A pair of circular profiles built to the paper's small-displacement geometry (hollow wheel rho_w = 500 mm
on a rail crown rho_r = 300 mm touching at gamma_w = 0.0495 with contact points e_w = 754 mm from the
centre, rolling radius 459.8 mm, no inclination) has the paper's gamma_e = rho_w gamma_w / (rho_w - rho_r),
eq. (45)'s eps_r and eps_w and the roll coefficient of (20) (Wickens' circular-profile relations, checked
on the table itself in test_contact_table.py). Run on its table, the linear model must give the paper
geometry's modes, critical speed and a harmonic run's accelerations within 1 %: the constants come from
the profiles, not from the vehicle's Table 2 entries.
"""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from raildyn_core.analysis.conicity import ConicityRequest, conicity
from raildyn_core.analysis.critical_speed import critical_speed
from raildyn_core.analysis.modes import modes
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate

RHO_W, RHO_R, GAMMA_W, E_W, R_W = 500.0, 300.0, 0.0495, 754.0, 459.8  # vehicle.py defaults, mm
GAUGE = 1435.0
# small against the profiles' scale (rho_w - rho_r = 200 mm): circles are linear to ~(A / 200 mm)^2
AMPLITUDE_MM = 0.5


def _paper_equivalent_geometry(amplitude_mm: float = AMPLITUDE_MM) -> dict:
    y = np.round(np.arange(-40.0, 60.0 + 1e-9, 0.02), 9)
    c_w = RHO_W * math.sin(GAMMA_W)  # the wheel circle's centre: its normal at y = 0 tilts by gamma_w
    z_w = np.sqrt(RHO_W**2 - (y - c_w) ** 2) - math.sqrt(RHO_W**2 - c_w**2)
    yr = np.round(np.arange(-35.0, 35.0 + 1e-9, 0.01), 9)
    # the rail's gauge point is its first point (the crown drops < 14 mm): track Y = G/2 + 35 + y
    c_r = (E_W - GAUGE / 2 - 35.0) + RHO_R * math.sin(GAMMA_W)
    z_r = np.sqrt(RHO_R**2 - (yr - c_r) ** 2) - RHO_R
    return {"wheel_profile": {"y_mm": y.tolist(), "z_mm": z_w.tolist()},
            "rail_profile": {"y_mm": yr.tolist(), "z_mm": z_r.tolist()},
            "track_gauge_mm": GAUGE, "rail_inclination": 0.0, "flange_back_spacing_mm": 2 * (E_W - 70.0),
            "wheel_diameter_mm": 2 * R_W, "linearisation_amplitude_mm": amplitude_mm}


def _matched(paper: list[complex], table: list[complex]) -> float:
    """Largest |lambda_table - lambda_paper| / |lambda_paper| over the paper's eigenvalues, each matched to
    the nearest of the table's."""
    t = np.asarray(table)
    return max(float(np.min(np.abs(t - p)) / abs(p)) for p in paper)


def test_paper_equivalent_table_gives_the_papers_modes_and_critical_speed():
    g = _paper_equivalent_geometry()
    for speed in (100.0, 200.0):
        a, b = modes(speed), modes(speed, contact_geometry=g)
        ev = [[complex(m["eigenvalue_re"], m["eigenvalue_im"]) for m in d["modes"]] for d in (a, b)]
        assert _matched(ev[0], ev[1]) < 0.01
        assert b["linearisation"]["linearisation_amplitude_mm"] == AMPLITUDE_MM
    paper, table = critical_speed(), critical_speed(contact_geometry=g)
    assert table["critical_speed_kmh"] == pytest.approx(paper["critical_speed_kmh"], rel=0.01)
    assert table["frequency_hz"] == pytest.approx(paper["frequency_hz"], rel=0.01)
    lin = table["linearisation"]
    assert lin["equivalent_conicity"] == pytest.approx(RHO_W * GAMMA_W / (RHO_W - RHO_R), rel=0.01)
    assert lin["gamma_w"] == pytest.approx(GAMMA_W, rel=0.01)
    assert lin["e_w_m"] == pytest.approx(E_W / 1e3, rel=1e-3)
    assert "linearisation" not in paper  # the cone has no amplitude


def test_paper_equivalent_table_gives_a_harmonic_runs_accelerations():
    base = {"speed_kmh": 200, "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22},
            "models": ["linear"], "duration_s": 12.0}
    a = simulate(Scenario.model_validate(base)).result
    b = simulate(Scenario.model_validate({**base, "contact_geometry": _paper_equivalent_geometry()})).result
    for point in ("centre", "front", "rear"):
        pa, pb = a.models["linear"].acceleration[point], b.models["linear"].acceleration[point]
        assert pb.max == pytest.approx(pa.max, rel=0.01)
        assert pb.rms == pytest.approx(pa.rms, rel=0.01)
    assert b.models["linear"].creepage.max == pytest.approx(a.models["linear"].creepage.max, rel=0.01)
    assert b.derived["linearisation_amplitude_mm"] == AMPLITUDE_MM  # the result says where it linearised
    assert "linearisation_amplitude_mm" not in a.derived


def test_conicity_used_is_the_en15302_value_at_the_stated_amplitude():
    # S1002 / 60E1 at 1:40: the conicity changes with the amplitude (a contact jump near the centre), and
    # the linear model takes the EN 15302 value at the amplitude the geometry states
    seen = []
    for amp in (2.0, 4.0):
        lin = critical_speed(contact_geometry={"linearisation_amplitude_mm": amp})["linearisation"]
        en = conicity(ConicityRequest(amplitudes_mm=[amp]))["equivalent_conicity"][0]
        assert lin["equivalent_conicity"] == pytest.approx(en, rel=1e-4)
        assert lin["linearisation_amplitude_mm"] == amp
        seen.append(lin["equivalent_conicity"])
    assert abs(seen[0] - seen[1]) > 0.01


def test_higher_conicity_at_the_same_profiles_lowers_the_linear_critical_speed():
    # the kinematic (Klingel) frequency grows as sqrt(gamma_e): S1002 / 60E1 at 1:40 gives a higher
    # conicity on a tighter gauge (docs/contact-geometry.md), so bogie hunting starts at a lower speed
    tight = critical_speed(contact_geometry={"track_gauge_mm": 1432.0})
    wide = critical_speed(contact_geometry={"track_gauge_mm": 1440.0})
    assert tight["linearisation"]["equivalent_conicity"] > wide["linearisation"]["equivalent_conicity"]
    assert tight["critical_speed_kmh"] < wide["critical_speed_kmh"]


def test_paper_default_leaves_the_scenario_and_its_fingerprint_as_before():
    base = {"speed_kmh": 100, "track": {"type": "harmonic", "amplitude_mm": 3, "frequency_hz": 0.78}}
    s, p = Scenario.model_validate(base), Scenario.model_validate({**base, "contact_geometry": "paper"})
    assert "contact_geometry" not in s.model_dump(mode="json")
    assert s.fingerprint() == p.fingerprint()
    g = Scenario.model_validate({**base, "models": ["linear"], "contact_geometry": {}})
    assert g.fingerprint() != s.fingerprint()
    assert Scenario.model_validate_json(g.canonical_json()) == g


@pytest.mark.parametrize("name, value", [("gamma_e", 0.2), ("gamma_w", 0.05), ("rho_w", 0.6), ("r_w", 0.45),
                                         ("k_yr", 5e7)])
def test_overrides_the_geometry_replaces_are_refused_naming_them(name, value):
    body = {"speed_kmh": 100, "track": {"type": "harmonic", "amplitude_mm": 3, "frequency_hz": 0.78},
            "models": ["linear"], "contact_geometry": {}, "vehicle": {name: value, "m_c": 30000.0}}
    with pytest.raises(ValidationError) as e:
        Scenario.model_validate(body)
    (err,) = e.value.errors()
    msg = err["msg"]
    assert name in msg and "m_c" not in msg and "contact_geometry" in msg
    with pytest.raises(ValueError, match=name):
        critical_speed({name: value}, contact_geometry={})
    Scenario.model_validate({**body, "contact_geometry": "paper", "vehicle": {"gamma_e": 0.2}})  # fine on the cone


def test_nonlinear_model_on_profiles_is_refused_naming_the_field():
    body = {"speed_kmh": 100, "track": {"type": "harmonic", "amplitude_mm": 3, "frequency_hz": 0.78},
            "contact_geometry": {}}
    for models in (["linear", "nonlinear"], ["auto"]):
        with pytest.raises(ValidationError, match="models"):
            Scenario.model_validate({**body, "models": models})
    with pytest.raises(ValueError, match="nonlinear"):
        critical_speed(contact_geometry={}, include_nonlinear=True)


def test_cli_critical_speed_request_file_on_profiles_and_refusal(tmp_path, capsys):
    import json

    from raildyn_core.cli.main import main

    f = tmp_path / "req.json"
    f.write_text(json.dumps({"contact_geometry": _paper_equivalent_geometry()}))
    assert main(["critical-speed", str(f)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["critical_speed_kmh"] == pytest.approx(critical_speed()["critical_speed_kmh"], rel=0.01)
    assert doc["linearisation"]["linearisation_amplitude_mm"] == AMPLITUDE_MM
    f.write_text(json.dumps({"vehicle": {"gamma_w": 0.05}, "contact_geometry": {}}))
    assert main(["critical-speed", str(f)]) == 2
    assert "gamma_w" in capsys.readouterr().err


def test_stochastic_analysis_runs_on_the_table_it_is_given():
    from raildyn_core.analysis.stochastic import stochastic

    base = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1"}, "models": ["linear"]}
    a = stochastic(base)
    b = stochastic({**base, "contact_geometry": _paper_equivalent_geometry()})
    for point, rms in a["acceleration_rms"].items():
        assert b["acceleration_rms"][point] == pytest.approx(rms, rel=0.01)
    assert b["linearisation"]["linearisation_amplitude_mm"] == AMPLITUDE_MM and "linearisation" not in a
    c = stochastic({**base, "contact_geometry": {}})  # S1002 / 60E1: another conicity, another response
    assert c["acceleration_rms"]["centre"] != pytest.approx(a["acceleration_rms"]["centre"], rel=0.01)
