"""The non-linear vehicle model, eqs. (1)-(37): right-hand side of the 38 first-order equations.

State x: q (17 coordinates, ``params.DOF_NAMES``), their rates, then the four wheelset angular
sliding speeds omega_w (9). Inputs per wheelset: zeta, zeta', zeta'' in time.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from raildyn_core.contact.normal_load import AUX_LATERAL, AUX_SPIN, AUX_YAW, N_AUX, wheelset_forces
from raildyn_core.models.params import N_Q, Params, as_params, bogie_of_wheelset, wheelset_index
from raildyn_core.models.suspension import suspension_forces_into
from raildyn_core.status import OK

__all__ = ["N_AUX", "rhs", "rhs_numpy"]


@njit(cache=True, nogil=True)
def rhs(x, z, zd, zdd, P, minv, xdot, aux):
    """Fill xdot (38,) and aux (4, N_AUX) (see ``wheelset_forces``); return the first failure status."""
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
        st = wheelset_forces(d, qd[w], q[w + 1], qd[w + 1], x[2 * N_Q + j], zd[j], zdd[j],
                             q[k + 1], qd[k + 1], f[w], P, aux[j])
        if st != OK and status == OK:
            status = st
        f[w] += aux[j, AUX_LATERAL]
        # (8): gyroscopic moment J_yw (V / r_w) phi_w' with phi_w' = lambda (y_w' - zeta') / r_w
        f[w + 1] += aux[j, AUX_YAW] - gyro * (qd[w] - zd[j])
        xdot[2 * N_Q + j] = aux[j, AUX_SPIN] / P.J_yw  # (9)
    for i in range(N_Q):
        xdot[i] = qd[i]
        xdot[N_Q + i] = f[i] * minv[i]
    return status


def rhs_numpy(x, z, zd, zdd, P: Params | np.ndarray, minv):
    """Convenience wrapper returning (xdot, aux, status) for analysis and tests."""
    P = as_params(P)
    xdot = np.empty_like(x)
    aux = np.zeros((4, N_AUX))  # zero loads: the iteration starts from the static load
    st = rhs(np.ascontiguousarray(x, dtype=np.float64), np.asarray(z, dtype=np.float64),
             np.asarray(zd, dtype=np.float64), np.asarray(zdd, dtype=np.float64), P, minv, xdot, aux)
    return xdot, aux, st
