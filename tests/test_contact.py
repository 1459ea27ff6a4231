"""Wheel-rail contact laws against published values and the limits they must reach."""

import math

import numpy as np
import pytest

from raildyn_core.contact import hertz, kalker
from raildyn_core.contact.flange import flange_force
from raildyn_core.contact.normal_load import N_AUX, OK, wheelset_forces
from raildyn_core.contact.polach import creep_forces
from raildyn_core.models.params import pack
from raildyn_core.vehicle import DEFAULT_VEHICLE, contact_constants

V0 = DEFAULT_VEHICLE
C0 = contact_constants(V0)


@pytest.mark.parametrize(
    "ab, nu, expected",
    [
        (0.5, 0.25, (3.62, 3.01, 0.929)),  # Kalker 1990, Table E.3, a/b = 0.5
        (0.1, 0.0, (2.51, 2.51, 0.334)),
        (1.0, 0.5, (5.20, 3.98, 1.63)),
        (2.0, 0.25, (5.10, 4.90, 2.62)),  # b/a = 0.5
        (10.0, 0.5, (12.9, 16.0, 18.0)),  # b/a = 0.1
    ],
)
def test_kalker_table_returns_published_values(ab, nu, expected):
    assert kalker.coefficients(ab, nu) == pytest.approx(expected, rel=1e-9)


def test_kalker_is_continuous_through_a_equals_b():
    lo = kalker.coefficients(1.0 - 1e-9, 0.3)
    hi = kalker.coefficients(1.0 + 1e-9, 0.3)
    assert lo == pytest.approx(hi, rel=1e-6)


def test_kalker_refuses_ratios_outside_the_table():
    with pytest.raises(ValueError, match="outside Kalker's table"):
        kalker.coefficients(0.05, 0.3)


def test_hertz_circular_limit_matches_closed_form():
    # equal curvatures: a = (3 N R / (4 E*))^(1/3) with R = 1 / (2 A) (Johnson 1985, eq. 4.22)
    N, A, E, nu = 50e3, 1.0, 210e9, 0.3
    a, b = hertz.semi_axes(N, A, A * (1 + 1e-12), E, nu)
    E_star = E / (2 * (1 - nu**2))
    assert a == pytest.approx((3 * N * (0.5 / A) / (4 * E_star)) ** (1 / 3), rel=1e-6)
    assert b == pytest.approx(a, rel=1e-6)


def test_hertz_semi_axes_scale_as_cube_root_of_load_and_follow_curvature_ratio():
    A, B = C0.hertz_A, C0.hertz_B
    a1, b1 = hertz.semi_axes(50e3, A, B, 210e9, 0.3)
    a8, b8 = hertz.semi_axes(400e3, A, B, 210e9, 0.3)
    assert a8 / a1 == pytest.approx(2.0, rel=1e-9) and b8 / b1 == pytest.approx(2.0, rel=1e-9)
    # larger curvature, shorter axis; Johnson's approximation b/a ~ (A/B)^(2/3) (Johnson 1985, section 4.2), within 5 %
    assert a1 < b1
    assert (a1 / b1) == pytest.approx((B / A) ** (2 / 3), rel=0.05)
    # and the pressure integrates back to the load: p0 = 3 N / (2 pi a b) must give A from (3.59)
    from scipy.special import ellipe, ellipk

    m = 1 - (a1 / b1) ** 2
    E_star = 210e9 / (2 * (1 - 0.3**2))
    p0 = 3 * 50e3 / (2 * math.pi * a1 * b1)
    A_major = p0 * a1 / (E_star * m * b1**2) * (ellipk(m) - ellipe(m))
    assert A_major == pytest.approx(B, rel=1e-8)


