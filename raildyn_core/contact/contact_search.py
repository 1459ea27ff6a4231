"""The compiled contact search of a wheelset on its two rails (``table_build`` prepares its inputs).

Each side works in its own *outward* track frame (Y lateral, away from the track centre; Z up), the
rail canted and placed, the wheel's measuring circle at Y = FB/2 + 70 mm + the side's outward shift
(+y left, -y right). The contact point is the minimum over the wheel's points of the vertical gap
between the wheel and the rail (a rigid contact: no penetration), refined to a fraction of the grid by
a parabola. Without roll (the EN 15302 search) each side is found on its own. With roll the roll angle
phi solves g_left(phi) = g_right(-phi), the two minimum gaps equal, so that one vertical position of
the axle closes both (regula falsi, the gap being monotonic in phi).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _gap_at(wz, i, wy0, hw, rz, ry0, hr, ell0, r0, shift, c, s):
    """Vertical gap wheel - rail at wheel sample i (inf off the rail), the wheel shifted outward by shift
    and rolled by the angle whose cosine and sine are c, s; relative to the axle centre's height. The one
    formula of the scan (``_side_gaps``) and the roll iteration's refinement (``_subset_gap``)."""
    ell = ell0 + wy0 + i * hw
    zr = wz[i] - r0
    u = (ell * c - zr * s + shift - ry0) / hr
    if u < 0.0 or u >= rz.shape[0] - 1:
        return np.inf
    j = int(u)
    t = u - j
    return zr * c + ell * s - (rz[j] * (1.0 - t) + rz[j + 1] * t)


@njit(cache=True)
def _side_gaps(wz, wy0, hw, rz, ry0, hr, ell0, r0, shift, phi, gap):
    """Vertical gap wheel - rail at each wheel sample (inf off the rail) for an outward shift and a roll
    phi raising this wheel, relative to the axle centre's height; returns the index of the minimum."""
    c, s = math.cos(phi), math.sin(phi)
    best = np.inf
    ib = -1
    for i in range(wz.shape[0]):
        g = _gap_at(wz, i, wy0, hw, rz, ry0, hr, ell0, r0, shift, c, s)
        gap[i] = g
        if g < best:
            best = g
            ib = i
    return ib


@njit(cache=True)
def _refine(gap, ib):
    """(fractional index, gap) of the parabola through the three samples around the minimum ib."""
    n = gap.shape[0]
    if ib <= 0 or ib >= n - 1 or not (np.isfinite(gap[ib - 1]) and np.isfinite(gap[ib + 1])):
        return float(ib), gap[ib]
    gm, g0, gp = gap[ib - 1], gap[ib], gap[ib + 1]
    den = gm - 2.0 * g0 + gp
    if den <= 0.0:
        return float(ib), g0
    d = 0.5 * (gm - gp) / den
    return ib + d, g0 - 0.25 * (gm - gp) * d


@njit(cache=True)
def _second(gap, ib, barrier):
    """Index of the lowest other local minimum separated from ib by a rise of more than ``barrier``."""
    n = gap.shape[0]
    best = np.inf
    im = -1
    for direction in (-1, 1):
        runmax = gap[ib]
        i = ib + direction
        while 0 < i < n - 1:
            g = gap[i]
            if not np.isfinite(g):
                break
            if g > runmax:
                runmax = g
            if g < gap[i - 1] and g <= gap[i + 1] and runmax - g > barrier and g < best:
                best = g
                im = i
            i += direction
    return im


@njit(cache=True)
def _gap_difference(wz_l, wy0_l, rz_l, ry0_l, r0_l, wz_r, wy0_r, rz_r, ry0_r, r0_r, hw, hr, ell0, y, phi, gl, gr):
    """g_left(phi) - g_right(-phi), mm: zero when one height of the axle closes both gaps."""
    return _refine(gl, _side_gaps(wz_l, wy0_l, hw, rz_l, ry0_l, hr, ell0, r0_l, y, phi, gl))[1] - \
        _refine(gr, _side_gaps(wz_r, wy0_r, hw, rz_r, ry0_r, hr, ell0, r0_r, -y, -phi, gr))[1]


