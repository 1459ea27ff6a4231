"""Golden values: the derived quantities README.md and docs/physics.md print for the default vehicle.

Each value of ``vehicle_report()["derived"]`` must round to the printed figure (tolerance: half a unit
of its last printed digit), and a hand computation from the paper's Tables 1 and 2 (starred totals
divided by their factor, docs/readings.md#table-1-starred-quantities), written here without the core's
contact modules, must give the same number to rounding error.
"""

import math
import re
from pathlib import Path

import pytest
from scipy.integrate import quad
from scipy.optimize import fsolve

from raildyn_core.models import linear
from raildyn_core.models.params import M_W, N_Q, pack, wheelset_index
from raildyn_core.vehicle import DEFAULT_VEHICLE, vehicle_report

ROOT = Path(__file__).resolve().parents[1]
DERIVED = vehicle_report()["derived"]

# Tables 1 and 2 as printed (per-element values where the table prints totals)
M_C, M_B, M_WS = 34000.0, 3200.0, 1650.0  # kg
K_YB = 10.0e6 / 4  # 4k_yb = 10 MN/m
R_W, E_W = 0.4598, 0.754  # rolling radius, half distance of the contact points, m
RHO_W, RHO_R, GAMMA_W, GAMMA_E = 0.500, 0.300, 0.0495, 0.1237
# not printed (docs/readings.md#constants-and-their-sources)
G_ACC = 9.81  # m/s^2
E_STEEL, NU = 210.0e9, 0.3  # Pa, -; Johnson, Contact Mechanics (1985), Table 3.1

# Kalker 1990, Table E.3, the rows a/b = 0.7 and 0.8 (a in the rolling direction), columns nu = 0, 0.25, 0.5
KALKER_ROWS = {
    "C11": ((3.09, 3.81, 4.97), (3.19, 3.91, 5.05)),
    "C22": ((3.09, 3.28, 3.48), (3.19, 3.41, 3.65)),
    "C23": ((1.03, 1.14, 1.29), (1.13, 1.25, 1.40)),
}


