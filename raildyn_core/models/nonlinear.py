"""The non-linear vehicle model, eqs. (1)-(37): right-hand side of the 38 first-order equations.

State x: q (17 coordinates, ``params.DOF_NAMES``), their rates, then the four wheelset angular
sliding speeds omega_w (9). Inputs per wheelset: zeta, zeta', zeta'' in time.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from raildyn_core.contact.normal_load import AUX_LATERAL, AUX_N_1, AUX_N_2, AUX_SPIN, AUX_YAW, N_AUX, wheelset_forces
from raildyn_core.contact.table_kernel import PAPER
from raildyn_core.contact.table_load import H_DY, H_ONSET_1, H_ONSET_2, H_Y0, HEAD, R_1, R_2, wheelset_forces_table
from raildyn_core.models.params import N_Q, N_STATE, Params, as_params, bogie_of_wheelset, wheelset_index
from raildyn_core.models.suspension import suspension_forces_into
from raildyn_core.status import OK

__all__ = ["N_AUX", "rhs", "rhs_numpy", "wheelset_jacobian_blocks", "wheelset_jacobians_along"]


@njit(cache=True, nogil=True)
def rhs(x, z, zd, zdd, P, T, minv, xdot, aux):
    """Fill xdot (38,) and aux (4, N_AUX) (see ``wheelset_forces``); return the first failure status.
    T: the contact geometry's kernel table (``contact.table_kernel``); empty (``PAPER``): the paper's cone."""
    q = x[:N_Q]
    qd = x[N_Q:2 * N_Q]
    f = xdot[N_Q:2 * N_Q]  # the forces are summed in place, then divided by the masses
    suspension_forces_into(q, qd, P, f)
    V, r = P.V, P.r_w
    gyro = P.J_yw * V / r * P.lam / r
    status = OK
    for j in range(4):
        w = wheelset_index(j)
        k = bogie_of_wheelset(j)
        d = q[w] - z[j]
        if T.shape[1] == 0:
            st = wheelset_forces(d, qd[w], q[w + 1], qd[w + 1], x[2 * N_Q + j], zd[j], zdd[j],
                                 q[k + 1], qd[k + 1], f[w], P, aux[j])
            g = gyro
        else:  # on a contact table: phi_w' = (d phi / d d) (y_w' - zeta')
            st, slope = wheelset_forces_table(d, qd[w], q[w + 1], qd[w + 1], x[2 * N_Q + j], zd[j], zdd[j],
                                              q[k + 1], qd[k + 1], f[w], P, T, aux[j])
            g = P.J_yw * V / r * slope
        if st != OK and status == OK:
            status = st
        f[w] += aux[j, AUX_LATERAL]
        # (8): gyroscopic moment J_yw (V / r_w) phi_w' with phi_w' = lambda (y_w' - zeta') / r_w
        f[w + 1] += aux[j, AUX_YAW] - g * (qd[w] - zd[j])
        xdot[2 * N_Q + j] = aux[j, AUX_SPIN] / P.J_yw  # (9)
    for i in range(N_Q):
        xdot[i] = qd[i]
        xdot[N_Q + i] = f[i] * minv[i]
    return status


def wheelset_jacobian_blocks(P, T, minv) -> np.ndarray:
    """(cells, 5, 5) Jacobian blocks of the front wheelset (y_w, alpha_w, their rates, omega_w, as
    ``wheelset_jacobians_along``) in steady rolling at the mid-points of the cells of the contact table T
    inside the flange onsets, everything else at rest and each normal-load iteration from the static load
    (``simulation.integrate.table_step_limit``)."""
    h = T[HEAD]
    d = h[H_Y0] + (np.arange(T.shape[1] - 1) + 0.5) * h[H_DY]
    k = np.nonzero((h[H_ONSET_2] < d) & (d < h[H_ONSET_1]))[0]
    r_mean = 0.25 * (T[R_1, k] + T[R_1, k + 1] + T[R_2, k] + T[R_2, k + 1])
    X = np.zeros((N_STATE, k.size))
    X[wheelset_index(0)] = d[k]
    X[2 * N_Q] = -(r_mean - P.r_w) / P.r_w * P.V / P.r_w  # nu_x1 + nu_x2 = 0: steady rolling
    z = np.zeros((4, k.size))
    return wheelset_jacobians_along(X, z, z, z, np.zeros((8, k.size)), 1, P, T, minv)[:, 0]


@njit(cache=True, nogil=True)
def wheelset_jacobians_along(X, Z, Zd, Zdd, loads, every, P, T, minv):
    """(samples, 4, 5, 5) blocks of the Jacobian of the four wheelsets (rows and columns y_w, alpha_w, their
    rates and omega_w of each) at every ``every``-th of a run's sampled states X (38, n) with its inputs
    Z, Zd, Zdd (4, n) and loads (8, n), by central differences. A wheelset's rows depend on no other
    wheelset's states, so one pair of right-hand sides per column gives that column of all four blocks;
    each normal-load iteration starts from the sample's loads (``rk4_driver.along_run_eigenvalues``)."""
    n = X.shape[1]
    m = (n + every - 1) // every
    out = np.empty((m, 4, 5, 5))
    x = np.empty(N_STATE)
    xp = np.empty(N_STATE)
    xm = np.empty(N_STATE)
    aux = np.zeros((4, N_AUX))
    cols = np.empty((4, 5), dtype=np.int64)
    eps = np.empty(4)
    for j in range(4):
        w = wheelset_index(j)
        cols[j, 0], cols[j, 1], cols[j, 2], cols[j, 3], cols[j, 4] = w, w + 1, N_Q + w, N_Q + w + 1, 2 * N_Q + j
    for i in range(m):
        k = i * every
        for r in range(N_STATE):
            x[r] = X[r, k]
        for c in range(5):
            for sign in (1.0, -1.0):
                for j in range(4):  # the same column of every block at once
                    col = cols[j, c]
                    eps[j] = 1e-7 * max(1e-3, abs(X[col, k]))  # relative, the state's scale floored at 1e-3
                    x[col] = X[col, k] + sign * eps[j]
                    aux[j, AUX_N_1], aux[j, AUX_N_2] = loads[2 * j, k], loads[2 * j + 1, k]
                rhs(x, Z[:, k], Zd[:, k], Zdd[:, k], P, T, minv, xp if sign > 0.0 else xm, aux)
            for j in range(4):
                x[cols[j, c]] = X[cols[j, c], k]
                for r in range(5):
                    out[i, j, r, c] = (xp[cols[j, r]] - xm[cols[j, r]]) / (2.0 * eps[j])
    return out


def rhs_numpy(x, z, zd, zdd, P: Params | np.ndarray, minv, T: np.ndarray = PAPER):
    """Convenience wrapper returning (xdot, aux, status) for analysis and tests."""
    P = as_params(P)
    xdot = np.empty_like(x)
    aux = np.zeros((4, N_AUX))  # zero loads: the iteration starts from the static load
    st = rhs(np.ascontiguousarray(x, dtype=np.float64), np.asarray(z, dtype=np.float64),
             np.asarray(zd, dtype=np.float64), np.asarray(zdd, dtype=np.float64), P, T, minv, xdot, aux)
    return xdot, aux, st