@njit(cache=True)
def _candidates(gap, tol):
    """Indices of the samples whose gap is within tol of the minimum, with two neighbours each side."""
    n = gap.shape[0]
    gmin = np.inf
    for i in range(n):
        if gap[i] < gmin:
            gmin = gap[i]
    mask = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        if gap[i] < gmin + tol:
            mask[max(0, i - 2):min(n, i + 3)] = True
    return np.nonzero(mask)[0]


@njit(cache=True)
def _subset_gap(wz, wy0, hw, rz, ry0, hr, ell0, r0, shift, phi, idx):
    """The refined minimum gap over the samples idx only (as _side_gaps then _refine)."""
    c, s = math.cos(phi), math.sin(phi)
    m_n = idx.shape[0]
    vals = np.empty(m_n)
    best = np.inf
    kb = -1
    for m in range(m_n):
        g = _gap_at(wz, idx[m], wy0, hw, rz, ry0, hr, ell0, r0, shift, c, s)
        vals[m] = g
        if g < best:
            best = g
            kb = m
    if 0 < kb < m_n - 1 and idx[kb - 1] == idx[kb] - 1 and idx[kb + 1] == idx[kb] + 1:
        gm, g0, gp = vals[kb - 1], vals[kb], vals[kb + 1]
        den = gm - 2.0 * g0 + gp
        if den > 0.0 and np.isfinite(gm) and np.isfinite(gp):
            d = 0.5 * (gm - gp) / den
            return g0 - 0.25 * (gm - gp) * d
    return best


#: Gap window of the samples the roll iteration re-evaluates, mm, and the roll change it covers, rad:
#: a gap moves by at most ~(e + r tan(delta)) ~ 2100 mm per rad of roll, so 0.1 mm covers 4e-5 rad (the
#: start is extrapolated from the two previous rows, within ~1e-6 rad of the root away from a jump).
_ROLL_WINDOW_MM = 0.1
_ROLL_WINDOW_RAD = 4e-5


