"""The linear vehicle model, eqs. (38)-(54), as an explicit state-space system x' = A x + B u.

x is the state of ``nonlinear`` (38 entries); u = [zeta_1..4, zeta'_1..4] (m, m/s). The suspension
part is the same code as the non-linear model's; the contact part is Kalker's linear law at the
static load, linearised as the paper does (see ``wheelset_linear_forces``). A and B are that linear
function evaluated on the identity, all columns in one vectorised call (it is exactly linear, so this
is exact to rounding).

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

from raildyn_core.contact.geometry import creepages
from raildyn_core.contact.normal_load import load_transfer_moment
from raildyn_core.models.params import N_Q, N_STATE, Params, as_params, bogie_of_wheelset, mass_diagonal, wheelset_index
from raildyn_core.models.suspension import suspension_forces_into

N_INPUT = 8
# the plain-Python bodies of compiled kernels: they take arrays (a batch of states as columns) and
# complex phasors without a numba compilation per type, and are the functions themselves when numba is
# disabled (NUMBA_DISABLE_JIT)
_creepages = getattr(creepages, "py_func", creepages)
_suspension_forces_into = getattr(suspension_forces_into, "py_func", suspension_forces_into)

ParamsLike = Params | np.ndarray


def linear_creepages(d, dy, al, dal, om, dzeta, P: ParamsLike):
    """(nu_x1, nu_x2, nu_y) of (19)-(20), scalars or arrays: the same code as the non-linear model's."""
    P = as_params(P)
    nu_x1, nu_x2, nu_y, _, _ = _creepages(d, dy, al, dal, om, dzeta, 0.0, 0.0, P.V, P.r_w, P.e_w, P.gamma_e, P.lam)
    return nu_x1, nu_x2, nu_y


def kalker_constants(P: ParamsLike) -> tuple[float, float, float]:
    """chi_x, chi_y, chi_s of (41) at the static load."""
    P = as_params(P)
    ab = P.a0 * P.b0
    Q = P.Q_w
    return P.G * ab * P.C11 / Q, P.G * ab * P.C22 / Q, P.G * ab ** 1.5 * P.C23 / (P.r_w * Q)


def wheelset_linear_forces(d, dy, al, dal, om, dzeta, phib, dphib, P: ParamsLike):
    """(lateral force, yaw moment incl. gyroscopic, spin moment -r_w (X_1 + X_2)) of one wheelset."""
    P = as_params(P)
    V, r, e, Q, gw = P.V, P.r_w, P.e_w, P.Q_w, P.gamma_w
    chi_x, chi_y, chi_s = kalker_constants(P)
    _, _, nu_y = linear_creepages(d, dy, al, dal, om, dzeta, P)
    c_j = load_transfer_moment(dal, phib, dphib, P)  # (48)
    lateral = (-2.0 * Q * (chi_y * nu_y + chi_s * r * dal / V + (P.eps_r - chi_s * P.eps_w) * d / e)
               - gw * (1.0 - chi_s) * c_j / (e - r * gw))
    yaw = (-2.0 * chi_x * Q * (e * P.gamma_e / r * d + e * e / V * dal)  # (53)
           - P.J_yw * V / r * P.lam / r * (dy - dzeta))
    spin = -2.0 * chi_x * Q * r * r / V * om  # (54) times J_yw
    return lateral, yaw, spin


def _contact_into(f, spin, q, qd, om, u, P: Params) -> None:
    """Add the wheelsets' linear contact forces to f (17, ...) and write their spin moments into spin."""
    for j in range(4):
        w, k = wheelset_index(j), bogie_of_wheelset(j)
        lat, yaw, sp = wheelset_linear_forces(q[w] - u[j], qd[w], q[w + 1], qd[w + 1], om[j], u[4 + j],
                                              q[k + 1], qd[k + 1], P)
        f[w] += lat
        f[w + 1] += yaw
        spin[j] = sp


