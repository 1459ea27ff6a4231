"""The kernel table of a contact table: what the non-linear model reads per wheel (``table_load``).

From the table with roll (``ContactTable``, mm and rad) on its uniform grid, in metres: rolling radii,
contact angles and their cosines and sines, the contact points' distances from the track centre, the roll
and its slope. Between the two flange onsets (the displacements where the table's contact point jumps to
a flange, contact angle 45 deg: ``ContactTable.flange_contact_y_mm``) these are the table's; beyond an
onset every row holds the values of the last row before it: the wheelset stays on its treads while the
flange, an elastic contact of its own, takes the lateral load (the rigid table would have it climb the
flange instead).

The flange contact (``table_load.flange_contact``), in series with the rail's lateral stiffness k_yr
(the paper's flange spring, a property of the track): normal force N = K delta^1.5 (Hertz) on the normal
approach delta = (|d| - onset) (sin g_f - cos g_f tan g_t) of a wheelset moved by |d| - onset past the
onset at the height its tread holds (g_f: the flange's contact angle, the table's second contact at the
last tread row; g_t: the tread's angle there). K from the Hertz ellipse at the flange point, its
transverse curvatures those of the first row on the flange, in the rolling direction cos(g_f) / r_f
(a cone of angle g_f on a straight rail): Johnson, Contact Mechanics (1985), section 3.5, the approach
delta = p0 b K(e) / E* with p0 = 3 N / (2 pi a b), b the minor semi-axis and K(e) the complete elliptic
integral of the first kind (delta = a^2 / R for a circle; tests/test_nonlinear_on_table.py).
"""

from __future__ import annotations

import math

import numpy as np

from raildyn_core.contact import hertz
from raildyn_core.contact.table_data import ContactTable
from raildyn_core.contact.table_load import (
    ANG_1,
    COS_1,
    H_APPROACH_1,
    H_COS_1,
    H_DY,
    H_HERTZ_1,
    H_ONSET_1,
    H_R_1,
    H_SIN_1,
    H_TY_1,
    H_Y0,
    HEAD,
    N_HEAD,
    N_ROWS,
    R_1,
    ROLL,
    ROLL_SLOPE,
    SIN_1,
    TY_1,
)

#: An onset beyond the table (no flange in it): the flange never touches, m.
NO_FLANGE_M = 1.0

#: The paper's cone: no table (``models.nonlinear.rhs`` takes the paper's path on an empty one).
PAPER = np.zeros((N_ROWS, 0))


def hertz_constant(N: float, A: float, B: float, E_mod: float, nu: float) -> float:
    """K of N = K delta^1.5 for half relative curvatures A, B (1/m): Johnson (1985) section 3.5."""
    from scipy.special import ellipk  # here: scipy.special stays off a plain run's start-up

    a, b = hertz.semi_axes(N, A, B, E_mod, nu)
    major, minor = max(a, b), min(a, b)
    e_star = E_mod / (2.0 * (1.0 - nu * nu))
    delta = 3.0 * N / (2.0 * math.pi * a * b) * minor * float(ellipk(1.0 - (minor / major) ** 2)) / e_star
    return N / delta ** 1.5


