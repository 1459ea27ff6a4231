"""Modal analysis of the linear model: eigenvalues of A, frequencies, damping ratios, labels.

Each eigenvalue lambda of the state matrix A (``models.linear.state_space``) gives

- ``frequency_hz`` = |Im lambda| / (2 pi), the damped natural frequency (what a response or a hunting
  oscillation shows; the paper's 0.46 / 0.78 / 1.21 Hz agree slightly better with the undamped
  ``natural_frequency_hz`` = |lambda| / (2 pi), reported beside it);
- ``damping_ratio`` = -Re lambda / |lambda| (1 for a real, decaying eigenvalue; negative: unstable).

Only one eigenvalue of each complex-conjugate pair is listed (Im > 0); real eigenvalues are listed too
(frequency 0; their ``natural_frequency_hz`` is |lambda| / (2 pi), the corner frequency of the decay).
An eigenvalue with |Im| <= 1e-3 |lambda| counts as real.

The labels follow the rule in ``models.modal``, where the eigen-decomposition and the participations
are computed too.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from raildyn_core.models.linear import state_space
from raildyn_core.models.modal import vehicle_modes
from raildyn_core.models.params import Params, pack
from raildyn_core.models.table_vehicle import on_geometry
from raildyn_core.schema.contact_geometry import ContactGeometry, conflicting_overrides
from raildyn_core.vehicle import DEFAULT_VEHICLE, Vehicle


def resolve_vehicle(vehicle: Vehicle | dict | None) -> Vehicle:
    """A Vehicle from None (the paper's vehicle), a Vehicle, or a dict of overrides by symbol."""
    if vehicle is None:
        return DEFAULT_VEHICLE
    if isinstance(vehicle, Vehicle):
        return vehicle
    if isinstance(vehicle, dict):
        return DEFAULT_VEHICLE.with_overrides(vehicle)
    raise TypeError(f"vehicle must be None, a Vehicle or a dict of overrides, got {type(vehicle).__name__}")


def vehicle_on(vehicle: Vehicle | dict | None, contact_geometry: ContactGeometry | dict | str | None) -> Vehicle:
    """The vehicle on a contact geometry ("paper" or None: the paper's cone, the vehicle unchanged; a
    ``ContactGeometry`` or its dict: the linear constants of its contact table, table_vehicle.py).
    Overrides of what the geometry replaces are refused, naming them."""
    if contact_geometry is None or contact_geometry == "paper":
        return resolve_vehicle(vehicle)
    if isinstance(contact_geometry, str):
        raise ValueError(f'contact_geometry: "paper" or a geometry object, got {contact_geometry!r}')
    geom = (contact_geometry if isinstance(contact_geometry, ContactGeometry)
            else ContactGeometry.model_validate(contact_geometry))
    if isinstance(vehicle, dict):
        bad = conflicting_overrides(vehicle)
        if bad:
            raise ValueError(f"vehicle: {', '.join(bad)} cannot be set with a profile contact_geometry, which "
                             "gives them; leave them out or use contact_geometry \"paper\"")
    return on_geometry(resolve_vehicle(vehicle), geom)[0]


def linearisation_of(v: Vehicle) -> dict[str, float] | None:
    """Where a vehicle on a contact table was linearised (None on the paper's cone)."""
    lg = getattr(v, "linearisation", None)
    if lg is None:
        return None
    return {**lg.derived(), "equivalent_conicity": lg.gamma_e, "eps_r": lg.eps_r, "eps_w": lg.eps_w,
            "lambda": lg.lam}


def linear_system(speed_kmh: float, vehicle: Vehicle | dict | None = None) -> tuple[Params, np.ndarray, np.ndarray]:
    """(P, A, B) of the linear model at a speed (km/h)."""
    speed_kmh = float(speed_kmh)
    if not (np.isfinite(speed_kmh) and speed_kmh > 0):
        raise ValueError(f"speed_kmh must be a finite number > 0, got {speed_kmh}")
    P = pack(resolve_vehicle(vehicle), speed_kmh / 3.6)
    A, B = state_space(P)
    return P, A, B


def public_mode(m: dict[str, Any]) -> dict[str, Any]:
    """JSON-ready form of one mode."""
    out = {
        "frequency_hz": float(m["frequency_hz"]),
        "natural_frequency_hz": float(m["natural_frequency_hz"]),
        "damping_ratio": float(m["damping_ratio"]),
        "eigenvalue_re": float(m["eigenvalue"].real),
        "eigenvalue_im": float(m["eigenvalue"].imag),
        "label": m["label"],
        "participation": {k: round(float(v), 6) for k, v in m["participation"].items()},
        "front_share": round(float(m["front_share"]), 6),
    }
    if m.get("roll_centre_below_cg_m") is not None and "sway" in m["label"]:
        out["roll_centre_below_cg_m"] = float(m["roll_centre_below_cg_m"])
    return out


def modes(speed_kmh: float, vehicle: Vehicle | dict | None = None,
          contact_geometry: ContactGeometry | dict | str | None = None) -> dict[str, Any]:
    """Eigenvalues, frequencies, damping ratios and labels of the linear model at a speed.

    Parameters
    ----------
    speed_kmh : float
        Vehicle speed, km/h (> 0).
    vehicle : Vehicle, dict of overrides by symbol, or None (the paper's vehicle)
    contact_geometry : "paper" / None (the paper's cone) or a profile geometry (``ContactGeometry`` or
        its dict); on one, the answer adds ``"linearisation"`` (amplitude, centre, the constants used)

    Returns
    -------
    dict
        ``{"speed_kmh", "stable", "modes": [{"frequency_hz", "natural_frequency_hz", "damping_ratio",
        "eigenvalue_re", "eigenvalue_im", "label", "participation": {...}, "front_share", ...}]}``,
        sorted by frequency; one entry per conjugate pair and one per real eigenvalue (38 states:
        real eigenvalues + pairs). ``stable`` is True when every eigenvalue has a negative real part.
    """
    v = vehicle_on(vehicle, contact_geometry)
    P, A, _ = linear_system(speed_kmh, v)
    ms = vehicle_modes(P, A)
    out = {
        "speed_kmh": float(speed_kmh),
        "stable": bool(all(m["eigenvalue"].real < 0 for m in ms)),
        "modes": [public_mode(m) for m in ms],
    }
    lin = linearisation_of(v)
    if lin is not None:
        out["linearisation"] = lin
    return out


__all__ = ["modes", "vehicle_on", "linearisation_of", "linear_system", "resolve_vehicle", "public_mode"]
