"""Stability of the linear model: its eigenvalues at a speed and the lowest speed where an oscillatory
mode loses its damping (the linear critical speed's root).

The mode labels, the two-sided check and the request forms are ``analysis.critical_speed``'s; this is
the numerical core, here so that what runs a simulation (``fidelity``'s calibrated region) can ask for
the critical speed without importing the analyses, which themselves run simulations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from raildyn_core.models.linear import state_space
from raildyn_core.models.modal import REAL_TOL
from raildyn_core.models.params import pack
from raildyn_core.vehicle import Vehicle


def eigensystem(v: Vehicle, speed_kmh: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P, eigenvalues, eigenvectors) of the linear model at a speed, km/h."""
    P = pack(v, speed_kmh / 3.6)
    A, _ = state_space(P)
    lam, vec = np.linalg.eig(A)
    return P, lam, vec


def oscillatory(lam: np.ndarray) -> np.ndarray:
    """Mask of the oscillatory eigenvalues (imaginary part beyond ``REAL_TOL`` of the modulus)."""
    return np.abs(lam.imag) > REAL_TOL * np.abs(lam)


def max_real(v: Vehicle, speed_kmh: float) -> tuple[float, float]:
    """(max Re over oscillatory eigenvalues, max Re over real eigenvalues) at a speed."""
    _, lam, _ = eigensystem(v, speed_kmh)
    osc = oscillatory(lam)
    r_osc = float(lam[osc].real.max()) if osc.any() else -math.inf
    r_real = float(lam[~osc].real.max()) if (~osc).any() else -math.inf
    return r_osc, r_real


@dataclass
class Crossing:
    """What the scan from ``v_min_kmh`` found: the root (None without one), its bracket, the first
    scanned speed with an unstable real mode, and whether an oscillatory mode is unstable at v_min."""

    root_kmh: float | None
    bracket_kmh: tuple[float, float] | None
    real_instability_kmh: float | None
    unstable_at_v_min: bool


def first_crossing(v: Vehicle, v_min_kmh: float, v_max_kmh: float, *, scan_step_kmh: float = 10.0,
                   xtol_kmh: float = 1e-3) -> Crossing:
    """Scan the speeds v_min..v_max in steps of at most ``scan_step_kmh`` for the first sign change of the
    largest real part of the oscillatory eigenvalues, then brentq to ``xtol_kmh``."""
    if not (0 < v_min_kmh < v_max_kmh):
        raise ValueError(f"need 0 < v_min_kmh < v_max_kmh, got {v_min_kmh}, {v_max_kmh}")
    n = max(2, int(math.ceil((v_max_kmh - v_min_kmh) / scan_step_kmh)) + 1)
    real_instability = None
    prev = None
    for s in np.linspace(v_min_kmh, v_max_kmh, n):
        g, g_real = max_real(v, float(s))
        if g_real > 0 and real_instability is None:
            real_instability = float(s)
        if g > 0:
            if prev is None:
                return Crossing(None, None, real_instability, True)
            from scipy.optimize import brentq  # here: scipy.optimize is 0.3 s of the API's start-up

            root = brentq(lambda x: max_real(v, x)[0], prev, float(s), xtol=xtol_kmh, rtol=1e-12)
            return Crossing(float(root), (prev, float(s)), real_instability, False)
        prev = float(s)
    return Crossing(None, None, real_instability, False)
