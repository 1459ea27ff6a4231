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
from numba.extending import register_jitable

from raildyn_core.models.params import N_Q, bogie_index, wheelset_index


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
    ac, ab, bc, bb = P.a_c, P.a_b, P.b_c, P.b_b
    hc, hb1, hb2 = P.h_c, P.h_b1, P.h_b2
    kroll_c = P.k_phic + 2.0 * P.k_zc * bc * bc
    croll_c = 2.0 * P.c_zc * bc * bc
    for i in range(2):
        s = 1.0 if i == 0 else -1.0  # front bogie at +a_c
        k = bogie_index(i)
        yb, phib, alb = q[k], q[k + 1], q[k + 2]
        dyb, dphib, dalb = qd[k], qd[k + 1], qd[k + 2]
        # secondary lateral: carbody point above the bogie minus bogie top point, eqs. (1)-(5)
        d_sec = yc + hc * phic + s * ac * alc - (yb - hb2 * phib)
        v_sec = dyc + hc * dphic + s * ac * dalc - (dyb - hb2 * dphib)
        f_sec = 2.0 * P.k_yc * d_sec + P.c_yc * v_sec  # force on the bogie, +y
        f[0] -= f_sec
        f[1] -= hc * f_sec
        f[2] -= s * ac * f_sec
        f[k] += f_sec
        f[k + 1] -= hb2 * f_sec
        # secondary roll (vertical springs and torsion bar) and yaw (longitudinal springs)
        m_roll = kroll_c * (phic - phib) + croll_c * (dphic - dphib)
        f[1] -= m_roll
        f[k + 1] += m_roll
        m_yaw = 2.0 * P.k_xc * bc * bc * (alc - alb) + 2.0 * P.c_xc * bc * bc * (dalc - dalb)
        f[2] -= m_yaw
        f[k + 2] += m_yaw
        # primary suspension to wheelsets j (front, +a_b) and j + 1
        for jj in range(2):
            sw = 1.0 if jj == 0 else -1.0
            w = wheelset_index(2 * i + jj)
            yw, alw = q[w], q[w + 1]
            dyw, dalw = qd[w], qd[w + 1]
            d_pri = yw - yb - hb1 * phib - sw * ab * alb
            v_pri = dyw - dyb - hb1 * dphib - sw * ab * dalb
            f_pri = 2.0 * P.k_yb * d_pri + 2.0 * P.c_yb * v_pri  # force on the bogie, +y
            f[w] -= f_pri
            f[k] += f_pri
            f[k + 1] += hb1 * f_pri
            f[k + 2] += sw * ab * f_pri
            m_pri = 2.0 * P.k_xb * bb * bb * (alw - alb) + 2.0 * P.c_xb * bb * bb * (dalw - dalb)
            f[w + 1] -= m_pri
            f[k + 2] += m_pri
        # primary vertical springs act on the bogie roll alone (eq. 5); gravity terms of eq. (5)
        f[k + 1] -= (4.0 * P.k_zb * bb * bb - gravity_term_b(P)) * phib + 4.0 * P.c_zb * bb * bb * dphib
    f[1] += P.m_c * P.g * hc * phic  # eq. (2): - m_c g h_c phi_c on the left-hand side


@register_jitable
def gravity_term_b(P):
    """g (h_12 m_c / 2 + h_b1 m_b) of eq. (5), h_12 = h_b1 + h_b2."""
    return P.g * ((P.h_b1 + P.h_b2) * P.m_c / 2.0 + P.h_b1 * P.m_b)