def _fill_beyond(arr: np.ndarray, y: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """arr with the rows of y > hi (and < lo) replaced by the last row inside [lo, hi]."""
    out = arr.copy()
    inside = np.nonzero((y >= lo) & (y <= hi))[0]
    out[..., y > hi] = arr[..., inside[-1], None]
    out[..., y < lo] = arr[..., inside[0], None]
    return out


def _flange(t: ContactTable, side: int, onset_mm: float, wheel_load: float, E_mod: float,
            nu: float) -> tuple[float, ...]:
    """(onset m (signed), sin g_f, cos g_f, approach per lateral m, K, flange track distance m, r_f m)."""
    if not math.isfinite(onset_mm):
        return (NO_FLANGE_M if side == 0 else -NO_FLANGE_M), 1.0, 0.0, 0.0, 0.0, 0.0, 0.0
    y = t.y_mm
    sign = 1.0 if side == 0 else -1.0
    tread = np.nonzero(sign * y < abs(onset_mm))[0]
    last = int(tread[-1] if side == 0 else tread[0])  # the last tread row before the onset
    on = int(last + 1 if side == 0 else last - 1)  # the first row on the flange
    g_f = t.second_contact_angle_rad[side, last]
    if not math.isfinite(g_f):
        g_f = t.contact_angle_rad[side, on]
    ty = t.second_track_y_mm[side, last]
    ty = t.track_y_mm[side, on] if not math.isfinite(ty) else ty
    r_f = t.second_rolling_radius_mm[side, last]
    r_f = t.rolling_radius_mm[side, on] if not math.isfinite(r_f) else r_f
    g_t = t.contact_angle_rad[side, last]
    approach = math.sin(g_f) - math.cos(g_f) * math.tan(g_t)
    B = 0.5e3 * (t.wheel_curvature_per_mm[side, on] + t.rail_curvature_per_mm[side, on])
    A = math.cos(g_f) / (2e-3 * r_f)
    if not (approach > 0 and B > 0 and A > 0):
        raise ValueError(f"contact_geometry: the {('left', 'right')[side]} flange contact at "
                         f"{onset_mm:.2f} mm is not convex or not steeper than the tread (relative "
                         f"curvature {2 * B:.3g} 1/m, angle {math.degrees(g_f):.1f} deg): no Hertz contact")
    K = hertz_constant(wheel_load, A, B, E_mod, nu)
    return (onset_mm * 1e-3, math.sin(g_f), math.cos(g_f), approach, K, ty * 1e-3, r_f * 1e-3)


def _kernel(t: ContactTable, wheel_load: float, E_mod: float, nu: float) -> np.ndarray:
    if not t.roll:
        raise ValueError("the non-linear model needs the contact table with roll")
    left, right = t.flange_contact_y_mm()
    y = t.y_mm
    lo = right if math.isfinite(right) else -np.inf
    hi = left if math.isfinite(left) else np.inf
    rows = np.empty((N_ROWS, y.size))
    rows[R_1:R_1 + 2] = t.rolling_radius_mm * 1e-3
    rows[ANG_1:ANG_1 + 2] = t.contact_angle_rad
    rows[TY_1:TY_1 + 2] = t.track_y_mm * 1e-3
    rows[ROLL] = t.roll_rad
    rows[:ROLL + 1] = _fill_beyond(rows[:ROLL + 1], y, lo, hi)
    if not np.all(np.isfinite(rows[:ROLL + 1])):
        raise ValueError("contact_geometry: the contact table has rows where the profiles do not meet "
                         "between the flanges; the non-linear model needs contact everywhere there")
    rows[ROLL_SLOPE] = np.gradient(rows[ROLL], y * 1e-3)
    rows[COS_1:COS_1 + 2] = np.cos(rows[ANG_1:ANG_1 + 2])
    rows[SIN_1:SIN_1 + 2] = np.sin(rows[ANG_1:ANG_1 + 2])
    rows[HEAD] = 0.0
    rows[HEAD, H_Y0], rows[HEAD, H_DY] = t.y0_mm * 1e-3, t.dy_mm * 1e-3
    for side, onset in ((0, left), (1, right)):
        vals = _flange(t, side, onset, wheel_load, E_mod, nu)
        for col, v in zip((H_ONSET_1, H_SIN_1, H_COS_1, H_APPROACH_1, H_HERTZ_1, H_TY_1, H_R_1), vals, strict=True):
            rows[HEAD, col + side] = v
    assert N_HEAD <= y.size
    return rows


_CACHE: dict[tuple[str, float, float, float], np.ndarray] = {}


def kernel_table(t: ContactTable, wheel_load: float, E_mod: float, nu: float) -> np.ndarray:
    """The table's kernel array (``table_load`` rows), cached by the table's content and the loads."""
    key = (t.key, float(wheel_load), float(E_mod), float(nu))
    hit = _CACHE.get(key)
    if hit is None:
        if len(_CACHE) >= 32:
            _CACHE.pop(next(iter(_CACHE)))
        hit = _CACHE[key] = _kernel(t, *key[1:])
    return hit


__all__ = ["PAPER", "hertz_constant", "kernel_table"]
