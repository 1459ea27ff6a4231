"""Quintic fade-in of eq. (62) and the periodic quintic Hermite interpolation the random track is
evaluated by (compiled: the excitation of a run is evaluated at every step)."""

from __future__ import annotations

import numpy as np
from numba import njit


def quintic_fade(u: np.ndarray, length_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fade-in f of eq. (62) and its derivatives, u metres after the fade start.

    f = 6 x^5 - 15 x^4 + 10 x^3 with x = u / L_0 on [0, L_0], 0 before, 1 after: C2 at both ends.
    L_0 = 0 gives the bare step H(u) with f = 0 at u = 0 (eq. 63: zeta = 0 for s <= 0).

    Parameters
    ----------
    u : ndarray
        Distance from the fade start, m.
    length_m : float
        L_0, m.

    Returns
    -------
    f, df_du, d2f_du2 : ndarray, shape of ``u``
        f (-), df/du (1/m), d2f/du2 (1/m^2).
    """
    if length_m <= 0.0:
        return (u > 0.0).astype(float), np.zeros_like(u), np.zeros_like(u)
    x = np.clip(u / length_m, 0.0, 1.0)
    one_minus = 1.0 - x
    f = x * x * x * (10.0 + x * (6.0 * x - 15.0))
    df = 30.0 * np.square(x * one_minus) / length_m
    d2f = 60.0 * x * one_minus * (1.0 - 2.0 * x) / (length_m * length_m)
    return f, df, d2f


@njit(cache=True, nogil=True)
def hermite5_table_into(nodes, out):
    """out (N, 6): per interval [i, i + 1] of the periodic nodes (N, 3) = (p, d, c), the power-form
    coefficients (p0, d0, a2, a3, a4, a5) of the quintic matching (p, d, c) at t = 0 and t = 1. Formed once
    per track, so that an abscissa reads one row and evaluates two Horner forms (the same operations the
    evaluation did itself before, so the same numbers)."""
    n_nodes = nodes.shape[0]
    for i in range(n_nodes):
        j = i + 1
        if j == n_nodes:
            j = 0
        p0, d0, c0 = nodes[i, 0], nodes[i, 1], nodes[i, 2]
        dp = nodes[j, 0] - p0
        d1, c1 = nodes[j, 1], nodes[j, 2]
        out[i, 0], out[i, 1] = p0, d0
        out[i, 2] = 0.5 * c0
        out[i, 3] = 10.0 * dp - 6.0 * d0 - 4.0 * d1 - 1.5 * c0 + 0.5 * c1
        out[i, 4] = -15.0 * dp + 8.0 * d0 + 7.0 * d1 + 1.5 * c0 - c1
        out[i, 5] = 6.0 * dp - 3.0 * (d0 + d1) + 0.5 * (c1 - c0)


# inlined into the loops below in numba's IR: as a called function it cost 25 % more per abscissa
@njit(inline="always", nogil=True)
def _hermite5_point(table, inv_h, fade_m, s):
    """(g, g', g'') at abscissa s of the interpolated sum times the fade (faded_hermite5_into)."""
    n_nodes = table.shape[0]
    x = s * inv_h
    if x < 0.0 or x >= n_nodes:
        x = np.mod(x, n_nodes)
    i = min(int(x), n_nodes - 1)  # x can round to n_nodes itself
    t = x - i
    p0, d0, a2, a3, a4, a5 = table[i, 0], table[i, 1], table[i, 2], table[i, 3], table[i, 4], table[i, 5]
    g0 = p0 + t * (d0 + t * (a2 + t * (a3 + t * (a4 + t * a5))))
    g1 = (d0 + t * (2.0 * a2 + t * (3.0 * a3 + t * (4.0 * a4 + t * 5.0 * a5)))) * inv_h
    g2 = (2.0 * a2 + t * (6.0 * a3 + t * (12.0 * a4 + t * 20.0 * a5))) * (inv_h * inv_h)
    if fade_m >= 0.0 and s <= fade_m:  # beyond the fade f = 1: the sum itself
        if s <= 0.0:
            return 0.0, 0.0, 0.0
        u = s / fade_m
        om = 1.0 - u
        f = u * u * u * (10.0 + u * (6.0 * u - 15.0))
        df = 30.0 * (u * om) * (u * om) / fade_m
        d2f = 60.0 * u * om * (1.0 - 2.0 * u) / (fade_m * fade_m)
        return f * g0, df * g0 + f * g1, d2f * g0 + 2.0 * df * g1 + f * g2
    return g0, g1, g2


@njit(cache=True, nogil=True)
def faded_hermite5_into(table, h, fade_m, scale, s, out):
    """out[:, k] = scale x (g, g', g'') at s[k] of the interpolated sum, times the quintic fade f(s) of
    eq. (62)-(63) over [0, fade_m] by the product rule (zero for s <= 0); fade_m < 0: no fade.

    Compiled, one pass per abscissa: the excitation of a run is evaluated at every step. ``table`` is
    hermite5_table_into's, one row per interval."""
    inv_h = 1.0 / h
    for k in range(s.size):
        g0, g1, g2 = _hermite5_point(table, inv_h, fade_m, s[k])
        out[0, k] = scale * g0
        out[1, k] = scale * g1
        out[2, k] = scale * g2


@njit(cache=True, nogil=True)
def faded_hermite5_inputs_into(table, h, fade_m, scale, s_front, offsets, speed, U):
    """The linear march's input rows: U[k] = [zeta_1..4, zeta'_1..4] at s_front[k] - offsets[j], with
    zeta' = V dzeta/ds, as faded_hermite5_into and track.wheelset_excitation compute them (the same
    operations, so the same numbers) in one pass and without the curvature the march does not use."""
    inv_h = 1.0 / h
    n_w = offsets.size
    for k in range(s_front.size):
        for j in range(n_w):
            g0, g1, _ = _hermite5_point(table, inv_h, fade_m, s_front[k] - offsets[j])
            U[k, j] = scale * g0
            U[k, n_w + j] = scale * g1 * speed
