"""Normal loads with load transfer, eqs. (11)-(15) and (32)-(37), and the wheelset's contact forces.

Per wheel, with the creep force written T_y = -N s (s from Polach's law at the current load):
Y_1,2 = -N p_1,2 and Q_1,2 = N q_1,2, where p = s cos(gamma_r) +- sin(gamma_r) and
q = cos(gamma_r) -+ s sin(gamma_r); (14)-(15) exactly, of which (35) is the small-angle form.
The vertical balance (32) and the roll balance (33) are linear in N_1, N_2 for given p, q: solved by
(37), iterated because s depends on N (the ellipse grows as N^(1/3)).

The roll balance contains the wheelset roll acceleration, phi_w'' = lambda (y_w'' - zeta'') / r_w,
and y_w'' depends on the contact forces: that algebraic loop is closed in the same iteration, the
lateral equation (7) being re-solved for y_w'' with each new pair of loads. The loop gain is about
gamma_w J_xw lambda / (r_w (e_w - r_w gamma_w) m_w) = 0.3 %, so it converges with the loads.

The flange force acts on the wheelset as -Y_sigma (7) at rail level, r_w below the axle, where the creep
forces' lateral components give the roll moment +r_w (Y_1 + Y_2) in (12): the same lever gives it
-r_w Y_sigma, not the printed +r_w Y_sigma, so c_j of (34) carries +r_w Y_sigma
(docs/readings.md#flange-roll-moment-sign; tests/test_contact.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..models.params import (
    A0,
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
    J_XW,
    J_YW,
    K_YR,
    K_ZB,
    LAM,
    M_W,
    MU,
    Q_W,
    R_W,
    SIGMA,
    SPEED,
)
from .flange import flange_force
from .geometry import contact_angles, creepages
from .polach import FAST, creep_coefficient, creep_forces_prepared, spin_factor

MAX_ITER = 50

#: Relative change of the normal loads (N_1 and N_2, in units of Q_w) that ends the iteration. The loads
#: left then are off by about the loop gain times that change (a few percent of it: the creep force
#: varies as N^(2/3) at small creepage and the roll loop gain is 0.3 %), i.e. < 1e-8 Q_w: far below what the
#: integration error shows, while a tighter 1e-10 cost two more creep-force evaluations per wheel
#: and right-hand side (35 % of the non-linear run).
TOL = 1e-7

OK, WHEEL_LIFT, NO_CONVERGENCE = 0, 1, 2


@njit(cache=True, nogil=True, fastmath=FAST)
def wheelset_forces(d, dy, al, dal, om, dzeta, ddzeta, phib, dphib, f_susp_y, P, out):
    """Non-linear contact of one wheelset.

    ``out[5:7]``, if they hold plausible loads, start the iteration. Fills ``out`` (shape (9,)):
    [Y_1 + Y_2 - Y_sigma (N), -e_w (X_1 - X_2) (N m), -r_w (X_1 + X_2) (N m), creepage wheel 1,
    creepage wheel 2 (eq. 55), N_1, N_2 (N), Y_sigma (N), iterations]. Returns OK, WHEEL_LIFT or NO_CONVERGENCE.
    """
    V, r, e, Q = P[SPEED], P[R_W], P[E_W], P[Q_W]
    gr1, gr2, gw1, gw2 = contact_angles(d, P[GAMMA_W], P[EPS_R], P[EPS_W], e)
    nx1, nx2, ny, ns1, ns2 = creepages(d, dy, al, dal, om, dzeta, gw1, gw2, V, r, e, P[GAMMA_E], P[LAM])
    y_sig = flange_force(d, P[SIGMA], P[K_YR])
    c_fixed = -P[J_YW] * V / r * dal - 2.0 * P[B_B] ** 2 * (P[C_ZB] * dphib + P[K_ZB] * phib) + r * y_sig
    c1, s1_, c2, s2_ = math.cos(gr1), math.sin(gr1), math.cos(gr2), math.sin(gr2)
    # warm start from the loads left in ``out`` by the previous call (the last stage or step)
    N1 = out[5] if 0.0 < out[5] < 4.0 * Q else Q
    N2 = out[6] if 0.0 < out[6] < 4.0 * Q else Q
    Tx1 = Tx2 = Y = 0.0
    status = NO_CONVERGENCE
    it = 0
    # what the loads do not change, once: creep coefficients of (28), the spin factor of (31) (a/b is
    # a0/b0 at every load), the constants of the semi-axes
    a0, b0, mu, G, c23 = P[A0], P[B0], P[MU], P[G_MOD], P[C23]
    k_spin = spin_factor(a0 / b0)
    c_ii1 = creep_coefficient(nx1, ny, P[C11], P[C22])
    c_ii2 = creep_coefficient(nx2, ny, P[C11], P[C22])
    for it in range(MAX_ITER):  # noqa: B007 (the count is reported)
        f1 = np.cbrt(N1 / Q)  # the ellipse grows as N^(1/3)
        f2 = np.cbrt(N2 / Q)
        Tx1, Ty1 = creep_forces_prepared(N1, a0 * f1, b0 * f1, nx1, ny, ns1, mu, G, c_ii1, c23, k_spin)
        Tx2, Ty2 = creep_forces_prepared(N2, a0 * f2, b0 * f2, nx2, ny, ns2, mu, G, c_ii2, c23, k_spin)
        sA = -Ty1 / N1
        sB = -Ty2 / N2
        p1 = sA * c1 + s1_
        q1 = c1 - sA * s1_
        p2 = sB * c2 - s2_
        q2 = c2 + sB * s2_
        Y = -N1 * p1 - N2 * p2
        ydd = (f_susp_y + Y - y_sig) / P[M_W]
        cj = P[J_XW] * P[LAM] * (ydd - ddzeta) / r + c_fixed  # (34)
        det = q1 * (r * p2 + e * q2) - q2 * (r * p1 - e * q1)
        N1n = (2.0 * Q * (r * p2 + e * q2) + q2 * cj) / det  # (37)
        N2n = (-q1 * cj - 2.0 * Q * (r * p1 - e * q1)) / det
        if not (N1n > 0.0 and N2n > 0.0):
            status = WHEEL_LIFT
            N1, N2 = N1n, N2n
            break
        done = abs(N1n - N1) + abs(N2n - N2) < TOL * Q
        N1, N2 = N1n, N2n
        if done:
            status = OK
            break
    out[0] = Y - y_sig
    out[1] = -e * (Tx1 - Tx2)
    out[2] = -r * (Tx1 + Tx2)
    out[3] = math.sqrt(nx1 * nx1 + ny * ny)
    out[4] = math.sqrt(nx2 * nx2 + ny * ny)
    out[5] = N1
    out[6] = N2
    out[7] = y_sig
    out[8] = it + 1
    return status
