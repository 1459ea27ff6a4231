"""RK4's stability limit on a contact table: the model's own Jacobian along the table (issue #23).

The automatic step is ``SAFETY`` times the RK4 limit of the linear model, which is the non-linear
model's Jacobian at the centre. On the paper's cone the geometry is the same at every displacement, so
that Jacobian holds everywhere up to the creep slopes that ``SAFETY`` allows for. On a table the geometry
changes along it: where the contact point jumps (S1002 / 60E1: 0.2 mm off the centre, from the tread to
the flange root) and before the flange, the rolling radius, contact angle and lever change within one
cell, and a wheelset's spin, yaw and lateral creep damping couples through them faster than at the
centre. So on a table the limit is also taken of the Jacobian in steady rolling at every cell of the
table between the flange onsets: one wheelset there (the fast mode is a wheelset's own), spinning at
the speed that balances its two longitudinal creepages, everything else at rest.

Only the wheelset's own block (y, alpha, their rates, omega) is differentiated: 10 right-hand sides
and one 5 x 5 eigenvalue problem per cell, compiled, so a speed costs milliseconds (admission
tabulates it per km/h, ``app/linear_setup.py``).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit

from raildyn_core.contact.table_load import H_DY, H_ONSET_1, H_ONSET_2, H_Y0, HEAD, R_1, R_2
from raildyn_core.models.nonlinear import N_AUX, rhs
from raildyn_core.models.params import N_Q, N_STATE, Params, mass_diagonal, wheelset_index
from raildyn_core.simulation.integrate import stable_step_limit

_W = wheelset_index(0)
#: the front wheelset's states: y_w, alpha_w, their rates, omega_w
BLOCK = np.array([_W, _W + 1, N_Q + _W, N_Q + _W + 1, 2 * N_Q])
_REL = 1e-7  # central differences: relative perturbation (the state's scale floored at 1e-3)


@njit(cache=True)
def _blocks(P, T, minv, block):
    """(cells, 5, 5) Jacobian blocks at the mid-points of the table's cells inside the flange onsets."""
    h = T[HEAD]
    y0, dy = h[H_Y0], h[H_DY]
    n = T.shape[1] - 1
    nb = block.size
    out = np.zeros((n, nb, nb))
    keep = np.zeros(n, dtype=np.bool_)
    x = np.zeros(N_STATE)
    z = np.zeros(4)
    xdot_p = np.empty(N_STATE)
    xdot_m = np.empty(N_STATE)
    aux = np.zeros((4, N_AUX))
    V, r = P.V, P.r_w
    for k in range(n):
        d = y0 + (k + 0.5) * dy
        if not (h[H_ONSET_2] < d < h[H_ONSET_1]):
            continue
        keep[k] = True
        r_mean = 0.25 * (T[R_1, k] + T[R_1, k + 1] + T[R_2, k] + T[R_2, k + 1])
        x[:] = 0.0
        x[block[0]] = d
        x[block[4]] = -(r_mean - r) / r * V / r  # nu_x1 + nu_x2 = 0: steady rolling
        for c in range(nb):
            col = block[c]
            e = _REL * max(1e-3, abs(x[col]))
            x0 = x[col]
            x[col] = x0 + e
            aux[:] = 0.0  # each normal-load iteration from the static load
            rhs(x, z, z, z, P, T, minv, xdot_p, aux)
            x[col] = x0 - e
            aux[:] = 0.0
            rhs(x, z, z, z, P, T, minv, xdot_m, aux)
            x[col] = x0
            for i in range(nb):
                out[k, i, c] = (xdot_p[block[i]] - xdot_m[block[i]]) / (2.0 * e)
    return out[keep]


def table_eigenvalues(P: Params, T: np.ndarray) -> np.ndarray:
    """The eigenvalues of the wheelset blocks at every cell of T between the flange onsets that can set
    RK4's limit (the larger ones), 1/s."""
    blocks = _blocks(P, T, 1.0 / mass_diagonal(P), BLOCK)
    if blocks.shape[0] == 0:
        return np.zeros(0, dtype=complex)
    lam = np.linalg.eigvals(blocks).ravel()
    lam = lam[np.isfinite(lam)]
    # a step stable for the largest |lambda| has |h lambda| <= 1.4 for those below half of it, inside RK4's
    # region (which holds the left half-disk of radius 2.5): only the rest can set the limit
    return lam[np.abs(lam) >= 0.5 * np.abs(lam).max()] if lam.size else lam


@lru_cache(maxsize=256)
def _limit(P: Params, T_bytes: bytes, shape: tuple[int, int], flange_rad_s: float) -> float:
    T = np.frombuffer(T_bytes).reshape(shape)
    return stable_step_limit(table_eigenvalues(P, T), (flange_rad_s,))


def table_step_limit(P: Params, T: np.ndarray, flange_rad_s: float) -> float:
    """RK4's limit for the Jacobians along the table (``stable_step_limit`` of their eigenvalues), s;
    cached by the parameters and the table's content (a sweep repeats both)."""
    T = np.ascontiguousarray(T, dtype=np.float64)
    return _limit(P, T.tobytes(), T.shape, flange_rad_s)


__all__ = ["BLOCK", "table_eigenvalues", "table_step_limit"]
