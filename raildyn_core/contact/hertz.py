"""Hertz contact ellipse from the normal load and the profile curvatures.

For a gap h = A x^2 + B y^2 between two bodies of the same material, the ellipse with major semi-axis
along the smaller curvature satisfies (Johnson, Contact Mechanics, 1985, eqs. 3.59-3.60, with
e^2 = 1 - (minor/major)^2 and K, E the complete elliptic integrals of modulus e):

.. math::
    \\frac{B}{A} = \\frac{(a/b)^2 E(e) - K(e)}{K(e) - E(e)}, \\qquad
    a_{major}^3 = \\frac{3 N (K - E)}{2 \\pi E^* e^2 A_{major}},

with 1/E^* = 2 (1 - nu^2) / E. Solved numerically (:func:`_solve_p`); no tabulated Hertz coefficients
are needed.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

_EPS = float(np.finfo(float).eps)


def _ratio(p: float | np.ndarray) -> float | np.ndarray:
    """B/A (larger over smaller curvature) as a function of p = 1 - e^2 = (minor/major)^2.

    Carlson's forms K - E = (m/3) R_D(0, p, 1) and E - p K = (m p/3) R_D(0, 1, p) (m = e^2) turn
    (E/p - K)/(K - E) into a quotient without the cancellation of K - E as m -> 0: at m = 1e-6 the K, E
    form leaves r - 1 about 3 correct digits, and brentq on it stopped at a spurious sign change
    (m ~ 1e-12 for r = 1 + 1e-6, where m = 1.3e-6).
    """
    from scipy.special import elliprd  # here, not at import: scipy.special is 0.3 s of the API's start-up

    return elliprd(0.0, 1.0, p) / elliprd(0.0, p, 1.0)


#: Start of the Newton iteration: ln r on a grid of u = ln p from 1e-15 (the range the former brentq
#: bracket [1e-12, 1 - 1e-15] in m covered, r up to about 6e13) to 1 (r = 1).
_U_GRID = np.concatenate([-np.logspace(np.log10(-math.log(1e-15)), -4, 30), [0.0]])


@cache
def _lnr_grid() -> np.ndarray:
    """ln r at ``_U_GRID`` (decreasing), made on first use."""
    return np.log(_ratio(np.exp(_U_GRID)))


def _solve_p(r: float) -> float:
    """p = 1 - e^2 with _ratio(p) = r > 1: safeguarded Newton on g(u) = ln _ratio(e^u) - ln r.

    u = ln p keeps p's relative precision as p -> 0 and g nearly linear at both ends (g ~ -3u/4 as
    u -> 0, ~ -u for u -> -inf). With N = E/p - K, D = K - E, r = N/D (m = 1 - p) and dE/dm = (E - K)/(2m),
    dK/dm = (E - pK)/(2mp), one gets dN/dm = (2E - pK)/(2p^2), dD/dm = E/(2p), so
    dr/dm = (dN/dm - r dD/dm)/D = (2E - pK - prE)/(2p^2 D) and g'(u) = -p (dr/dm)/r. The derivative
    keeps K - E's cancellation (relative error ~ eps/m), which only slows Newton, not its root; the
    residual uses the exact form of :func:`_ratio`. A step leaving the bracket [lo, hi] bisects instead.
    """
    from scipy.special import ellipe, ellipkm1, elliprd

    _LNR_GRID = _lnr_grid()
    lnr = math.log(r)
    if not lnr <= _LNR_GRID[0]:
        raise ValueError(f"Hertz contact: curvature ratio {r:.6g} beyond the solver's range "
                         f"({math.exp(_LNR_GRID[0]):.3g})")
    i = min(max(int(np.searchsorted(-_LNR_GRID, -lnr)), 1), _U_GRID.size - 1)
    lo, hi = float(_U_GRID[i - 1]), float(_U_GRID[i])  # g(lo) >= 0 >= g(hi)
    u = float(np.interp(-lnr, -_LNR_GRID, _U_GRID))
    for _ in range(100):
        p, m = math.exp(u), -math.expm1(u)
        rd_d = float(elliprd(0.0, p, 1.0))
        rp = float(elliprd(0.0, 1.0, p)) / rd_d  # _ratio(p)
        g = math.log(rp) - lnr
        if g == 0.0:
            break
        if g > 0.0:  # ratio too large: p too small
            lo = u
        else:
            hi = u
        K, E = float(ellipkm1(p)), float(ellipe(m))
        dg = -(2.0 * E - p * K - p * rp * E) / (2.0 * p * (m / 3.0 * rd_d) * rp)
        u_new = u - g / dg if dg < 0.0 else math.nan
        if not lo < u_new < hi:  # NaN included
            u_new = 0.5 * (lo + hi)
        tol = 2.0 * _EPS * max(abs(u), 1.0)
        done = abs(u_new - u) <= tol or hi - lo <= tol
        u = u_new
        if done:
            break
    return math.exp(u)


def semi_axes(N: float, A: float, B: float, E_mod: float, nu: float) -> tuple[float, float]:
    """Semi-axes (a along the curvature A, b along B), m, of the Hertz ellipse under load N (N).

    Parameters
    ----------
    N : float
        Normal load, N (> 0).
    A, B : float
        Half relative curvatures along x (rolling) and y (lateral), 1/m (> 0).
    E_mod, nu : float
        Young's modulus (Pa) and Poisson's ratio of both bodies.
    """
    if not (N > 0 and A > 0 and B > 0 and math.isfinite(N) and math.isfinite(A) and math.isfinite(B)):
        raise ValueError(f"Hertz contact needs positive load and curvatures (N={N}, A={A}, B={B})")
    E_star = E_mod / (2.0 * (1.0 - nu * nu))
    small, large = min(A, B), max(A, B)
    r = large / small
    if r - 1.0 < 1e-9:  # circular contact: a^3 = 3 N R / (4 E*), R = 1 / (2 A)
        c = (3.0 * N / (8.0 * A * E_star)) ** (1.0 / 3.0)
        return c, c
    from scipy.special import elliprd

    p = _solve_p(r)
    # a_major^3 = 3 N (K - E) / (2 pi E* m A_major) with (K - E)/m = R_D(0, p, 1)/3
    major = (N * float(elliprd(0.0, p, 1.0)) / (2.0 * np.pi * E_star * small)) ** (1.0 / 3.0)
    minor = major * math.sqrt(p)
    return (major, minor) if A <= B else (minor, major)
