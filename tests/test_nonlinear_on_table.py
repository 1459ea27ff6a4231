"""The non-linear model on a contact table (issue #23 item 4, non-linear part).

The paper-equivalent circular profiles (tests/test_linear_on_table.py) have the paper cone's geometry at
small displacement, so on their table the non-linear model must give the paper geometry's non-linear
run; at small amplitude the linear and the non-linear model on one table must agree; a symmetric pair
must give a mirror-symmetric right-hand side; the flange is a Hertz contact that begins where the
table's contact point jumps to the flange.
"""

import math

import numpy as np
import pytest

from raildyn_core.contact.normal_load import AUX_N_1, AUX_N_2, N_AUX
from raildyn_core.contact.table_kernel import hertz_constant
from raildyn_core.contact.table_load import (
    H_APPROACH_1,
    H_HERTZ_1,
    H_ONSET_1,
    H_ONSET_2,
    H_SIN_1,
    HEAD,
    flange_contact,
)
from raildyn_core.models.nonlinear import rhs_numpy
from raildyn_core.models.params import DOF_NAMES, N_Q, N_STATE, mass_diagonal, pack
from raildyn_core.models.table_vehicle import nonlinear_table, on_geometry
from raildyn_core.schema.contact_geometry import ContactGeometry
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate
from raildyn_core.vehicle import DEFAULT_VEHICLE
from tests.test_linear_on_table import _paper_equivalent_geometry

HARMONIC = {"speed_kmh": 200, "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22},
            "duration_s": 12.0}


def _points(result, model):
    m = result.models[model]
    return [m.acceleration[p].max for p in ("centre", "front", "rear")] + \
        [m.acceleration[p].rms for p in ("centre", "front", "rear")] + [m.creepage.max]


def test_paper_equivalent_table_gives_the_papers_nonlinear_run():
    """Within 1.5 %: the table's constants match (45) and (20) to 0.13 % (test_linear_on_table) and its
    circles are linear to (A / 200 mm)^2; what the cone does not have is the levers' change e_w -+ d and
    Delta r's curvature, and the linear runs on the two geometries agree within 0.03 %."""
    a = simulate(Scenario.model_validate({**HARMONIC, "models": ["nonlinear"]})).result
    b = simulate(Scenario.model_validate({**HARMONIC, "models": ["linear", "nonlinear"],
                                          "contact_geometry": _paper_equivalent_geometry()})).result
    for pa, pb in zip(_points(a, "nonlinear"), _points(b, "nonlinear"), strict=True):
        assert pb == pytest.approx(pa, rel=0.015)
    # linear and non-linear on the same table agree at this small amplitude (the paper's Tables 3-4 spread)
    for pl, pn in zip(_points(b, "linear"), _points(b, "nonlinear"), strict=True):
        assert pn == pytest.approx(pl, rel=0.02)


def _s1002():
    g = ContactGeometry()
    v, c = on_geometry(DEFAULT_VEHICLE, g)
    P, T = nonlinear_table(v, pack(v, 160 / 3.6, c))
    return v, P, T


def _mirror(x):
    """y -> -y: every lateral, roll and yaw coordinate and rate changes sign; the spin states do not."""
    m = x.copy()
    m[:2 * N_Q] *= -1.0
    return m