def printed(value: float, text: str) -> bool:
    """``value`` rounds to the printed decimal ``text`` (half a unit of its last digit)."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return abs(value - float(text)) <= 0.5 * 10.0 ** -decimals * (1 + 1e-9)


def hand_wheel_load() -> float:
    return (M_C + 2 * M_B + 4 * M_WS) * G_ACC / 8  # the vehicle's weight on 8 wheels


def _elliptic(m: float) -> tuple[float, float]:
    """K(m), E(m) by quadrature (parameter m = e^2), independent of scipy.special."""
    k = quad(lambda t: 1.0 / math.sqrt(1.0 - m * math.sin(t) ** 2), 0.0, math.pi / 2, epsabs=0, epsrel=1e-13)[0]
    e = quad(lambda t: math.sqrt(1.0 - m * math.sin(t) ** 2), 0.0, math.pi / 2, epsabs=0, epsrel=1e-13)[0]
    return k, e


def hand_hertz(load_n: float) -> tuple[float, float]:
    """(a rolling, b lateral), m: the semi-elliptical Hertz pressure p0 = 3 N / (2 pi a b) must produce
    the gap's curvatures (Johnson 1985, ch. 3, elliptical contact): along the major axis c and the
    minor axis d, A_c = p0 d (K - E) / (E* e^2 c^2) and A_d = p0 d ((c/d)^2 E - K) / (E* e^2 c^2)."""
    a_roll = 1.0 / (2 * R_W)  # wheel against a straight rail
    b_lat = 0.5 * (1.0 / RHO_R - 1.0 / RHO_W)  # concave wheel profile on the convex rail head
    e_star = E_STEEL / (2 * (1 - NU ** 2))
    # the major axis lies along the smaller curvature: lateral here
    small, large = min(a_roll, b_lat), max(a_roll, b_lat)

    def residual(logs):
        c, d = math.exp(logs[0]), math.exp(logs[1])
        m = 1.0 - (d / c) ** 2
        k, e = _elliptic(m)
        p0 = 3 * load_n / (2 * math.pi * c * d)
        scale = p0 * d / (e_star * m * c * c)
        return [scale * (k - e) / small - 1.0, scale * ((c / d) ** 2 * e - k) / large - 1.0]

    logs, _, ier, msg = fsolve(residual, [math.log(7e-3), math.log(5e-3)], xtol=1e-13, full_output=True)
    assert ier == 1, msg
    major, minor = math.exp(logs[0]), math.exp(logs[1])
    return (minor, major) if a_roll > b_lat else (major, minor)


def hand_kalker(a_over_b: float, name: str) -> float:
    """Linear in a/b between the table rows, then the quadratic through the three Poisson columns."""
    lo, hi = KALKER_ROWS[name]
    w = (a_over_b - 0.7) / 0.1
    assert 0 <= w <= 1
    col = [x + w * (y - x) for x, y in zip(lo, hi, strict=True)]
    n0, n1, n2 = 0.0, 0.25, 0.5  # Lagrange basis at nu
    return (col[0] * (NU - n1) * (NU - n2) / ((n0 - n1) * (n0 - n2))
            + col[1] * (NU - n0) * (NU - n2) / ((n1 - n0) * (n1 - n2))
            + col[2] * (NU - n0) * (NU - n1) / ((n2 - n0) * (n2 - n1)))


HAND_A, HAND_B = hand_hertz(hand_wheel_load())
HAND_C = {name: hand_kalker(HAND_A / HAND_B, name) for name in KALKER_ROWS}
HAND_G = E_STEEL / (2 * (1 + NU))
HAND_LAMBDA = R_W * GAMMA_W / (E_W - R_W * GAMMA_W)
HAND_EPS_R = E_W / (RHO_W - RHO_R) * (E_W + RHO_W * GAMMA_W) / (E_W - R_W * GAMMA_W)
HAND_EPS_W = E_W / (RHO_W - RHO_R) * (E_W + RHO_R * GAMMA_W) / (E_W - R_W * GAMMA_W)

# (README text, derived key, factor from SI to the printed unit, hand value in SI)
README_VALUES = [
    ("Q_w = 57.63 kN", "Q_w_n", 1e-3, hand_wheel_load()),
    ("a = 5.11 mm", "a_m", 1e3, HAND_A),
    ("b = 7.08 mm", "b_m", 1e3, HAND_B),
    ("C11 = 4.03", "C11", 1.0, HAND_C["C11"]),
    ("C22 = 3.35", "C22", 1.0, HAND_C["C22"]),
    ("C23 = 1.19", "C23", 1.0, HAND_C["C23"]),
    ("f11 = 11.8 MN", "f11_n", 1e-6, HAND_G * HAND_A * HAND_B * HAND_C["C11"]),
    ("f22 = 9.79 MN", "f22_n", 1e-6, HAND_G * HAND_A * HAND_B * HAND_C["C22"]),
    ("f23 = 21.0 kN m", "f23_nm", 1e-3, HAND_G * (HAND_A * HAND_B) ** 1.5 * HAND_C["C23"]),
]


@pytest.mark.parametrize("text, key, factor, hand", README_VALUES, ids=[r[0] for r in README_VALUES])
def test_readme_derived_values(text, key, factor, hand):
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert text in readme, f"README.md no longer prints {text!r}: update this test with the README"
    number = re.search(r"= ([0-9.]+)", text).group(1)
    ours = DERIVED[key]
    assert printed(ours * factor, number), f"{key} = {ours * factor:.6g}, README prints {number}"
    assert printed(hand * factor, number), f"hand value {hand * factor:.6g}, README prints {number}"
    assert ours == pytest.approx(hand, rel=1e-6)


DOC_VALUES = [  # docs/physics.md, "Derived contact quantities"
    ("G_pa", 1e-9, "80.8", HAND_G),
    ("a_over_b", 1.0, "0.722", HAND_A / HAND_B),
    ("chi_x", 1.0, "204.4", HAND_G * HAND_A * HAND_B * HAND_C["C11"] / hand_wheel_load()),
    ("chi_y", 1.0, "169.9", HAND_G * HAND_A * HAND_B * HAND_C["C22"] / hand_wheel_load()),
    ("chi_s", 1.0, "0.791", HAND_G * (HAND_A * HAND_B) ** 1.5 * HAND_C["C23"] / (R_W * hand_wheel_load())),
    ("lambda", 1.0, "0.0311", HAND_LAMBDA),
    ("eps_r", 1.0, "4.015", HAND_EPS_R),
    ("eps_w", 1.0, "3.964", HAND_EPS_W),
    ("kinematic_wavelength_m", 1.0, "10.5", 2 * math.pi * math.sqrt(R_W * E_W / GAMMA_E)),
]


@pytest.mark.parametrize("key, factor, text, hand", DOC_VALUES, ids=[r[0] for r in DOC_VALUES])
def test_documented_derived_values(key, factor, text, hand):
    assert printed(DERIVED[key] * factor, text), f"{key} = {DERIVED[key] * factor:.6g}, docs print {text}"
    assert DERIVED[key] == pytest.approx(hand, rel=1e-6)


def test_equivalent_conicity_from_the_radii_is_the_printed_one_and_printed_eq22_is_not():
    """docs/readings.md#equation-22-and-the-equivalent-conicity: the printed gamma_e = 0.1237 is
    rho_w gamma_w / (rho_w - rho_r) with Table 2 read as rho_w = 0.5 m, rho_r = 0.3 m; eq. (22) as
    printed gives 0.078 with the same values."""
    from_radii = RHO_W * GAMMA_W / (RHO_W - RHO_R)
    assert DERIVED["gamma_e_from_radii"] == pytest.approx(from_radii, rel=1e-12)
    assert printed(from_radii, "0.1237")
    printed_eq22 = RHO_R * GAMMA_W / (RHO_W - RHO_R) * (E_W + RHO_R * GAMMA_W) / (E_W - R_W * GAMMA_W)
    assert printed(printed_eq22, "0.078")
    assert DERIVED["gamma_e"] == GAMMA_E


def test_wheelset_lateral_stiffness_is_the_derived_form_not_the_printed_grouping():
    """docs/readings.md#equation-52-wheelset-lateral-stiffness: the contact's lateral stiffness of a
    wheelset in the linear model is 2 Q_w (eps_r - chi_s eps_w) / e_w = +0.13 MN/m; the printed
    grouping 2 Q_w eps_r (1 - chi_s eps_w) / e_w would be -1.3 MN/m, a centred wheelset running away."""
    q = hand_wheel_load()
    chi_s = HAND_G * (HAND_A * HAND_B) ** 1.5 * HAND_C["C23"] / (R_W * q)
    derived_form = 2 * q * (HAND_EPS_R - chi_s * HAND_EPS_W) / E_W
    printed_form = 2 * q * HAND_EPS_R * (1 - chi_s * HAND_EPS_W) / E_W
    assert printed(derived_form * 1e-6, "0.13") and derived_form > 0
    assert printed(printed_form * 1e-6, "-1.3")
    # the linear model's y_w -> y_w'' entry: primary spring 2 k_yb plus the contact stiffness
    P = pack(DEFAULT_VEHICLE, 150 / 3.6)
    A, _ = linear.state_space(P)
    for j in range(4):
        w = wheelset_index(j)
        contact = -A[N_Q + w, w] * P[M_W] - 2 * K_YB
        assert contact == pytest.approx(derived_form, rel=1e-9)
