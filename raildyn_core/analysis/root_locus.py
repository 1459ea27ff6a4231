"""Root locus of the linear model: frequency and damping ratio of each mode versus speed."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from raildyn_core.analysis.modes import resolve_vehicle
from raildyn_core.models.modal import REAL_TOL, describe
from raildyn_core.models.stability import eigensystem
from raildyn_core.vehicle import Vehicle

#: internal continuation step of the root locus, km/h (eigenvalues are matched step to step)
LOCUS_STEP_KMH = 5.0


def _track(v: Vehicle, speeds: np.ndarray) -> tuple[list, np.ndarray, np.ndarray]:
    """Eigenvalues at each requested speed, folded into the upper half-plane (Re + i |Im|), columns
    reordered so that column k follows one branch from the first speed on."""
    path = [float(speeds[0])]
    for a, b in zip(speeds[:-1], speeds[1:], strict=True):
        n_sub = max(1, int(math.ceil(abs(b - a) / LOCUS_STEP_KMH - 1e-9)))
        path += [float(x) for x in np.linspace(a, b, n_sub + 1)[1:]]
    want = {round(float(s), 9) for s in speeds}
    Ps, lams, vecs = [], [], []
    prev = None
    for s in path:
        P, lam, vec = eigensystem(v, s)
        lam = lam.real + 1j * np.abs(lam.imag)
        if prev is not None:
            _, cols = linear_sum_assignment(np.abs(prev[:, None] - lam[None, :]))
            lam, vec = lam[cols], vec[:, cols]
        prev = lam
        if round(s, 9) in want:
            Ps.append(P)
            lams.append(lam)
            vecs.append(vec)
    return Ps, np.array(lams), np.array(vecs)


def root_locus(vehicle: Vehicle | dict | None = None, speeds_kmh: list[float] | None = None, *,
               include_real: bool = False) -> dict[str, Any]:
    """Frequency and damping ratio of the linear model's modes versus speed.

    Modes are followed from speed to speed by nearest-eigenvalue continuation: an optimal one-to-one
    assignment (``scipy.optimize.linear_sum_assignment`` on |lambda_i - lambda_j|) of the eigenvalues
    folded into the upper half-plane, with internal steps of at most 5 km/h between the requested
    speeds. The two members of a complex pair then form two coinciding branches: at each speed a
    branch that coincides with one listed before it is reported as None there (so a pair of real
    branches that merge into a complex pair continues as one curve).

    Parameters
    ----------
    vehicle : Vehicle, dict of overrides, or None (the paper's vehicle)
    speeds_kmh : list of float
        Strictly increasing speeds, km/h (default 20, 40, ..., 600).
    include_real : bool
        Also list branches that are real at every requested speed (creep-damped wheelset motions).

    Returns
    -------
    dict
        ``{"speeds_kmh": [...], "modes": [{"label", "labels": [...], "frequency_hz": [...],
        "damping_ratio": [...], "eigenvalue_re": [...]}]}``, one value per speed (None where the
        branch is the twin of another one). The ``label`` of a branch is its label where it is least
        damped. Sorted by the first frequency given.
    """
    v = resolve_vehicle(vehicle)
    speeds = np.asarray(speeds_kmh if speeds_kmh is not None else np.arange(20.0, 601.0, 20.0), dtype=float)
    if speeds.ndim != 1 or speeds.size == 0 or np.any(speeds <= 0) or np.any(np.diff(speeds) <= 0):
        raise ValueError("speeds_kmh must be a non-empty, strictly increasing list of positive speeds")
    Ps, lams, vecs = _track(v, speeds)
    n_speed, n_mode = lams.shape
    osc = lams.imag > REAL_TOL * np.abs(lams)
    # twins: a branch equal (to rounding) to an earlier branch at a speed is not reported there
    shown = np.ones_like(osc)
    for i in range(n_speed):
        for k in range(n_mode):
            if not osc[i, k]:
                continue
            for m in range(k):
                if shown[i, m] and abs(lams[i, m] - lams[i, k]) <= 1e-7 * max(abs(lams[i, k]), 1.0):
                    shown[i, k] = False
                    break
    branches = []
    for k in range(n_mode):
        if not shown[:, k].any() or (not include_real and not (osc[:, k] & shown[:, k]).any()):
            continue
        e = lams[:, k]
        mag = np.abs(e)
        zeta = -e.real / np.where(mag > 0, mag, 1.0)
        freq = np.where(osc[:, k], e.imag / (2 * np.pi), 0.0)
        idx = np.flatnonzero(shown[:, k])
        labels = [describe(Ps[i], e[i], vecs[i][:, k])["label"] if shown[i, k] else None for i in range(n_speed)]
        cand = [i for i in idx if osc[i, k]] or list(idx)
        i_min = min(cand, key=lambda i: zeta[i])
        branches.append({
            "label": labels[i_min],
            "labels": labels,
            "frequency_hz": [float(freq[i]) if shown[i, k] else None for i in range(n_speed)],
            "damping_ratio": [float(zeta[i]) if shown[i, k] else None for i in range(n_speed)],
            "eigenvalue_re": [float(e[i].real) if shown[i, k] else None for i in range(n_speed)],
        })

    def first(b):
        i = next(i for i, f in enumerate(b["frequency_hz"]) if f is not None)
        return (i, b["frequency_hz"][i])
    branches.sort(key=first)
    return {"speeds_kmh": [float(s) for s in speeds], "modes": branches}


__all__ = ["root_locus"]