def _brentq_semi_axes(N, A, B, E_mod, nu, *, carlson=True):
    """Reference: scipy's brentq on Johnson's eq. 3.59; by default in u = ln p on the Carlson form (no K - E
    cancellation), else the former implementation (brentq in m on K and E)."""
    from scipy.optimize import brentq
    from scipy.special import ellipe, ellipk, elliprd

    E_star = E_mod / (2 * (1 - nu**2))
    small, large = min(A, B), max(A, B)
    r = large / small
    if carlson:
        u = brentq(lambda u: math.log(elliprd(0, 1, math.exp(u)) / elliprd(0, math.exp(u), 1) / r),
                   math.log(1e-15), 0.0, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500)
        p = math.exp(u)
        k_minus_e_over_m = elliprd(0, p, 1) / 3
    else:
        def ratio(m):
            K, E = ellipk(m), ellipe(m)
            return (E / (1 - m) - K) / (K - E)
        m = brentq(lambda m: ratio(m) - r, 1e-12, 1 - 1e-15, xtol=1e-15, rtol=1e-14)
        p, k_minus_e_over_m = 1 - m, (ellipk(m) - ellipe(m)) / m
    major = (3 * N * k_minus_e_over_m / (2 * math.pi * E_star * small)) ** (1 / 3)
    return (major, major * math.sqrt(p)) if A <= B else (major * math.sqrt(p), major)


_RATIOS = np.concatenate([1 + np.logspace(-8.5, 0, 35), np.logspace(0.05, 12, 60)])


@pytest.mark.parametrize("r", _RATIOS)
def test_hertz_newton_matches_brentq_over_the_whole_range_of_curvature_ratios(r):
    for A, B in ((0.7, 0.7 * r), (0.7 * r, 0.7)):  # both orientations
        got = hertz.semi_axes(80e3, A, B, 210e9, 0.3)
        assert got == pytest.approx(_brentq_semi_axes(80e3, A, B, 210e9, 0.3), rel=1e-12, abs=0)


@pytest.mark.parametrize("r", [1.001, 1.1, 1.63, 3.0, 30.0, 1e3])
def test_hertz_newton_matches_the_former_brentq_in_m_where_that_was_accurate(r):
    # near r = 1 its K - E cancelled (at r = 1 + 1e-6 brentq stopped at m ~ 1e-12, not 1.3e-6), and
    # above ~1e4 m's spacing near 1 limited b/a to ~1e-11
    got = hertz.semi_axes(80e3, 0.7, 0.7 * r, 210e9, 0.3)
    assert got == pytest.approx(_brentq_semi_axes(80e3, 0.7, 0.7 * r, 210e9, 0.3, carlson=False), rel=1e-12, abs=0)


def test_hertz_is_continuous_where_the_circular_closed_form_takes_over():
    below = hertz.semi_axes(50e3, 1.0, 1 + 0.99e-9, 210e9, 0.3)
    above = hertz.semi_axes(50e3, 1.0, 1 + 1.01e-9, 210e9, 0.3)
    assert below[0] == below[1] and above[0] > above[1]
    assert above == pytest.approx(below, rel=2e-9)


@pytest.mark.parametrize("N, A, B", [(0.0, 1.0, 1.0), (1.0, -1.0, 1.0), (1.0, 1.0, math.nan), (1.0, math.inf, 1.0),
                                     (1.0, 1.0, 1e14)])
def test_hertz_refuses_bad_input(N, A, B):
    with pytest.raises(ValueError, match="Hertz contact"):
        hertz.semi_axes(N, A, B, 210e9, 0.3)


def _args(N=C0.Q_w, nu_x=0.0, nu_y=0.0, nu_s=0.0, mu=V0.mu):
    return N, C0.a, C0.b, nu_x, nu_y, nu_s, mu, V0.G, C0.C11, C0.C22, C0.C23


@pytest.mark.parametrize("nu", [1e-7, 1e-6])
def test_polach_tends_to_kalker_at_small_creepage(nu):
    tx, ty = creep_forces(*_args(nu_x=nu))
    assert tx == pytest.approx(-C0.f11 * nu, rel=1e-4) and ty == 0.0
    tx, ty = creep_forces(*_args(nu_y=nu))
    assert ty == pytest.approx(-C0.f22 * nu, rel=1e-4) and tx == 0.0
    # lateral plus spin (same sign, so the spin-corrected creepage applies): Kalker's (39)
    spin = 2.0 * nu / C0.a
    tx, ty = creep_forces(*_args(nu_y=nu, nu_s=spin))
    assert ty == pytest.approx(-C0.f22 * nu - C0.f23 * spin, rel=1e-3)


def test_polach_saturates_at_mu_N():
    for direction in ((1, 0), (0, 1), (0.6, 0.8)):
        tx, ty = creep_forces(*_args(nu_x=0.5 * direction[0], nu_y=0.5 * direction[1]))
        assert math.hypot(tx, ty) == pytest.approx(V0.mu * C0.Q_w, rel=1e-3)
        assert math.hypot(tx, ty) <= V0.mu * C0.Q_w


