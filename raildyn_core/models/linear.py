"""The linear vehicle model, eqs. (38)-(54), as an explicit state-space system x' = A x + B u.

x is the state of ``nonlinear`` (38 entries); u = [zeta_1..4, zeta'_1..4] (m, m/s). The suspension
part is the same code as the non-linear model's; the contact part is Kalker's linear law at the
static load, linearised as the paper does (see ``wheelset_linear_forces``). A and B are read off that
linear function column by column (it is exactly linear, so this is exact to rounding).

Derived lateral force of a wheelset (sum of (50) over both wheels; on (52):
docs/readings.md#equation-52-wheelset-lateral-stiffness):

.. math::
    Y_1 + Y_2 = -2 Q_w \\left[\\chi_y \\nu_y + \\chi_s \\frac{r_w \\dot\\alpha_w}{V}
        + (\\varepsilon_r - \\chi_s \\varepsilon_w) \\frac{y_w - \\zeta}{e_w}\\right]
        - \\gamma_w (1 - \\chi_s) \\frac{c_j}{e_w - r_w \\gamma_w}

The normal-force part gives -2 Q_w eps_r d / e_w (the contact angle difference, (16)) and the spin
part +2 Q_w chi_s eps_w d / e_w (spin from the wheelset-frame angle difference, (26), (40)); the
printed (52) groups them as eps_r (1 - chi_s eps_w), which is not what (43)-(45) and (50) sum to.
The load-transfer term uses e_w - r_w gamma_w, as (47) does (the printed (52) shows e_w in one place).

Terms this linearisation drops, which the non-linear model keeps (tests/test_models.py checks the
Jacobian up to them): the wheelset roll inertia in the roll balance (paper, after (52)); the spin
term omega_w gamma_w / V of (25); cos(gamma) ~ 1 and products of gamma_w with creep terms;
Polach's reduction of the creep slopes by the static spin creepage a gamma_w / r_w at rest (Polach
is non-linear in the total creepage, which includes that static spin).
"""

from __future__ import annotations

import numpy as np

from ..contact.geometry import creepages
from .params import (
    A0,
    A_C,
    B0,
    B_B,
    C11,
    C22,
    C23,
    C_ZB,
    E_W,
    EPS_R,
    EPS_W,
    G_MOD,
    GAMMA_E,
    GAMMA_W,
    H_REF,
    J_YW,
    K_ZB,
    LAM,
    N_Q,
    N_STATE,
    Q_W,
    R_W,
    SPEED,
    mass_diagonal,
)
from .suspension import suspension_forces

N_INPUT = 8
# the plain-Python body of the compiled creepage kernel: takes arrays and complex phasors without a
# numba compilation per type, and is the function itself when numba is disabled (NUMBA_DISABLE_JIT)
_creepages = getattr(creepages, "py_func", creepages)


def linear_creepages(d, dy, al, dal, om, dzeta, P):
    """(nu_x1, nu_x2, nu_y) of (19)-(20), scalars or arrays: the same code as the non-linear model's."""
    nu_x1, nu_x2, nu_y, _, _ = _creepages(d, dy, al, dal, om, dzeta, 0.0, 0.0, P[SPEED], P[R_W], P[E_W],
                                          P[GAMMA_E], P[LAM])
    return nu_x1, nu_x2, nu_y


def kalker_constants(P: np.ndarray) -> tuple[float, float, float]:
    """chi_x, chi_y, chi_s of (41) at the static load."""
    ab = P[A0] * P[B0]
    Q = P[Q_W]
    return (P[G_MOD] * ab * P[C11] / Q, P[G_MOD] * ab * P[C22] / Q,
            P[G_MOD] * ab ** 1.5 * P[C23] / (P[R_W] * Q))