@njit(cache=True)
def _roll(wz_l, wy0_l, rz_l, ry0_l, r0_l, wz_r, wy0_r, rz_r, ry0_r, r0_r, hw, hr, ell0, y, phi0, max_roll, gl, gr):
    """The roll angle at displacement y. Secant from the neighbouring row's phi0 on the samples near
    each side's minimum (a few hundred instead of thousands), accepted when a full evaluation agrees;
    otherwise (a contact jump) Illinois regula falsi on [-max_roll, max_roll] over every sample (the
    gap difference is monotonic in phi). NaN if the bracket holds no root."""
    ibl = _side_gaps(wz_l, wy0_l, hw, rz_l, ry0_l, hr, ell0, r0_l, y, phi0, gl)
    ibr = _side_gaps(wz_r, wy0_r, hw, rz_r, ry0_r, hr, ell0, r0_r, -y, -phi0, gr)
    if ibl >= 0 and ibr >= 0:
        il = _candidates(gl, _ROLL_WINDOW_MM)
        ir = _candidates(gr, _ROLL_WINDOW_MM)
        a, b = phi0, phi0 + 1e-5
        fa = _subset_gap(wz_l, wy0_l, hw, rz_l, ry0_l, hr, ell0, r0_l, y, a, il) - \
            _subset_gap(wz_r, wy0_r, hw, rz_r, ry0_r, hr, ell0, r0_r, -y, -a, ir)
        for _ in range(12):
            fb = _subset_gap(wz_l, wy0_l, hw, rz_l, ry0_l, hr, ell0, r0_l, y, b, il) - \
                _subset_gap(wz_r, wy0_r, hw, rz_r, ry0_r, hr, ell0, r0_r, -y, -b, ir)
            if abs(fb) < 1e-10:
                f_full = _gap_difference(wz_l, wy0_l, rz_l, ry0_l, r0_l, wz_r, wy0_r, rz_r, ry0_r, r0_r, hw, hr,
                                         ell0, y, b, gl, gr)
                if abs(f_full) < 1e-8:
                    return b
                break
            if fb == fa or abs(b - phi0) > _ROLL_WINDOW_RAD:
                break
            a, b, fa = b, b - fb * (b - a) / (fb - fa), fb
    a, b = -max_roll, max_roll
    fa = _gap_difference(wz_l, wy0_l, rz_l, ry0_l, r0_l, wz_r, wy0_r, rz_r, ry0_r, r0_r, hw, hr, ell0, y, a, gl, gr)
    fb = _gap_difference(wz_l, wy0_l, rz_l, ry0_l, r0_l, wz_r, wy0_r, rz_r, ry0_r, r0_r, hw, hr, ell0, y, b, gl, gr)
    if fa * fb > 0.0:
        return np.nan
    phi = 0.0
    side = 0
    for _ in range(100):
        phi = (a * fb - b * fa) / (fb - fa)
        f = _gap_difference(wz_l, wy0_l, rz_l, ry0_l, r0_l, wz_r, wy0_r, rz_r, ry0_r, r0_r, hw, hr, ell0, y, phi,
                            gl, gr)
        if abs(f) < 1e-9 or abs(b - a) < 1e-12:
            break
        if f * fb > 0.0:
            b, fb = phi, f
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = phi, f
            if side == 1:
                fb *= 0.5
            side = 1
    return phi


@njit(cache=True)
def search(wz_l, wy0_l, rz_l, ry0_l, r0_l, wz_r, wy0_r, rz_r, ry0_r, r0_r, hw, hr, ell0, ys, roll, barrier,
           max_roll, out):
    """The contact search over the displacements ys. ``out`` rows per k: [phi, then per side (left,
    right): fractional wheel index, gap, second's fractional index (-1: none), second's gap]."""
    gl = np.empty(wz_l.shape[0])
    gr = np.empty(wz_r.shape[0])
    phi_prev = 0.0
    phi_prev2 = np.nan
    for k in range(ys.shape[0]):
        y = ys[k]
        phi = 0.0
        if roll:
            guess = 2.0 * phi_prev - phi_prev2 if np.isfinite(phi_prev2) else phi_prev
            phi = _roll(wz_l, wy0_l, rz_l, ry0_l, r0_l, wz_r, wy0_r, rz_r, ry0_r, r0_r, hw, hr, ell0, y, guess,
                        max_roll, gl, gr)
            if np.isfinite(phi):
                phi_prev2, phi_prev = phi_prev, phi
            else:
                phi_prev2 = np.nan
        out[k, 0] = phi
        if not np.isfinite(phi):
            out[k, 1:] = np.nan
            continue
        for s_i in range(2):
            if s_i == 0:
                ib = _side_gaps(wz_l, wy0_l, hw, rz_l, ry0_l, hr, ell0, r0_l, y, phi, gl)
                g = gl
            else:
                ib = _side_gaps(wz_r, wy0_r, hw, rz_r, ry0_r, hr, ell0, r0_r, -y, -phi, gr)
                g = gr
            col = 1 + 4 * s_i
            if ib < 0:
                out[k, col:col + 4] = np.nan
                continue
            fi, gmin = _refine(g, ib)
            out[k, col] = fi
            out[k, col + 1] = gmin
            im = _second(g, ib, barrier)
            if im < 0:
                out[k, col + 2] = -1.0
                out[k, col + 3] = np.nan
            else:
                fi2, g2 = _refine(g, im)
                out[k, col + 2] = fi2
                out[k, col + 3] = g2 - gmin
    return out



__all__ = ["search"]