def test_symmetric_pair_gives_a_mirror_symmetric_right_hand_side():
    _, P, T = _s1002()
    minv = 1.0 / mass_diagonal(P)
    rng = np.random.default_rng(23)
    ok = 0
    for _ in range(20):
        x = np.zeros(N_STATE)
        for j in range(4):  # wheelsets up to +-7 mm (across the flange onset), yaw and rates
            k = DOF_NAMES.index(f"y_w{j + 1}")
            x[k] = rng.uniform(-7e-3, 7e-3)
            x[k + 1] = rng.uniform(-0.5e-3, 0.5e-3)
            x[N_Q + k] = rng.uniform(-0.01, 0.01)
        x[:9] = rng.uniform(-0.5e-3, 0.5e-3, 9)
        x[2 * N_Q:] = rng.uniform(-0.01, 0.01, 4)
        z = rng.uniform(-0.5e-3, 0.5e-3, 4)
        zd = rng.uniform(-0.01, 0.01, 4)
        zdd = np.zeros(4)
        f, aux, st = rhs_numpy(x, z, zd, zdd, P, minv, T)
        fm, auxm, stm = rhs_numpy(_mirror(x), -z, -zd, zdd, P, minv, T)
        assert st == stm  # a wheel lift is mirrored too
        if st != 0:
            continue
        ok += 1
        scale = np.abs(f).max()
        assert np.allclose(_mirror(fm), f, rtol=1e-6, atol=1e-9 * scale)
        assert np.allclose(auxm[:, AUX_N_1], aux[:, AUX_N_2], rtol=1e-6)  # the wheels swap their loads
        assert np.allclose(auxm[:, AUX_N_2], aux[:, AUX_N_1], rtol=1e-6)
    assert ok >= 15


