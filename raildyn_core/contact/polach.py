"""Polach's creep forces with spin, eqs. (17)-(31).

O. Polach, "A fast wheel-rail forces calculation computer code", Vehicle System Dynamics 33
(suppl.), 1999, 728-739. Readings of the printed equations (docs/readings.md#polach-spin-term), each
checked by the small-creepage limit in tests/test_contact.py:

- (18) the bracket's first term uses arctan, as (17) and (36); its spin term multiplies nu_s / nu_c;
  6,3 is 6.3.
- (31) the denominator is Polach's spin factor 1 + 6.3 (1 - exp(-a/b)), not 1 + 2 pi (1 - exp(-a/b)).
- (29) K_M as printed is never positive, so the printed sign of the spin term in (18) would push
  the lateral force the wrong way; the force here is T_y = -mu N [F nu_y / nu_c - (9/16) a K_M
  (1 + 6.3 (1 - e^(-a/b))) nu_s / nu_c], which tends to Kalker's -G ab C22 nu_y - G (ab)^1.5 C23 nu_s
  for small creepage (with nu_x = 0), as (39) does.
"""

from __future__ import annotations

import math

from numba import njit

#: numba fastmath flags for the contact kernels: approximate functions and reciprocals (10 % of the
#: non-linear run). Not "contract"/"reassoc": they break the exact cancellation of the two wheels'
#: forces at rest (a zero track must give exactly zero); never "nnan"/"ninf", which would let the
#: compiler drop the checks for non-finite values and wheel lift.
FAST = {"nsz", "arcp", "afn"}


@njit(cache=True, nogil=True)
def spin_factor(a_over_b):
    """Polach's spin factor 1 + 6.3 (1 - exp(-a/b)) of (31)."""
    return 1.0 + 6.3 * (1.0 - math.exp(-a_over_b))


@njit(cache=True, nogil=True, fastmath=FAST)
def creep_coefficient(nu_x, nu_y, C11, C22):
    """c_11,22 of (28): Kalker's coefficient in the direction of the creepage,
    sqrt((C11 nu_x)^2 + (C22 nu_y)^2) / nu in one root (creepages are small: no overflow to guard)."""
    nu2 = nu_x * nu_x + nu_y * nu_y
    if nu2 > 0.0:
        cx, cy = C11 * nu_x, C22 * nu_y
        return math.sqrt((cx * cx + cy * cy) / nu2)
    return C22


@njit(cache=True, nogil=True, fastmath=FAST)
def creep_forces_scaled(N, f, g, nu_x, nu_y, nu_s, mu, a0, k_kappa, k_kappa_s, k_spin):
    """Polach's forces (T_x, T_y) at load N = Q f^3, whose ellipse has the semi-axes a0 f, b0 f, written in
    the scale f and g = 1 / f so that what the load does not change is computed once per wheel, outside
    the normal-load iteration: with ``scaled_constants``' k_kappa = G pi a0 b0 c_ii / (4 mu Q) and
    k_kappa_s = 8 G b0 sqrt(a0 b0) C23 / (3 k_spin mu Q), (27) and (31) are kappa = k_kappa nu_c g and
    kappa_s = k_kappa_s nu_yc g, since a b / (mu N) = a0 b0 f^2 / (mu Q f^3). c_ii is Kalker's
    coefficient in the creep direction (``creep_coefficient``), k_spin the spin factor of a/b
    (``spin_factor``): the iteration changes N, a and b but not the creepages or a/b. With f = g = 1 and
    Q = N this is the law at any given ellipse (``creep_forces``); tests/test_contact.py checks that the
    scaled form gives the same forces."""
    a = a0 * f
    # spin-corrected lateral creepage, (23)-(24)
    nu_yc = nu_y + a * nu_s
    if abs(nu_yc) <= abs(nu_y):
        nu_yc = nu_y
    nu_c = math.sqrt(nu_x * nu_x + nu_yc * nu_yc)
    if nu_c == 0.0:
        return 0.0, 0.0
    kappa = k_kappa * nu_c * g  # (27)
    F = 2.0 / math.pi * (kappa / (1.0 + kappa * kappa) + math.atan(kappa))
    kappa_s = k_kappa_s * nu_yc * g  # (31)
    ks2 = kappa_s * kappa_s
    delta = (ks2 - 1.0) / (ks2 + 1.0)  # (30)
    one_d2 = 1.0 - delta * delta
    K_M = abs(kappa_s) * (delta * delta * delta / 3.0 - delta * delta / 2.0 + 1.0 / 6.0) \
        - one_d2 * math.sqrt(one_d2) / 3.0  # (29)
    muN_nu = mu * N / nu_c
    return -muN_nu * F * nu_x, -muN_nu * (F * nu_y - 9.0 / 16.0 * a * K_M * k_spin * nu_s)


@njit(cache=True, nogil=True)
def scaled_constants(mu, Q, G, a0, b0, c_ii, C23, k_spin):
    """(k_kappa, k_kappa_s) of ``creep_forces_scaled``."""
    muQ = mu * Q
    return (0.25 * G * math.pi * a0 * b0 * c_ii / muQ,
            8.0 / 3.0 * G * b0 * math.sqrt(a0 * b0) * C23 / (k_spin * muQ))


@njit(cache=True, nogil=True)
def creep_forces(N, a, b, nu_x, nu_y, nu_s, mu, G, C11, C22, C23):
    """Longitudinal and lateral creep forces (N) on the wheel, Polach's model.

    Parameters
    ----------
    N : normal load, N. a, b : ellipse semi-axes (rolling, lateral), m.
    nu_x, nu_y : creepages (-). nu_s : spin creepage, 1/m.
    mu : friction coefficient. G : shear modulus, Pa. C11, C22, C23 : Kalker's coefficients.
    """
    k_spin = spin_factor(a / b)
    k_kappa, k_kappa_s = scaled_constants(mu, N, G, a, b, creep_coefficient(nu_x, nu_y, C11, C22), C23, k_spin)
    return creep_forces_scaled(N, 1.0, 1.0, nu_x, nu_y, nu_s, mu, a, k_kappa, k_kappa_s, k_spin)
