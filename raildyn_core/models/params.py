"""Vehicle and contact constants of one run as a typed record, ``Params``, that the kernels compile.

``Params`` is a named tuple of 53 floats: kernels and Python read fields by name (``P.m_c``, ``P.V``);
numba compiles it as a tuple, one compiled function serving every parameter set, and caches it. It is
hashable (a cache key as it is) and immutable (``P._replace(mu=...)`` for a variant). Of the record
types numba compiles it measured as fast as the former float array and the structured record
(``bench`` numbers in the commit that made it); a jitclass cannot be cached on disk.

Every reader uses the names; the index constants (``SIGMA``) remain for the float array in ``NAMES``
order (the bytes of an old cache key), which converts back with ``as_params``.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba.extending import register_jitable

from raildyn_core.contact.laws import NONLINEAR
from raildyn_core.vehicle import Contact, Vehicle, contact_constants


class Params(NamedTuple):
    """The paper's symbols in SI units; the contact constants are those at the static load."""

    m_c: float
    m_b: float
    m_w: float
    J_xc: float
    J_zc: float
    J_xb: float
    J_zb: float
    J_xw: float
    J_zw: float
    J_yw: float
    a_c: float
    a_b: float
    b_c: float
    b_b: float
    h_c: float
    h_b1: float
    h_b2: float
    c_xc: float
    c_yc: float
    c_zc: float
    k_xc: float
    k_yc: float
    k_zc: float
    k_phic: float
    c_xb: float
    c_yb: float
    c_zb: float
    k_xb: float
    k_yb: float
    k_zb: float
    k_yr: float
    sigma: float
    mu: float
    gamma_w: float
    e_w: float
    r_w: float
    gamma_e: float
    g: float
    G: float  # shear modulus, Pa
    Q_w: float  # static wheel load, N
    a0: float  # contact ellipse semi-axes at Q_w, m
    b0: float
    C11: float
    C22: float
    C23: float
    lam: float
    eps_r: float
    eps_w: float
    V: float  # speed, m/s
    h_ref: float
    # derived once per run, not per right-hand side (the non-linear kernel's exp and trigonometry): a variant
    # with another gamma_w, a0 or b0 comes from pack(), not _replace()
    k_spin: float  # Polach's spin factor 1 + 6.3 (1 - exp(-a0/b0)) of (31): a/b is a0/b0 at every load
    cos_gw: float  # cos and sin of the contact angle gamma_w in the median position
    sin_gw: float


NAMES = Params._fields
(M_C, M_B, M_W, J_XC, J_ZC, J_XB, J_ZB, J_XW, J_ZW, J_YW,
 A_C, A_B, B_C, B_B, H_C, H_B1, H_B2,
 C_XC, C_YC, C_ZC, K_XC, K_YC, K_ZC, K_PHIC,
 C_XB, C_YB, C_ZB, K_XB, K_YB, K_ZB,
 K_YR, SIGMA, MU, GAMMA_W, E_W, R_W, GAMMA_E, GRAV,
 G_MOD, Q_W, A0, B0, C11, C22, C23, LAM, EPS_R, EPS_W, SPEED, H_REF, K_SPIN, COS_GW, SIN_GW) = range(len(NAMES))
N_PARAMS = len(NAMES)

# degrees of freedom of the 17 second-order coordinates; 4 wheelset spin states follow the rates
Y_C, PHI_C, ALPHA_C = 0, 1, 2
N_Q = 17
N_STATE = 2 * N_Q + 4
DOF_NAMES = ("y_c", "phi_c", "alpha_c",
             "y_b1", "phi_b1", "alpha_b1", "y_b2", "phi_b2", "alpha_b2",
             "y_w1", "alpha_w1", "y_w2", "alpha_w2", "y_w3", "alpha_w3", "y_w4", "alpha_w4")


@register_jitable
def bogie_index(i: int) -> int:
    """Index of y_bi in q (i = 0, 1); phi_bi and alpha_bi follow."""
    return 3 + 3 * i


@register_jitable
def wheelset_index(j: int) -> int:
    """Index of y_wj in q (j = 0..3); alpha_wj follows."""
    return 9 + 2 * j


#: y_w1..y_w4 in q (and in a state x, which starts with q): ``x[WHEELSET_LATERAL]`` is wheelset_index(0..3)
WHEELSET_LATERAL = slice(9, 17, 2)


@register_jitable
def bogie_of_wheelset(j: int) -> int:
    """Index of y_bi in q of the bogie carrying wheelset j."""
    return 3 + 3 * (j // 2)


# Any, not Params, while callers outside models/ still annotate the parameters as np.ndarray
def pack(v: Vehicle, speed_ms: float, c: Contact | None = None) -> Any:
    """The ``Params`` of vehicle v at speed_ms (m/s); c: its contact constants, if already computed."""
    # a vehicle on a contact table carries its own constants (table_vehicle.py)
    c = c or getattr(v, "table_contact", None) or contact_constants(v)
    values = {**{n: getattr(v, n) for n in NAMES if hasattr(v, n) and n not in ("G", "Q_w")},
              "G": v.G, "Q_w": c.Q_w, "a0": c.a, "b0": c.b, "C11": c.C11, "C22": c.C22, "C23": c.C23,
              "lam": c.lam, "eps_r": c.eps_r, "eps_w": c.eps_w, "V": speed_ms,
              "k_spin": NONLINEAR.spin_factor(c.a / c.b), "cos_gw": math.cos(v.gamma_w), "sin_gw": math.sin(v.gamma_w)}
    return Params(*(float(values[n]) for n in NAMES))  # all floats: one compiled type


def as_params(P: Params | np.ndarray | tuple[float, ...]) -> Params:
    """P as a ``Params``: itself, or a float sequence in ``NAMES`` order (an array rebuilt from bytes)."""
    if isinstance(P, Params):
        return P
    if len(P) != N_PARAMS:
        raise ValueError(f"parameters: {N_PARAMS} values expected, got {len(P)}")
    return Params(*(float(x) for x in P))


def mass_diagonal(P: Params | np.ndarray) -> np.ndarray:
    P = as_params(P)
    m = np.empty(N_Q)
    m[0:3] = P.m_c, P.J_xc, P.J_zc
    for i in range(2):
        k = bogie_index(i)
        m[k:k + 3] = P.m_b, P.J_xb, P.J_zb
    for j in range(4):
        k = wheelset_index(j)
        m[k:k + 2] = P.m_w, P.J_zw
    return m