def test_centred_wheelset_carries_its_static_load_on_the_table():
    v, P, T = _s1002()
    minv = 1.0 / mass_diagonal(P)
    z = np.zeros(4)
    f, aux, st = rhs_numpy(np.zeros(N_STATE), z, z, z, P, minv, T)
    assert st == 0
    assert aux[:, AUX_N_1] * np.cos(T[2, T.shape[1] // 2]) == pytest.approx(v.wheel_load, rel=1e-3)
    assert np.abs(f[N_Q:2 * N_Q]).max() < 1e-6  # at rest on a symmetric pair: no lateral force
    assert aux.shape[1] == N_AUX


def test_hertz_constant_is_the_circular_closed_form_and_continuous_in_the_ratio():
    E, nu, R = 210e9, 0.3, 0.3
    e_star = E / (2 * (1 - nu**2))
    A = 1 / (2 * R)
    assert hertz_constant(5e4, A, A, E, nu) == pytest.approx(4 / 3 * e_star * math.sqrt(R), rel=1e-9)
    # an ellipse a hair off the circle (the elliptic branch of the solver) gives the same
    assert hertz_constant(5e4, A, A * (1 + 1e-6), E, nu) == pytest.approx(4 / 3 * e_star * math.sqrt(R), rel=1e-5)
    # Hertz: N = K delta^1.5 with K independent of the load
    assert hertz_constant(1e5, A, 20 * A, E, nu) == pytest.approx(hertz_constant(1e3, A, 20 * A, E, nu), rel=1e-9)


def test_flange_force_begins_at_the_tables_flange_jump_hertz_in_series_with_the_rail():
    _, _, T = _s1002()
    t = ContactGeometry().table(roll=True)
    left, right = t.flange_contact_y_mm()
    assert T[HEAD, H_ONSET_1] == pytest.approx(left * 1e-3) and T[HEAD, H_ONSET_2] == pytest.approx(right * 1e-3)
    on, k_rail = T[HEAD, H_ONSET_1], DEFAULT_VEHICLE.k_yr
    assert flange_contact(on - 1e-5, T, k_rail) == (0.0, 0.0, 0.0)
    assert flange_contact(0.0, T, k_rail) == (0.0, 0.0, 0.0)
    h = T[HEAD]
    prev = 0.0
    for excess in (0.05e-3, 0.5e-3, 2e-3):
        y, vert, _ = flange_contact(on + excess, T, k_rail)
        assert y > prev and vert > 0  # pushes the wheelset back (force -Y_sigma) and carries load upward
        prev = y
        # the rail gives way by u = Y / k_yr, Hertz takes the rest of the interference
        w = excess - y / k_rail
        assert y == pytest.approx(h[H_SIN_1] * h[H_HERTZ_1] * (h[H_APPROACH_1] * w) ** 1.5, rel=1e-9)
        assert y < k_rail * excess  # softer than the rail alone (in series)
        assert vert == pytest.approx(y / math.tan(math.asin(h[H_SIN_1])), rel=1e-9)
    assert prev > 0.8 * k_rail * 2e-3  # Hertz is far stiffer: at 2 mm the rail's spring dominates
    assert T[HEAD, H_APPROACH_1] < T[HEAD, H_SIN_1]  # the tread's slope takes part of the lateral motion
    yr, _, _ = flange_contact(T[HEAD, H_ONSET_2] - 0.5e-3, T, k_rail)
    yl, _, _ = flange_contact(on + 0.5e-3, T, k_rail)
    assert yr == pytest.approx(-yl, rel=1e-3)  # the right flange mirrors the left
    assert flange_contact(on + 1e-3, T, 0.0) == (0.0, 0.0, 0.0)  # no rail stiffness: no flange (as (10))


def test_an_isolated_defect_into_the_flange_is_mirror_symmetric_and_loads_the_flange():
    x = np.arange(0.0, 60.0, 0.25)
    zeta = np.where((x > 5) & (x < 15), 9.0 * np.sin(np.pi * (x - 5) / 10) ** 2, 0.0)  # a 9 mm, 10 m kink
    base = {"speed_kmh": 120, "models": ["nonlinear"], "duration_s": 4.0, "contact_geometry": {}}
    up = simulate(Scenario.model_validate({**base, "track": {"type": "measured", "x_m": x.tolist(),
                                                             "zeta_mm": zeta.tolist()}}))
    down = simulate(Scenario.model_validate({**base, "track": {"type": "measured", "x_m": x.tolist(),
                                                               "zeta_mm": (-zeta).tolist()}}))
    a, b = up.timeseries["nonlinear"], down.timeseries["nonlinear"]
    assert np.allclose(b.y_rel_mm, -a.y_rel_mm, atol=1e-6 * np.abs(a.y_rel_mm).max())
    assert np.allclose(b.flange_force_n, -a.flange_force_n, atol=1e-6 * np.abs(a.flange_force_n).max())
    r = up.result.models["nonlinear"]
    assert r.flange_contact and r.max_flange_force_n > 1e3
    # Nadal's limit at the profile's flange angle (S1002's 70 deg flank on the 60E1 gauge corner)
    assert r.safety.nadal.flange_angle_deg == pytest.approx(70.0, abs=0.5)
    assert r.safety.nadal.flange_angle_deg != 70.0
    # the flange began to carry load only beyond the table's onset
    onset = ContactGeometry().table(roll=True).flange_contact_y_mm()[0]
    touching = np.abs(a.flange_force_n) > 0
    assert np.all(np.abs(a.y_rel_mm[touching]) > abs(onset) - 1e-9)


def test_auto_on_profiles_runs_the_nonlinear_model_and_says_why():
    body = {"speed_kmh": 120, "track": {"type": "harmonic", "amplitude_mm": 1.0, "wavelength_m": 40},
            "models": ["auto"], "duration_s": 6.0, "contact_geometry": {}}
    r = simulate(Scenario.model_validate(body)).result
    assert r.fidelity.used == "nonlinear" and "contact_geometry" in r.fidelity.reason
    assert "nonlinear" in r.models and r.derived["linearisation_amplitude_mm"] == 3.0


def test_cli_nonlinear_flag_asks_for_the_hunting_search(tmp_path, capsys, monkeypatch):
    import json

    from raildyn_core.analysis.critical_speed import CriticalSpeedRequest
    from raildyn_core.cli.main import main

    asked = []
    monkeypatch.setattr(CriticalSpeedRequest, "run", lambda self: asked.append(self) or {"ok": True})
    f = tmp_path / "req.json"
    f.write_text(json.dumps({"contact_geometry": {}}))
    assert main(["critical-speed", str(f), "--nonlinear"]) == 0
    assert main(["critical-speed", str(f)]) == 0
    assert [r.nonlinear for r in asked] == [True, False]
    assert not isinstance(asked[0].contact_geometry, str)  # the profiles reach the search
