"""The linear model's wheel-rail constants from a contact table (issue #23 item 4, the linear part).

Of the wheel-rail geometry the linear model (``models/linear.py``, docs/physics.md) uses: the
equivalent conicity gamma_e (longitudinal creepage d gamma_e / r_w of (19), yaw moment (53)); the
contact angle gamma_w of the centred wheelset (spin (25), load transfer (47)); eps_r and eps_w of (45),
the contact angles in the track and the wheelset frame being gamma_w +- eps d / e_w; lambda of (20),
the wheelset rolling by phi_w = lambda d / r_w; r_w, e_w and the Hertz curvatures at the static load.
On a contact table they are taken as follows, for d = y - y0 about the centre y0 (Delta r = 0):

- gamma_e: EN 15302 Annex B at the linearisation amplitude A (``analysis.conicity``; rigid, no roll:
  the standard's definition);
- eps_r / e_w, lambda / r_w and eps_w / e_w: the **harmonic linearisation at the same amplitude**
  (describing function) of the table with roll,
  c(A) = 1 / (pi A) int_0^{2 pi} f(y0 + A sin t) sin t dt, with f = (angle_left - angle_right) / 2
  (track frame), f = roll, and f = ((angle_left - roll) - (angle_right + roll)) / 2 (wheelset frame),
  so eps_w / e_w = eps_r / e_w - lambda / r_w exactly as in (45). For smooth profiles at small A it is
  the slope at the centre; where the contact point jumps near the centre (S1002 / 60E1 at 1:40) the
  slope at the centre describes none of the motion that the conicity at A describes;
- gamma_w, r_w, e_w and the transverse Hertz curvature: the mean of both sides at the centre (the
  static equilibrium about which the model is linearised); the curvature in the rolling direction is
  1 / (2 r_w) as for the paper's cone (a straight rail);
- the flange check of the results (|y_w - zeta| > sigma / 2): sigma / 2 is the table's flange contact
  onset (the smaller of the two sides), where the profiles give one.

``on_geometry`` gives the vehicle with those constants; ``"paper"`` gives the vehicle unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from raildyn_core.contact import hertz, kalker
from raildyn_core.contact.en15302 import equivalent_conicity
from raildyn_core.schema.contact_geometry import ContactGeometry
from raildyn_core.vehicle import Contact, Vehicle, contact_constants

#: Vehicle parameters that a profile geometry replaces: sent with one, they are refused (422) naming them.
#: k_yr and sigma are the paper's flange spring, which the profiles' second contact replaces.
REPLACED_BY_GEOMETRY = ("gamma_e", "gamma_w", "rho_w", "rho_r", "r_w", "e_w", "k_yr", "sigma")

#: Points of the harmonic linearisation over one period.
_N_PHASE = 720


@dataclass(frozen=True)
class LinearGeometry:
    """The linear model's geometric constants of one contact geometry (SI units, rad)."""

    amplitude_mm: float
    centre_mm: float
    gamma_e: float
    gamma_w: float
    r_w: float
    e_w: float
    eps_r: float
    eps_w: float
    lam: float
    hertz_B: float  # half transverse relative curvature at the centre, 1/m
    flange_y_mm: float  # smaller |displacement| at which a flange contact begins (table, roll); NaN: none

    def derived(self) -> dict[str, float]:
        """Entries for a result's ``derived`` block: what was linearised, and where."""
        return {"linearisation_amplitude_mm": self.amplitude_mm, "linearisation_centre_mm": self.centre_mm,
                "gamma_w": self.gamma_w, "r_w_m": self.r_w, "e_w_m": self.e_w,
                **({"flange_contact_y_mm": self.flange_y_mm} if math.isfinite(self.flange_y_mm) else {})}


@dataclass(frozen=True)
class GeometryVehicle(Vehicle):
    """A vehicle on a contact table: gamma_e, gamma_w, r_w, e_w from the table and its linear contact
    constants (``table_contact``), which ``models.params.pack`` takes instead of the paper's radii."""

    table_contact: Contact | None = None
    linearisation: LinearGeometry | None = None


def _harmonic(y: np.ndarray, f: np.ndarray, centre: float, amp: float) -> float:
    t = np.linspace(0.0, 2 * math.pi, _N_PHASE + 1)[:-1]
    yy = centre + amp * np.sin(t)
    if yy.min() < y[0] or yy.max() > y[-1]:
        raise ValueError(f"contact_geometry.linearisation_amplitude_mm: {amp:g} mm about the centre "
                         f"{centre:.3g} mm leaves the contact table (+-{y[-1]:g} mm)")
    return float(np.mean(np.interp(yy, y, f) * np.sin(t)) * 2.0 / amp)