def test_polach_is_odd_in_creepage():
    a = creep_forces(*_args(nu_x=3e-3, nu_y=-1e-3, nu_s=0.05))
    b = creep_forces(*_args(nu_x=-3e-3, nu_y=1e-3, nu_s=-0.05))
    assert a == pytest.approx(tuple(-x for x in b), rel=1e-12)


def test_polach_in_the_load_scale_gives_the_same_forces():
    """The normal-load iteration's form (load N = Q f^3, the load-independent factors once per wheel) is
    Polach's law at the ellipse a0 f, b0 f: the same forces to rounding, over loads from 0.2 to 3 Q_w,
    creepages from the linear range to saturation, spin of both signs (with and without the
    spin-corrected lateral creepage)."""
    from raildyn_core.contact.polach import creep_coefficient, creep_forces_scaled, scaled_constants, spin_factor

    rng = np.random.default_rng(5)
    k_spin = spin_factor(C0.a / C0.b)
    worst = 0.0
    for _ in range(3000):
        N = C0.Q_w * rng.uniform(0.2, 3.0)
        nu_x, nu_y = rng.choice([-1, 1], 2) * 10.0 ** rng.uniform(-7, -0.5, 2)
        nu_s = rng.choice([-1, 1]) * 10.0 ** rng.uniform(-4, 0)
        f = (N / C0.Q_w) ** (1.0 / 3.0)
        ref = creep_forces(N, C0.a * f, C0.b * f, nu_x, nu_y, nu_s, V0.mu, V0.G, C0.C11, C0.C22, C0.C23)
        kk, kks = scaled_constants(V0.mu, C0.Q_w, V0.G, C0.a, C0.b, creep_coefficient(nu_x, nu_y, C0.C11, C0.C22),
                                   C0.C23, k_spin)
        got = creep_forces_scaled(N, f, 1.0 / f, nu_x, nu_y, nu_s, V0.mu, C0.a, kk, kks, k_spin)
        scale = math.hypot(*ref)
        assert scale > 0.0
        worst = max(worst, abs(got[0] - ref[0]) / scale, abs(got[1] - ref[1]) / scale)
    assert worst < 1e-12, worst
    assert creep_forces_scaled(C0.Q_w, 1.0, 1.0, 0.0, 0.0, 0.0, V0.mu, C0.a, 1.0, 1.0, k_spin) == (0.0, 0.0)


def test_creep_coefficient_is_kalkers_in_the_creepage_direction():
    """c_ii of (28): C11 along nu_x, C22 along nu_y, sqrt((C11 nu_x)^2 + (C22 nu_y)^2) / nu between."""
    from raildyn_core.contact.polach import creep_coefficient

    assert creep_coefficient(1e-3, 0.0, 4.0, 3.0) == pytest.approx(4.0, rel=1e-15)
    assert creep_coefficient(0.0, -1e-3, 4.0, 3.0) == pytest.approx(3.0, rel=1e-15)
    assert creep_coefficient(3e-4, 4e-4, 4.0, 3.0) == pytest.approx(math.hypot(4.0 * 0.6, 3.0 * 0.8), rel=1e-15)
    assert creep_coefficient(0.0, 0.0, 4.0, 3.0) == 3.0  # no creepage: the lateral coefficient


def test_flange_force_is_zero_inside_clearance_and_stiff_outside():
    s, k = V0.sigma, V0.k_yr
    for d in np.linspace(-s / 2, s / 2, 11):
        assert flange_force(d, s, k) == 0.0
    assert flange_force(s / 2 + 1e-3, s, k) == pytest.approx(k * 1e-3)
    assert flange_force(-s / 2 - 1e-3, s, k) == pytest.approx(-k * 1e-3)


def _wheelset(d, dy=0.0, phib=0.0):
    P = pack(V0, 200 / 3.6)
    out = np.zeros(N_AUX)  # zero loads: start from the static load (np.empty would hand it leftover memory)
    st = wheelset_forces(d, dy, 0.0, 0.0, 0.0, 0.0, 0.0, phib, 0.0, 0.0, P, out)
    return st, out


