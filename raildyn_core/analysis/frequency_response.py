"""Exact frequency response of the linear model to a harmonic alignment irregularity.

For zeta(x) = zeta_0 cos(2 pi x / Lambda) with the vehicle centre at x = V t, wheelset j sees
zeta_0 cos(omega t + phi_j), phi_j = 2 pi x_j / Lambda = omega x_j / V, with x_j = +a_c + a_b,
+a_c - a_b, -a_c + a_b, -a_c - a_b its position ahead of the vehicle centre (eq. (57)-(58)); these are
the per-wheelset delays. With the convention signal(t) = Re(X e^{i omega t}), the input phasor per mm
is u = 1e-3 [e^{i phi_j}, i omega e^{i phi_j}] (zeta in m, zeta' in m/s), the steady state is
x = (i omega I - A)^{-1} B u, and the carbody accelerations are a = C x + D u (``acceleration_rows``).
Phases are relative to zeta at the vehicle centre, cos(omega t).

Creepage (eq. (55), without spin) per wheel: nu_x1,2 = -+ d gamma_e / r_w - omega_w r_w / V -+ e_w
alpha_w' / V and nu_y = ((1 + lambda) y_w' - lambda zeta') / V - alpha_w, with d = y_w - zeta, are
linear in x and u, so each has a phasor. The creepage sqrt(nu_x^2 + nu_y^2) of a harmonic is not a
harmonic: the point (nu_x, nu_y) runs on an ellipse; its largest distance from the origin is its
semi-major axis, sqrt((|X|^2 + |Y|^2 + |X^2 + Y^2|) / 2) for phasors X, Y, which is the exact maximum
over one period (``tests/test_analysis.py`` checks it against a sampled period).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from raildyn_core.analysis.modes import linear_system
from raildyn_core.models import phasor
from raildyn_core.models.linear import acceleration_rows, linear_creepages
from raildyn_core.models.params import N_Q, WHEELSET_LATERAL, Params, as_params, wheelset_index
from raildyn_core.post.timeseries import CONTACT_LABELS, POINTS
from raildyn_core.vehicle import Vehicle


def wheelset_positions(P: Params | np.ndarray) -> np.ndarray:
    """x_j (m) of wheelsets 1..4 ahead of the vehicle centre: a_c + a_b, a_c - a_b, -a_c + a_b, -a_c - a_b."""
    P = as_params(P)
    ac, ab = P.a_c, P.a_b
    return np.array([ac + ab, ac - ab, -ac + ab, -ac - ab])


def input_phasor(P: Params | np.ndarray, omega: float, amplitude_m: float = 1e-3) -> np.ndarray:
    """u (8,) complex: [zeta_1..4, zeta'_1..4] of a harmonic track of angular frequency omega."""
    z = amplitude_m * np.exp(1j * omega * wheelset_positions(P) / as_params(P).V)
    return np.concatenate([z, 1j * omega * z])


def steady_state(P: Params | np.ndarray, A: np.ndarray, B: np.ndarray, omega: float,
                 amplitude_m: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """(x, u) phasors of the periodic steady state (38,), (8,) (``models.phasor.solve``)."""
    u = input_phasor(P, omega, amplitude_m)
    return phasor.solve(A, B @ u, omega), u


def steady_states(P: Params | np.ndarray, A: np.ndarray, B: np.ndarray, omega: np.ndarray,
                  amplitude_m: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(x (38, n), u (8, n)) phasors of the periodic steady state at many angular frequencies omega (n,)
    (``models.phasor.solve_many``: one eigendecomposition, checked, the Schur form where it fails)."""
    omega = np.asarray(omega, dtype=float).reshape(-1)
    z = amplitude_m * np.exp(1j * np.outer(wheelset_positions(P) / as_params(P).V, omega))
    u = np.vstack([z, 1j * omega * z])
    return phasor.solve_many(A, B @ u, omega), u


def creepage_components(P: Params | np.ndarray, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(nu_x (8, n), nu_y (8, n)) phasors per contact from (38, n) and (8, n) phasors (CONTACT_LABELS order)."""
    nx = np.empty((8,) + x.shape[1:], dtype=complex)
    ny = np.empty_like(nx)
    for j in range(4):
        w = wheelset_index(j)
        # (19)-(20) are linear in the states, so the model's own creepage code maps phasors to phasors
        nx[2 * j], nx[2 * j + 1], ny[2 * j] = linear_creepages(x[w] - u[j], x[N_Q + w], x[w + 1], x[N_Q + w + 1],
                                                               x[2 * N_Q + j], u[4 + j], P)
        ny[2 * j + 1] = ny[2 * j]
    return nx, ny


def creepage_phasors(P: Params | np.ndarray, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(nu_x (8,), nu_y (8,)) phasors per contact in ``CONTACT_LABELS`` order (wheel 1, 2 of wheelset 1, ...):
    :func:`creepage_components` of one state phasor (38,) and input phasor (8,)."""
    return creepage_components(P, x, u)


def ellipse_max(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """max over t of sqrt(Re(X e^{iwt})^2 + Re(Y e^{iwt})^2): the semi-major axis of the ellipse."""
    X, Y = np.asarray(X), np.asarray(Y)
    s = np.abs(X) ** 2 + np.abs(Y) ** 2
    return np.sqrt(0.5 * (s + np.abs(X * X + Y * Y)))


def harmonic_response(P: Params | np.ndarray, A: np.ndarray, B: np.ndarray, frequency_hz: float) -> dict[str, Any]:
    """Per-mm response at one frequency (internal: complex values kept)."""
    omega = 2 * np.pi * frequency_hz
    x, u = steady_state(P, A, B, omega)
    C, D = acceleration_rows(P, A, B)
    acc = C @ x + D @ u
    nx, ny = creepage_phasors(P, x, u)
    creep = ellipse_max(nx, ny)
    disp = np.abs(x[WHEELSET_LATERAL] - u[:4])  # |y_w - zeta| amplitude per mm, m
    return {"acc": acc, "creepage": creep, "displacement_m": disp, "x": x, "u": u}


def frequency_response(speed_kmh: float, frequencies_hz: list[float] | np.ndarray,
                       vehicle: Vehicle | dict | None = None) -> dict[str, Any]:
    """Carbody lateral acceleration and wheel creepage per mm of harmonic irregularity (linear model).

    Parameters
    ----------
    speed_kmh : float
        Vehicle speed, km/h.
    frequencies_hz : sequence of float
        Excitation frequencies f = V / Lambda, Hz (> 0).
    vehicle : Vehicle, dict of overrides, or None (the paper's vehicle)

    Returns
    -------
    dict
        ``{"speed_kmh", "frequencies_hz", "wavelengths_m", "acceleration": {point: {"amplitude_per_mm"
        (m/s^2 per mm), "phase_deg", "re", "im"}}, "creepage_per_mm": {"per_contact": [8 lists],
        "per_wheelset": [4 lists], "max": [...]}, "displacement_mm_per_mm": [4 lists] (|y_w - zeta|),
        "contact_labels", "note"}``; every list has one value per frequency. Creepage per mm is the
        maximum over one period of sqrt(nu_x^2 + nu_y^2) for 1 mm amplitude (per 1/mm).
    """
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise ValueError("frequencies_hz must be a non-empty list of finite frequencies > 0")
    P, A, B = linear_system(speed_kmh, vehicle)
    V = P.V
    acc = np.empty((3, f.size), dtype=complex)
    creep = np.empty((8, f.size))
    disp = np.empty((4, f.size))
    for k, fk in enumerate(f):
        r = harmonic_response(P, A, B, fk)
        acc[:, k], creep[:, k], disp[:, k] = r["acc"], r["creepage"], r["displacement_m"]
    per_ws = np.maximum(creep[0::2], creep[1::2])
    return {
        "speed_kmh": float(speed_kmh),
        "frequencies_hz": f.tolist(),
        "wavelengths_m": (V / f).tolist(),
        "acceleration": {p: {"amplitude_per_mm": np.abs(acc[i]).tolist(),
                             "phase_deg": np.degrees(np.angle(acc[i])).tolist(),
                             "re": acc[i].real.tolist(), "im": acc[i].imag.tolist()}
                         for i, p in enumerate(POINTS)},
        "creepage_per_mm": {"per_contact": creep.tolist(), "per_wheelset": per_ws.tolist(),
                            "max": creep.max(axis=0).tolist()},
        "displacement_mm_per_mm": (disp * 1e3).tolist(),
        "flange_clearance_mm": float(0.5 * P.sigma * 1e3),
        "contact_labels": list(CONTACT_LABELS),
        "note": "linear model, exact steady state (i omega I - A)^-1 B u with the wheelset delays of eq. (58); "
                "phases relative to zeta at the vehicle centre; creepage per mm is the exact maximum over a "
                "period of sqrt(nu_x^2 + nu_y^2) (eq. 55, no spin)",
    }


__all__ = ["frequency_response", "harmonic_response", "steady_state", "steady_states",
           "creepage_phasors", "creepage_components", "ellipse_max",
           "input_phasor", "wheelset_positions"]