def wheelset_linear_forces(d, dy, al, dal, om, dzeta, phib, dphib, P):
    """(lateral force, yaw moment incl. gyroscopic, spin moment -r_w (X_1 + X_2)) of one wheelset."""
    V, r, e, Q, gw = P[SPEED], P[R_W], P[E_W], P[Q_W], P[GAMMA_W]
    chi_x, chi_y, chi_s = kalker_constants(P)
    _, _, nu_y = linear_creepages(d, dy, al, dal, om, dzeta, P)
    c_j = -P[J_YW] * V / r * dal - 2.0 * P[B_B] ** 2 * (P[C_ZB] * dphib + P[K_ZB] * phib)  # (48)
    lateral = (-2.0 * Q * (chi_y * nu_y + chi_s * r * dal / V + (P[EPS_R] - chi_s * P[EPS_W]) * d / e)
               - gw * (1.0 - chi_s) * c_j / (e - r * gw))
    yaw = (-2.0 * chi_x * Q * (e * P[GAMMA_E] / r * d + e * e / V * dal)  # (53)
           - P[J_YW] * V / r * P[LAM] / r * (dy - dzeta))
    spin = -2.0 * chi_x * Q * r * r / V * om  # (54) times J_yw
    return lateral, yaw, spin


def linear_rates(x: np.ndarray, u: np.ndarray, P: np.ndarray) -> np.ndarray:
    """x' of the linear model at state x and input u (both 1-D)."""
    q, qd, om = x[:N_Q], x[N_Q:2 * N_Q], x[2 * N_Q:]
    f = suspension_forces(np.ascontiguousarray(q), np.ascontiguousarray(qd), P)
    xdot = np.empty(N_STATE)
    for j in range(4):
        w, k = 9 + 2 * j, 3 + 3 * (j // 2)
        lat, yaw, spin = wheelset_linear_forces(q[w] - u[j], qd[w], q[w + 1], qd[w + 1], om[j], u[4 + j],
                                                q[k + 1], qd[k + 1], P)
        f[w] += lat
        f[w + 1] += yaw
        xdot[2 * N_Q + j] = spin / P[J_YW]
    xdot[:N_Q] = qd
    xdot[N_Q:2 * N_Q] = f / mass_diagonal(P)
    return xdot


def state_space(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A (38 x 38) and B (38 x 8) of the linear model at the speed packed in P."""
    x0, u0 = np.zeros(N_STATE), np.zeros(N_INPUT)
    A = np.column_stack([linear_rates(col, u0, P) for col in np.eye(N_STATE)])
    B = np.column_stack([linear_rates(x0, col, P) for col in np.eye(N_INPUT)])
    return A, B


def reference_points(P: np.ndarray) -> np.ndarray:
    """3 x 3 map from the carbody accelerations (y_c'', phi_c'', alpha_c'') to the lateral acceleration at
    the centre, above the front and above the rear bogie, h_ref below the centre of gravity:
    y_c'' + h_ref phi_c'' +- a_c alpha_c''. Both models' outputs go through it."""
    return np.array([[1.0, P[H_REF], s * P[A_C]] for s in (0.0, 1.0, -1.0)])


def acceleration_rows(P: np.ndarray, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Output matrices (3 x 38, 3 x 8) of the reference-point accelerations."""
    sel = np.zeros((3, N_STATE))
    sel[:, N_Q:N_Q + 3] = reference_points(P)
    return sel @ A, sel @ B


def _rows_of(f, n_rows: int) -> tuple[np.ndarray, np.ndarray]:
    """(C, D) of a function f(x, u) that is exactly linear: read off column by column."""
    x0, u0 = np.zeros(N_STATE), np.zeros(N_INPUT)
    C = np.column_stack([f(col, u0) for col in np.eye(N_STATE)]).reshape(n_rows, N_STATE)
    D = np.column_stack([f(x0, col) for col in np.eye(N_INPUT)]).reshape(n_rows, N_INPUT)
    return C, D


def creepage_rows(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Output matrices (12 x 38, 12 x 8) of (nu_x1, nu_x2, nu_y) of wheelsets 1..4, in that order: the
    creepages (19)-(20) of the linear run, the same function as ``linear_creepages``."""
    def f(x, u):
        out = []
        for j in range(4):
            w = 9 + 2 * j
            out.extend(linear_creepages(x[w] - u[j], x[N_Q + w], x[w + 1], x[N_Q + w + 1], x[2 * N_Q + j],
                                        u[4 + j], P))
        return np.array(out, dtype=float)
    return _rows_of(f, 12)


def relative_displacement_rows() -> tuple[np.ndarray, np.ndarray]:
    """Output matrices (4 x 38, 4 x 8) of y_w - zeta of wheelsets 1..4, m."""
    C = np.zeros((4, N_STATE))
    D = np.zeros((4, N_INPUT))
    for j in range(4):
        C[j, 9 + 2 * j] = 1.0
        D[j, j] = -1.0
    return C, D