def linear_rates_batch(X: np.ndarray, U: np.ndarray, P: ParamsLike) -> np.ndarray:
    """x' of the linear model for every column of X (38, n) and U (8, n), in one vectorised pass."""
    P = as_params(P)
    q, qd, om = X[:N_Q], X[N_Q:2 * N_Q], X[2 * N_Q:]
    f = np.empty((N_Q, X.shape[1]))
    _suspension_forces_into(q, qd, P, f)  # written for one state, row-wise it takes columns of states
    xdot = np.empty(X.shape)
    _contact_into(f, xdot[2 * N_Q:], q, qd, om, U, P)
    xdot[2 * N_Q:] /= P.J_yw
    xdot[:N_Q] = qd
    xdot[N_Q:2 * N_Q] = f / mass_diagonal(P)[:, None]
    return xdot


def linear_rates(x: np.ndarray, u: np.ndarray, P: ParamsLike) -> np.ndarray:
    """x' of the linear model at state x and input u (both 1-D)."""
    return linear_rates_batch(x[:, None], u[:, None], P)[:, 0]


def _unit_batch() -> tuple[np.ndarray, np.ndarray]:
    """States and inputs, as columns: the unit vectors of x, then those of u."""
    n = N_STATE + N_INPUT
    X, U = np.zeros((N_STATE, n)), np.zeros((N_INPUT, n))
    X[:, :N_STATE] = np.eye(N_STATE)
    U[:, N_STATE:] = np.eye(N_INPUT)
    return X, U


def state_space(P: ParamsLike) -> tuple[np.ndarray, np.ndarray]:
    """A (38 x 38) and B (38 x 8) of the linear model at the speed packed in P."""
    AB = linear_rates_batch(*_unit_batch(), P)
    return np.ascontiguousarray(AB[:, :N_STATE]), np.ascontiguousarray(AB[:, N_STATE:])


def reference_points(P: ParamsLike) -> np.ndarray:
    """3 x 3 map from the carbody accelerations (y_c'', phi_c'', alpha_c'') to the lateral acceleration at
    the centre, above the front and above the rear bogie, h_ref below the centre of gravity:
    y_c'' + h_ref phi_c'' +- a_c alpha_c''. Both models' outputs go through it."""
    P = as_params(P)
    return np.array([[1.0, P.h_ref, s * P.a_c] for s in (0.0, 1.0, -1.0)])


def acceleration_rows(P: ParamsLike, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Output matrices (3 x 38, 3 x 8) of the reference-point accelerations."""
    sel = np.zeros((3, N_STATE))
    sel[:, N_Q:N_Q + 3] = reference_points(P)
    return sel @ A, sel @ B


def _rows_of(f, n_rows: int) -> tuple[np.ndarray, np.ndarray]:
    """(C, D) of a function f(X, U) that is exactly linear and takes states and inputs as columns."""
    CD = np.asarray(f(*_unit_batch()), dtype=float).reshape(n_rows, N_STATE + N_INPUT)
    return CD[:, :N_STATE].copy(), CD[:, N_STATE:].copy()


def creepage_rows(P: ParamsLike) -> tuple[np.ndarray, np.ndarray]:
    """Output matrices (12 x 38, 12 x 8) of (nu_x1, nu_x2, nu_y) of wheelsets 1..4, in that order: the
    creepages (19)-(20) of the linear run, the same function as ``linear_creepages``."""
    P = as_params(P)

    def f(x, u):
        out = []
        for j in range(4):
            w = wheelset_index(j)
            out.extend(linear_creepages(x[w] - u[j], x[N_Q + w], x[w + 1], x[N_Q + w + 1], x[2 * N_Q + j],
                                        u[4 + j], P))
        return out
    return _rows_of(f, 12)


def relative_displacement_rows() -> tuple[np.ndarray, np.ndarray]:
    """Output matrices (4 x 38, 4 x 8) of y_w - zeta of wheelsets 1..4, m."""
    C = np.zeros((4, N_STATE))
    D = np.zeros((4, N_INPUT))
    for j in range(4):
        C[j, wheelset_index(j)] = 1.0
        D[j, j] = -1.0
    return C, D
