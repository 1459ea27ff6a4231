"""Modes of the vehicle's linear model: eigen-decomposition, kinetic-energy participation and labels.

The one home of the labelling rule, below; ``analysis.modes`` presents the modes, and a linear run that
is unstable names its mode with :func:`describe`.

Labelling rule
--------------
The participation of each motion is its share of the mode's kinetic energy,
``m_i |lambda v_i|^2`` over the 17 coordinates (v the eigenvector's displacement part, m_i the mass or
moment of inertia of the coordinate) plus ``J_yw |v_omega|^2`` for the four wheelset sliding speeds,
normalised to 1 and grouped into carbody lateral / roll / yaw, bogie lateral / roll / yaw (both
bogies), wheelset lateral / yaw (four wheelsets) and wheelset spin. Then, in this order:

1. spin share >= 0.5: ``"wheelset spin (creep)"`` (eq. (54): decoupled, real, rate 2 chi_x Q r^2/(V J_yw));
2. carbody share largest of carbody, bogie, wheelset:

   - carbody yaw >= lateral + roll: ``"carbody yaw"`` (the paper's "carbody hunting", 0.78 Hz);
   - roll < 2 % of the carbody share: ``"carbody lateral"``; lateral < 2 %: ``"carbody roll"``;
   - otherwise a coupled lateral-roll (sway) mode. Its roll centre lies at ``h = -Re(y_c / phi_c)``
     below the centre of gravity (a point h below the CG moves by y_c + h phi_c, core sign
     convention, and stands still at that h). Roll centre below the CG (h > 0):
     ``"carbody lower sway (yaw-roll)"``; above it: ``"carbody upper sway (yaw-roll)"``. "yaw-roll"
     is the paper's name for these two modes (0.46 and 1.21 Hz), lateral-roll motions of the carbody;
3. running gear (bogies + wheelsets) dominant, oscillatory (damping ratio < 0.7), wheelset lateral
   share >= 0.1, lateral share (bogies + wheelsets) >= 0.3 and yaw share (bogies + wheelsets) >= 0.08
   (kinetic energy understates yaw: on the hunting branch of the default vehicle it is 0.13-0.15 from
   100 to 600 km/h, on the bogie lateral mode at most 0.07): hunting, ``"bogie hunting"`` if the
   bogie share is at least the wheelset share, else ``"wheelset hunting"``;
4. otherwise the dominant body (bogie or wheelset) and its dominant motion: ``"bogie roll"``,
   ``"bogie lateral"``, ``"wheelset yaw"``, ... ; a real eigenvalue gets the suffix ``" (creep)"`` if
   wheelsets dominate it (creep-damped motion) and ``" (overdamped)"`` otherwise.

Each mode also gives ``front_share``, the front bogie and its wheelsets' part of the running-gear share
(the two bogies' modes are nearly degenerate and come in pairs), and, for carbody sway modes,
``roll_centre_below_cg_m``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from raildyn_core.models.params import N_Q, N_STATE, Params, as_params, mass_diagonal, wheelset_index

#: |Im lambda| <= REAL_TOL |lambda| counts as a real eigenvalue (damping ratio above 0.9999995): the
#: near-repeated real eigenvalues of the creep-damped wheelset motions split into pairs with tiny
#: imaginary parts under rounding.
REAL_TOL = 1e-3
#: participation groups, in the order of the returned ``participation`` dict
GROUPS = ("carbody_lateral", "carbody_roll", "carbody_yaw", "bogie_lateral", "bogie_roll", "bogie_yaw",
          "wheelset_lateral", "wheelset_yaw", "wheelset_spin")


def energy_weights(P: Params | np.ndarray) -> np.ndarray:
    """Weights per state for the kinetic-energy participation: masses on the rates, J_yw on spins."""
    w = np.zeros(N_STATE)
    w[N_Q:2 * N_Q] = mass_diagonal(P)
    w[2 * N_Q:] = as_params(P).J_yw
    return w


def eigen_decomposition(A: np.ndarray, weights: np.ndarray | None = None) -> list[dict[str, Any]]:
    """Eigenvalues of any state matrix, one per conjugate pair (Im >= 0), sorted by frequency.

    Parameters
    ----------
    A : (n, n) array
        State matrix of x' = A x.
    weights : (n,) array, optional
        Energy weight per state; each mode then carries ``energy`` = w_i |v_i|^2 / sum (shape (n,)).

    Returns
    -------
    list of dict with ``eigenvalue`` (complex), ``frequency_hz``, ``natural_frequency_hz``,
    ``damping_ratio``, ``vector`` (complex eigenvector, unit 2-norm) and ``energy`` (or None).
    """
    A = np.asarray(A, dtype=float)
    lam, vec = np.linalg.eig(A)
    out = []
    for k in range(lam.size):
        e = complex(lam[k])
        mag = abs(e)
        if abs(e.imag) <= REAL_TOL * mag:
            # a real eigenvalue, or a near-repeated real pair split by rounding: both members are kept
            e = complex(e.real, 0.0)
        elif e.imag < 0:
            continue
        v = vec[:, k]
        energy = None
        if weights is not None:
            en = np.asarray(weights) * np.abs(v) ** 2
            s = en.sum()
            energy = en / s if s > 0 else en
        out.append({
            "eigenvalue": e,
            "frequency_hz": abs(e.imag) / (2 * np.pi),
            "natural_frequency_hz": mag / (2 * np.pi),
            "damping_ratio": (-e.real / mag) if mag > 0 else 0.0,
            "vector": v,
            "energy": energy,
        })
    out.sort(key=lambda m: (m["frequency_hz"], m["natural_frequency_hz"]))
    return out


def participation(energy: np.ndarray) -> dict[str, float]:
    """Group the 38 per-state energy shares of the vehicle model (see the module docstring)."""
    q = energy[N_Q:2 * N_Q]
    wl = [wheelset_index(j) for j in range(4)]
    return {
        "carbody_lateral": float(q[0]),
        "carbody_roll": float(q[1]),
        "carbody_yaw": float(q[2]),
        "bogie_lateral": float(q[3] + q[6]),
        "bogie_roll": float(q[4] + q[7]),
        "bogie_yaw": float(q[5] + q[8]),
        "wheelset_lateral": float(sum(q[i] for i in wl)),
        "wheelset_yaw": float(sum(q[i + 1] for i in wl)),
        "wheelset_spin": float(energy[2 * N_Q:].sum()),
    }


def front_share(energy: np.ndarray) -> float:
    """Front bogie + wheelsets 1, 2 over all running gear (bogies, wheelsets, spins), in the mode's energy."""
    q = energy[N_Q:2 * N_Q]
    sp = energy[2 * N_Q:]
    front = q[3:6].sum() + q[9:13].sum() + sp[:2].sum()
    total = q[3:].sum() + sp.sum()
    return float(front / total) if total > 0 else 0.5