def test_centred_wheelset_at_rest_carries_equal_loads_and_no_net_force():
    st, out = _wheelset(0.0)
    assert st == OK
    assert out[5] == pytest.approx(out[6], rel=1e-12)
    assert abs(out[0]) < 1e-9 * C0.Q_w and out[1] == 0.0


def test_vertical_balance_and_load_transfer_with_displacement():
    d = 3e-3
    st, out = _wheelset(d)
    assert st == OK
    N1, N2 = out[5], out[6]
    # gravitational stiffness: the contact angle difference pushes the wheelset back to the centre
    assert out[0] < 0
    # (11): the vertical components of both contacts carry the static axle load
    gr1 = V0.gamma_w + C0.eps_r * d / V0.e_w
    gr2 = V0.gamma_w - C0.eps_r * d / V0.e_w
    # the lateral creep forces (static spin only) tilt Q by T_y sin(gamma): a 0.2 % effect at most
    assert N1 * math.cos(gr1) + N2 * math.cos(gr2) == pytest.approx(2 * C0.Q_w, rel=2e-3)
    assert N1 != pytest.approx(N2, rel=1e-6)


def test_load_transfer_balances_bogie_roll_moment():
    # a rolled bogie loads one wheel through the primary springs (eq. 12): from (37) with q = 1 and
    # p = +-gamma_w (1 - chi_s) (the static spin creep force included, which (46) drops), the loads
    # differ by 2 b_b^2 k_zb phi_b / (e_w - r_w gamma_w (1 - chi_s)); (47) is the chi_s = 0 form
    phib = 1e-3
    st, out = _wheelset(0.0, phib=phib)
    expected = 2 * V0.b_b**2 * V0.k_zb * phib / (V0.e_w - V0.r_w * V0.gamma_w * (1 - C0.chi_s))
    assert st == OK
    assert out[6] - out[5] == pytest.approx(expected, rel=0.01)
    paper_47 = 2 * V0.b_b**2 * V0.k_zb * phib / (V0.e_w - V0.r_w * V0.gamma_w)
    assert out[6] - out[5] == pytest.approx(paper_47, rel=0.03)


def test_flange_force_rolls_the_wheelset_like_a_lateral_force_at_rail_level():
    # Free body of the wheelset: the flange reaction acts as -Y_sigma (7) at rail level, r_w below the
    # axle, where the creep forces give the roll moment +r_w (Y_1 + Y_2) in (12); its moment is then
    # -r_w Y_sigma, and the roll balance puts r_w Y_sigma / e_w of extra load difference on the wheels,
    # the flanging wheel (on the side the wheelset moved to) taking it, as an overturning moment would.
    # The printed +r_w Y_sigma would take it off that wheel instead.
    penetration = 1e-5  # 1.4 kN of flange force: small beside Q_w, so the load shift stays linear
    d = V0.sigma / 2 + penetration
    P = pack(V0, 200 / 3.6)
    P_no_flange = P._replace(k_yr=0.0)
    loads = {}
    # the primary suspension holds the wheelset against the flange (a force at axle height, no roll
    # moment), so the lateral acceleration and with it the roll inertia of phi_w = lambda y_w / r_w are
    # the same in both cases
    for name, p, f_susp in (("flange", P, V0.k_yr * penetration), ("none", P_no_flange, 0.0)):
        out = np.zeros(N_AUX)
        assert wheelset_forces(d, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, f_susp, p, out) == OK
        gr1 = V0.gamma_w + C0.eps_r * d / V0.e_w  # contact angles (16) at this displacement
        gr2 = V0.gamma_w - C0.eps_r * d / V0.e_w
        loads[name] = (out[5] * math.cos(gr1), out[6] * math.cos(gr2), out[7])
    y_sigma = loads["flange"][2]
    assert y_sigma == pytest.approx(V0.k_yr * penetration)
    shift = (loads["flange"][0] - loads["flange"][1]) - (loads["none"][0] - loads["none"][1])
    # 2 %: the vertical components of the creep forces and the roll-inertia loop (0.3 %) move it a little
    assert shift == pytest.approx(V0.r_w * y_sigma / V0.e_w, rel=0.02)


def test_wheelset_forces_refuses_an_output_row_too_short():
    # numba does not check bounds: a row of the old width would have been written past its end
    with pytest.raises(ValueError, match="N_AUX"):
        wheelset_forces(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, pack(V0, 200 / 3.6), np.zeros(N_AUX - 1))