@lru_cache(maxsize=32)
def _linearise(canonical: str) -> LinearGeometry:
    g = ContactGeometry.model_validate_json(canonical)
    amp = g.linearisation_amplitude_mm
    flat = g.table(roll=False)
    ok = np.isfinite(flat.delta_r_mm)
    if ok.sum() < 3:
        raise ValueError("contact_geometry: the wheel and rail profiles do not meet over the table")
    res = equivalent_conicity(flat.y_mm[ok], flat.delta_r_mm[ok], [amp])
    gamma_e = float(res["equivalent_conicity"][0])
    centre = float(res["centre_mm"])
    if not (math.isfinite(gamma_e) and gamma_e > 0):
        raise ValueError(f"contact_geometry: no positive equivalent conicity at {amp:g} mm ({gamma_e}): "
                         "the linear model needs one")
    t = g.table(roll=True)
    y, ang, roll = t.y_mm, t.contact_angle_rad, t.roll_rad
    if not (np.all(np.isfinite(ang)) and np.all(np.isfinite(roll))):
        good = np.isfinite(ang).all(axis=0) & np.isfinite(roll)
        y, ang, roll = y[good], ang[:, good], roll[good]
    slope_r = _harmonic(y, 0.5 * (ang[0] - ang[1]), centre, amp) * 1e3  # 1/mm -> 1/m
    slope_roll = _harmonic(y, roll, centre, amp) * 1e3
    def at(a: np.ndarray) -> float:
        return float(np.interp(centre, t.y_mm, a))
    gamma_w = 0.5 * (at(t.contact_angle_rad[0]) + at(t.contact_angle_rad[1]))
    r_w = 0.5e-3 * (at(t.rolling_radius_mm[0]) + at(t.rolling_radius_mm[1]))
    e_w = 0.5e-3 * (at(t.track_y_mm[0]) + at(t.track_y_mm[1]))
    curv = 0.5 * sum(at(t.wheel_curvature_per_mm[s]) + at(t.rail_curvature_per_mm[s]) for s in (0, 1))
    hertz_B = 0.5 * curv * 1e3
    if not hertz_B > 0:
        raise ValueError(f"contact_geometry: the profiles' transverse relative curvature at the centre is "
                         f"{2 * hertz_B:.3g} 1/m (not convex): no Hertz contact for the linear model")
    fl = [abs(x) for x in t.flange_contact_y_mm() if math.isfinite(x)]
    return LinearGeometry(amplitude_mm=amp, centre_mm=centre, gamma_e=gamma_e, gamma_w=gamma_w, r_w=r_w, e_w=e_w,
                          eps_r=e_w * slope_r, eps_w=e_w * (slope_r - slope_roll), lam=r_w * slope_roll,
                          hertz_B=hertz_B, flange_y_mm=min(fl) if fl else math.nan)


def linearise(geometry: ContactGeometry) -> LinearGeometry:
    """The linear constants of a geometry (cached by its content)."""
    return _linearise(geometry.model_dump_json())


def table_contact(v: Vehicle, lg: LinearGeometry) -> Contact:
    """``vehicle.contact_constants`` with the table's curvatures and coefficients instead of the radii."""
    Q = v.wheel_load
    A, B = 0.5 / lg.r_w, lg.hertz_B
    a, b = hertz.semi_axes(Q, A, B, v.E, v.nu)
    C11, C22, C23 = kalker.coefficients(a / b, v.nu)
    G = v.G
    f11, f22, f23 = G * a * b * C11, G * a * b * C22, G * (a * b) ** 1.5 * C23
    return Contact(Q_w=Q, a=a, b=b, C11=C11, C22=C22, C23=C23, f11=f11, f22=f22, f23=f23,
                   chi_x=f11 / Q, chi_y=f22 / Q, chi_s=f23 / (lg.r_w * Q), lam=lg.lam, eps_r=lg.eps_r,
                   eps_w=lg.eps_w, gamma_e_from_radii=lg.gamma_e, hertz_A=A, hertz_B=B)


def on_geometry(v: Vehicle, geometry: ContactGeometry | str | None) -> tuple[Vehicle, Contact]:
    """(vehicle, its linear contact constants) on a geometry; ``"paper"`` (or None): v unchanged."""
    if geometry is None or isinstance(geometry, str):
        return v, contact_constants(v)
    lg = linearise(geometry)
    base = replace(v, gamma_e=lg.gamma_e, gamma_w=lg.gamma_w, r_w=lg.r_w, e_w=lg.e_w)
    if math.isfinite(lg.flange_y_mm):  # the results' flange check is |y_w - zeta| > sigma / 2
        base = replace(base, sigma=2e-3 * lg.flange_y_mm)
    c = table_contact(base, lg)
    fields = {k: getattr(base, k) for k in Vehicle.__dataclass_fields__}
    return GeometryVehicle(**fields, table_contact=c, linearisation=lg), c


def conflicting_overrides(overrides: dict[str, float]) -> list[str]:
    """The vehicle overrides that a profile geometry replaces, sorted."""
    return sorted(set(overrides) & set(REPLACED_BY_GEOMETRY))


__all__ = ["GeometryVehicle", "LinearGeometry", "REPLACED_BY_GEOMETRY", "conflicting_overrides", "linearise",
           "on_geometry", "table_contact"]