def label_mode(eigenvalue: complex, part: dict[str, float], roll_centre_below_cg_m: float | None) -> str:
    """The label of a mode from its participation (rule in the module docstring)."""
    car = part["carbody_lateral"] + part["carbody_roll"] + part["carbody_yaw"]
    bog = part["bogie_lateral"] + part["bogie_roll"] + part["bogie_yaw"]
    ws = part["wheelset_lateral"] + part["wheelset_yaw"]
    real = eigenvalue.imag == 0
    mag = abs(eigenvalue)
    zeta = -eigenvalue.real / mag if mag > 0 else 0.0
    if part["wheelset_spin"] >= 0.5:
        return "wheelset spin (creep)"
    if car >= bog and car >= ws:
        if part["carbody_yaw"] >= part["carbody_lateral"] + part["carbody_roll"]:
            name = "carbody yaw"
        elif part["carbody_roll"] < 0.02 * car:
            name = "carbody lateral"
        elif part["carbody_lateral"] < 0.02 * car:
            name = "carbody roll"
        elif roll_centre_below_cg_m is not None and roll_centre_below_cg_m > 0:
            name = "carbody lower sway (yaw-roll)"
        else:
            name = "carbody upper sway (yaw-roll)"
        return name + (" (overdamped)" if real else "")
    lateral = part["bogie_lateral"] + part["wheelset_lateral"]
    yaw = part["bogie_yaw"] + part["wheelset_yaw"]
    if not real and zeta < 0.7 and part["wheelset_lateral"] >= 0.1 and lateral >= 0.3 and yaw >= 0.08:
        return "bogie hunting" if bog >= ws else "wheelset hunting"
    if bog >= ws:
        motion = max(("lateral", "roll", "yaw"), key=lambda m: part[f"bogie_{m}"])
        name = f"bogie {motion}"
    else:
        motion = max(("lateral", "yaw"), key=lambda m: part[f"wheelset_{m}"])
        name = f"wheelset {motion}"
    if real:
        name += " (creep)" if ws + part["wheelset_spin"] >= bog else " (overdamped)"
    return name


def _roll_centre(vector: np.ndarray, part: dict[str, float]) -> float | None:
    """Height of the carbody roll centre below its CG, m (None unless the carbody sways and rolls)."""
    if part["carbody_roll"] <= 0 or part["carbody_lateral"] <= 0 or abs(vector[1]) == 0:
        return None
    return float(-(vector[0] / vector[1]).real)


def describe(P: Params | np.ndarray, eigenvalue: complex, vector: np.ndarray) -> dict[str, Any]:
    """Participation, front share, roll centre and label of one eigenpair of the vehicle model."""
    en = energy_weights(P) * np.abs(vector) ** 2
    total = en.sum()
    en = en / total if total > 0 else en
    part = participation(en)
    rc = _roll_centre(vector, part)
    e = complex(eigenvalue)
    if abs(e.imag) <= REAL_TOL * abs(e):
        e = complex(e.real, 0.0)
    return {"participation": part, "roll_centre_below_cg_m": rc, "front_share": front_share(en),
            "label": label_mode(e, part, rc)}


def vehicle_modes(P: Params | np.ndarray, A: np.ndarray) -> list[dict[str, Any]]:
    """Labelled modes of the vehicle's linear model (internal form: keeps the complex eigenvector)."""
    modes = eigen_decomposition(A, energy_weights(P))
    for m in modes:
        m.update(describe(P, m["eigenvalue"], m["vector"]))
    return modes
