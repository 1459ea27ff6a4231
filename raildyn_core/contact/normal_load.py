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

``P`` is the run's ``models.params.Params``, read by field name: the contact package imports nothing
of ``models`` (which builds on it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import register_jitable

from raildyn_core.contact.flange import flange_force
from raildyn_core.contact.geometry import contact_angles, creepages
from raildyn_core.contact.polach import FAST, creep_coefficient, creep_forces_scaled, scaled_constants
from raildyn_core.status import NO_CONVERGENCE, OK, WHEEL_LIFT

MAX_ITER = 50

#: Change of the normal loads (|dN_1| + |dN_2|, in units of Q_w) that ends the iteration. The creep forces
#: returned were computed at loads that far from the final ones, so they carry a relative error of about
#: (2/3) TOL (the force grows as N^(2/3) at small creepage): 1e-4 keeps that at 1-2 % of the RK4 error
#: the run accepts anyway. Measured on a 300 s 160 km/h QN1 run against 1e-7: maxima and RMS of creepage
#: and Y move by <= 7e-6 relative, the accelerations by 5e-7, where halving the step moves them by
#: 7.5e-4 and 3.6e-6; a good load prediction (integrate.rk4_run) then ends 95 % of the first-stage calls
#: after one iteration instead of two, and the run is 1.36x faster.
TOL = 1e-4

#: Columns of ``wheelset_forces``'s output row (the kernels' ``aux``, one row per wheelset).
AUX_LATERAL = 0  # Y_1 + Y_2 - Y_sigma, N
AUX_YAW = 1  # -e_w (X_1 - X_2), N m
AUX_SPIN = 2  # -r_w (X_1 + X_2), N m
AUX_CREEP_1 = 3  # creepage of wheel 1 (eq. 55)
AUX_CREEP_2 = 4
AUX_N_1 = 5  # normal loads N_1, N_2, N
AUX_N_2 = 6
AUX_FLANGE = 7  # Y_sigma, N
AUX_ITERATIONS = 8
AUX_Y_1 = 9  # wheel forces Y_1, Y_2 (14, flange included) and Q_1, Q_2 (15), N: the EN 14363 quantities
AUX_Y_2 = 10
AUX_Q_1 = 11
AUX_Q_2 = 12
N_AUX = 13

__all__ = ["NO_CONVERGENCE", "OK", "WHEEL_LIFT", "load_transfer_moment", "wheel_forces", "wheelset_forces"]


@register_jitable
def load_transfer_moment(dal, phib, dphib, P):
    """c_j of (34) and (48) without the roll inertia and flange terms: the gyroscopic moment of the
    yawing wheelset and the primary vertical suspension's roll moment, N m. Plain Python outside a
    kernel, so the linear model calls it with arrays and phasors."""
    # b_b * b_b, not b_b ** 2: a Python float's ** raises OverflowError on absurd inputs where * gives inf,
    # which the eigenvalue solver refuses (the API answers 422 naming the vehicle)
    return -P.J_yw * P.V / P.r_w * dal - 2.0 * P.b_b * P.b_b * (P.c_zb * dphib + P.k_zb * phib)


@register_jitable(inline="always")
def cbrt_near_one(r):
    """r^(1/3) for the load ratios N / Q_w: within 0.25 of 1, a cubic Taylor start and two Halley steps
    (cubic convergence: the start's 4e-5 error falls below rounding), 2-3.5x faster than np.cbrt in the
    kernel, where the cube roots were a quarter of the right-hand side; np.cbrt elsewhere.
    Within 8 ulp of np.cbrt, 5 measured (tests/test_models.py)."""
    d = r - 1.0
    if not abs(d) <= 0.25:
        return np.cbrt(r)
    y = 1.0 + d * (1.0 / 3.0 - d * (1.0 / 9.0 - d * (5.0 / 81.0)))
    y3 = y * y * y
    y = y * (y3 + 2.0 * r) / (2.0 * y3 + r)
    y3 = y * y * y
    return y * (y3 + 2.0 * r) / (2.0 * y3 + r)


@njit(cache=True, nogil=True, fastmath=FAST)
def wheelset_forces(d, dy, al, dal, om, dzeta, ddzeta, phib, dphib, f_susp_y, P, out):
    """Non-linear contact of one wheelset.

    ``out[AUX_N_1]``, ``out[AUX_N_2]``, if they hold plausible loads, start the iteration. Fills ``out``
    (shape (N_AUX,), columns ``AUX_*``). Returns OK, WHEEL_LIFT or NO_CONVERGENCE (``status``).
    """
    if out.shape[0] < N_AUX:  # compiled code does not check bounds: a short row would be overwritten past its end
        raise ValueError("wheelset_forces: out needs N_AUX columns")
    V, r, e, Q = P.V, P.r_w, P.e_w, P.Q_w
    _, _, gw1, gw2 = contact_angles(d, P.gamma_w, P.eps_r, P.eps_w, e)
    nx1, nx2, ny, ns1, ns2 = creepages(d, dy, al, dal, om, dzeta, gw1, gw2, V, r, e, P.gamma_e, P.lam)
    y_sig = flange_force(d, P.sigma, P.k_yr)
    c_fixed = load_transfer_moment(dal, phib, dphib, P) + r * y_sig
    # cos and sin of gamma_r1,2 = gamma_w +- dr by the angle sum: two trigonometric calls, not four
    dr = P.eps_r * d / e
    cd, sd = math.cos(dr), math.sin(dr)
    cc, ss, cs, sc = P.cos_gw * cd, P.sin_gw * sd, P.cos_gw * sd, P.sin_gw * cd
    c1, s1_, c2, s2_ = cc - ss, sc + cs, cc + ss, sc - cs
    # warm start from the loads left in ``out`` by the previous call (the last stage or step)
    N1 = out[AUX_N_1] if 0.0 < out[AUX_N_1] < 4.0 * Q else Q
    N2 = out[AUX_N_2] if 0.0 < out[AUX_N_2] < 4.0 * Q else Q
    Tx1 = Tx2 = Ty1 = Ty2 = Y = 0.0
    status = NO_CONVERGENCE
    it = 0
    # what the loads do not change, once: creep coefficients of (28) and with them the constant factors
    # of (27) and (31) (``creep_forces_scaled``); the spin factor of (31) is the run's (a/b is a0/b0)
    a0, mu, k_spin = P.a0, P.mu, P.k_spin
    kk1, kks1 = scaled_constants(mu, Q, P.G, a0, P.b0, creep_coefficient(nx1, ny, P.C11, P.C22), P.C23, k_spin)
    kk2, kks2 = scaled_constants(mu, Q, P.G, a0, P.b0, creep_coefficient(nx2, ny, P.C11, P.C22), P.C23, k_spin)
    for it in range(MAX_ITER):  # noqa: B007 (the count is reported)
        f1 = cbrt_near_one(N1 / Q)  # the ellipse grows as N^(1/3)
        f2 = cbrt_near_one(N2 / Q)
        Tx1, Ty1 = creep_forces_scaled(N1, f1, 1.0 / f1, nx1, ny, ns1, mu, a0, kk1, kks1, k_spin)
        Tx2, Ty2 = creep_forces_scaled(N2, f2, 1.0 / f2, nx2, ny, ns2, mu, a0, kk2, kks2, k_spin)
        sA = -Ty1 / N1
        sB = -Ty2 / N2
        p1 = sA * c1 + s1_
        q1 = c1 - sA * s1_
        p2 = sB * c2 - s2_
        q2 = c2 + sB * s2_
        Y = -N1 * p1 - N2 * p2
        ydd = (f_susp_y + Y - y_sig) / P.m_w
        cj = P.J_xw * P.lam * (ydd - ddzeta) / r + c_fixed  # (34)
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
    out[AUX_LATERAL] = Y - y_sig
    out[AUX_YAW] = -e * (Tx1 - Tx2)
    out[AUX_SPIN] = -r * (Tx1 + Tx2)
    out[AUX_CREEP_1] = math.sqrt(nx1 * nx1 + ny * ny)
    out[AUX_CREEP_2] = math.sqrt(nx2 * nx2 + ny * ny)
    out[AUX_N_1] = N1
    out[AUX_N_2] = N2
    out[AUX_FLANGE] = y_sig
    out[AUX_ITERATIONS] = it + 1
    # the wheel forces at the final loads, with the last iteration's creep forces: their loads differ
    # from the final ones by less than TOL Q_w, so these are within about mu TOL Q_w of a recomputation
    # (which cost a tenth of the run as a pass of its own after it)
    out[AUX_Y_1], out[AUX_Y_2], out[AUX_Q_1], out[AUX_Q_2] = wheel_forces(Ty1, Ty2, N1, N2, c1, s1_, c2, s2_, y_sig)
    return status


@njit(cache=True, nogil=True)
def wheel_forces(Ty1, Ty2, N1, N2, c1, s1, c2, s2, y_sig):
    """(Y_1, Y_2, Q_1, Q_2) of a wheelset, N, eqs. (14)-(15): from each wheel's lateral creep force Ty,
    normal load N and contact angle (c, s = its cosine and sine), and the flange force Y_sigma, which the
    flange of the wheel on the side the wheelset moved to takes."""
    y1 = Ty1 * c1 - N1 * s1  # (14), upper sign
    y2 = Ty2 * c2 + N2 * s2
    if y_sig > 0.0:
        y1 -= y_sig
    elif y_sig < 0.0:
        y2 -= y_sig
    return y1, y2, Ty1 * s1 + N1 * c1, -Ty2 * s2 + N2 * c2  # (15)
