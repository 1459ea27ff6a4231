"""Contact geometry and creepages of one wheelset, eqs. (16), (19)-(20), (25)-(26), (45).

All functions take d = y_w - zeta, the wheelset displacement relative to the track (the printed
``gamma_wj - zeta_j`` of (16) and (26) is this displacement, docs/readings.md#equations-14-16-and-26).
Wheel 1 is on the +y side (upper signs). The profile geometry is the paper's linear one: contact
angles vary linearly with d through eps_r (track frame) and eps_w (wheelset frame).
"""

from __future__ import annotations

from numba import njit

from raildyn_core.contact.polach import FAST


# FAST: the divisions by e_w and V become products by one reciprocal each, in the non-linear right-hand
# side; no reassociation, so a centred wheelset stays exactly symmetric
@njit(cache=True, fastmath=FAST)
def contact_angles(d, gamma_w, eps_r, eps_w, e_w):
    """(gamma_r1, gamma_r2, gamma_w1, gamma_w2), rad: (16) track frame and (26) wheelset frame."""
    dr = eps_r * d / e_w
    dw = eps_w * d / e_w
    return gamma_w + dr, gamma_w - dr, gamma_w + dw, gamma_w - dw


@njit(cache=True, fastmath=FAST)
def creepages(d, dy, al, dal, om, dzeta, gw1, gw2, V, r_w, e_w, gamma_e, lam):
    """(nu_x1, nu_x2, nu_y, nu_s1, nu_s2): (19), (20) and the spin (25) in 1/m.

    nu_y is the same on both wheels; (1 + lambda) dy - lambda dzeta is the lateral speed of the
    contact point, the wheelset rolling by phi_w = lambda d / r_w.
    """
    long_geom = d * gamma_e / r_w
    long_spin = om * r_w / V
    long_yaw = e_w * dal / V
    nu_x1 = -long_geom - long_spin - long_yaw
    nu_x2 = long_geom - long_spin + long_yaw
    nu_y = ((1.0 + lam) * dy - lam * dzeta) / V - al
    roll_rate = 1.0 / r_w + om / V
    nu_s1 = dal / V - roll_rate * gw1
    nu_s2 = dal / V + roll_rate * gw2
    return nu_x1, nu_x2, nu_y, nu_s1, nu_s2
