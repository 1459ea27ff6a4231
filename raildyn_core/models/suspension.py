"""Suspension and gravity forces of eqs. (1)-(8): linear in the coordinates, shared by both models.

Readings of the printed text (docs/readings.md#equations-4-and-7): in (7) ``h_bi phi_bi`` is h_b1 phi_bi
and its damping bracket takes rates; in (4) ``y_wi`` is y_wj. Sign convention: a point a height h
below a body's centre of gravity moves laterally by y + h phi, one above it by y - h phi; the front
bogie (i = 1) and the front wheelset of a bogie sit at +a_c, +a_b (upper signs of the printed
equations).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .params import (
    A_B,
    A_C,
    B_B,
    B_C,
    C_XB,
    C_XC,
    C_YB,
    C_YC,
    C_ZB,
    C_ZC,
    GRAV,
    H_B1,
    H_B2,
    H_C,
    K_PHIC,
    K_XB,
    K_XC,
    K_YB,
    K_YC,
    K_ZB,
    K_ZC,
    M_B,
    M_C,
    N_Q,
)


@njit(cache=True, nogil=True)
def suspension_forces(q, qd, P):
    """Generalised forces (shape (17,)) of suspensions and gravity; M qdd = this + contact forces."""
    f = np.empty(N_Q)
    suspension_forces_into(q, qd, P, f)
    return f


@njit(cache=True, nogil=True)
def suspension_forces_into(q, qd, P, f):
    """``suspension_forces`` written into f (17,): no allocation in the right-hand side."""
    for i in range(N_Q):
        f[i] = 0.0
    yc, phic, alc = q[0], q[1], q[2]
    dyc, dphic, dalc = qd[0], qd[1], qd[2]
    ac, ab, bc, bb = P[A_C], P[A_B], P[B_C], P[B_B]
    hc, hb1, hb2 = P[H_C], P[H_B1], P[H_B2]
    kroll_c = P[K_PHIC] + 2.0 * P[K_ZC] * bc * bc
    croll_c = 2.0 * P[C_ZC] * bc * bc
    for i in range(2):
        s = 1.0 if i == 0 else -1.0  # front bogie at +a_c
        k = 3 + 3 * i
        yb, phib, alb = q[k], q[k + 1], q[k + 2]
        dyb, dphib, dalb = qd[k], qd[k + 1], qd[k + 2]
        # secondary lateral: carbody point above the bogie minus bogie top point, eqs. (1)-(5)
        d_sec = yc + hc * phic + s * ac * alc - (yb - hb2 * phib)
        v_sec = dyc + hc * dphic + s * ac * dalc - (dyb - hb2 * dphib)
        f_sec = 2.0 * P[K_YC] * d_sec + P[C_YC] * v_sec  # force on the bogie, +y
        f[0] -= f_sec
        f[1] -= hc * f_sec
        f[2] -= s * ac * f_sec
        f[k] += f_sec
        f[k + 1] -= hb2 * f_sec
        # secondary roll (vertical springs and torsion bar) and yaw (longitudinal springs)
        m_roll = kroll_c * (phic - phib) + croll_c * (dphic - dphib)
        f[1] -= m_roll
        f[k + 1] += m_roll
        m_yaw = 2.0 * P[K_XC] * bc * bc * (alc - alb) + 2.0 * P[C_XC] * bc * bc * (dalc - dalb)
        f[2] -= m_yaw
        f[k + 2] += m_yaw
        # primary suspension to wheelsets j (front, +a_b) and j + 1
        for jj in range(2):
            sw = 1.0 if jj == 0 else -1.0
            w = 9 + 2 * (2 * i + jj)
            yw, alw = q[w], q[w + 1]
            dyw, dalw = qd[w], qd[w + 1]
            d_pri = yw - yb - hb1 * phib - sw * ab * alb
            v_pri = dyw - dyb - hb1 * dphib - sw * ab * dalb
            f_pri = 2.0 * P[K_YB] * d_pri + 2.0 * P[C_YB] * v_pri  # force on the bogie, +y
            f[w] -= f_pri
            f[k] += f_pri
            f[k + 1] += hb1 * f_pri
            f[k + 2] += sw * ab * f_pri
            m_pri = 2.0 * P[K_XB] * bb * bb * (alw - alb) + 2.0 * P[C_XB] * bb * bb * (dalw - dalb)
            f[w + 1] -= m_pri
            f[k + 2] += m_pri
        # primary vertical springs act on the bogie roll alone (eq. 5); gravity terms of eq. (5)
        f[k + 1] -= (4.0 * P[K_ZB] * bb * bb - GRAV_term_b(P)) * phib + 4.0 * P[C_ZB] * bb * bb * dphib
    f[1] += P[M_C] * P[GRAV] * hc * phic  # eq. (2): - m_c g h_c phi_c on the left-hand side


@njit(cache=True, nogil=True)
def GRAV_term_b(P):
    """g (h_12 m_c / 2 + h_b1 m_b) of eq. (5), h_12 = h_b1 + h_b2."""
    return P[GRAV] * ((P[H_B1] + P[H_B2]) * P[M_C] / 2.0 + P[H_B1] * P[M_B])
