"""Building a contact table from profile tables: the profiles resampled and placed, the compiled search
(``contact_search``) run over the displacements, its rows turned into the table's arrays.

The rail is canted by the inclination (head toward the track centre) and placed so that its gauge
point (the innermost point within 14 mm below the top of rail) is at Y = G/2 in the side's outward
track frame (docs/contact-geometry.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from raildyn_core.contact.contact_search import search
from raildyn_core.contact.profiles import Profile
from raildyn_core.contact.table_data import ContactTable, Geometry

#: Depth below the top of rail at which the gauge is measured, mm (EN 13848-1; EN 15302 uses the same gauge point).
GAUGE_POINT_DEPTH_MM = 14.0
#: Distance of the measuring circle from the wheel's inner face (flange back), mm (EN 13715: 70 mm).
MEASURING_CIRCLE_OFFSET_MM = 70.0
#: Sampling step of the resampled profiles, mm: 0.02 mm keeps the refined contact point smooth to
#: ~1e-4 mm and the search of a 481-row table well under a second.
SAMPLE_STEP_MM = 0.02
#: Half-widths of the windows of the local quadratic fits that give slopes and curvatures, mm: a user
#: table's corners would otherwise give infinite curvatures; the slope's window is narrower because the
#: contact angle on a gauge corner (R13, slope ~3) changes by ~0.1 rad per mm.
SLOPE_WINDOW_MM = 0.1
CURVATURE_WINDOW_MM = 0.5
#: Smallest rise of the gap between two local minima for the second to count as a distinct contact, mm.
SECOND_CONTACT_BARRIER_MM = 1e-3
#: Roll bracket, rad: a wheelset climbing its flange by 20 mm rolls by 20/1500 ~ 0.013 rad.
MAX_ROLL_RAD = 0.05


@dataclass(frozen=True)
class _Wheel:
    y0: float
    z: np.ndarray
    d1: np.ndarray
    d2: np.ndarray


@dataclass(frozen=True)
class _Rail:
    y0: float  # outward track frame, first sample
    z: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    cos_b: float
    sin_b: float
    off_y: float  # outward Y = rotated y + off_y; Z = rotated z + off_z
    off_z: float
    gauge_point_y: float  # upright frame


def _derivatives(z: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    w1 = 2 * max(2, int(round(SLOPE_WINDOW_MM / h))) + 1
    w2 = 2 * max(2, int(round(CURVATURE_WINDOW_MM / h))) + 1
    from scipy.signal import savgol_filter  # here: scipy.signal stays off a plain run's start-up

    return savgol_filter(z, w1, 2, deriv=1, delta=h), savgol_filter(z, w2, 2, deriv=2, delta=h)


def _dense(p: Profile, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The table on a uniform grid of step h (shape-preserving cubic, C1: no overshoot at a corner)."""
    y = np.arange(p.y[0], p.y[-1] + 1e-9, h)
    from scipy.interpolate import PchipInterpolator  # here: off a plain run's start-up

    return y, PchipInterpolator(p.y, p.z)(y)


def _prepare_wheel(p: Profile, h: float) -> _Wheel:
    y, z = _dense(p, h)
    d1, d2 = _derivatives(z, h)
    return _Wheel(float(y[0]), z, d1, d2)


def _prepare_rail(p: Profile, g: Geometry, h: float) -> _Rail:
    y, z = _dense(p, h / 2)
    beta = math.atan(g.rail_inclination)
    cb, sb = math.cos(beta), math.sin(beta)
    # cant the head toward the track centre (negative y): the top's normal (0, 1) -> (-sin b, cos b)
    yc, zc = y * cb - z * sb, y * sb + z * cb
    top = int(np.argmax(zc))
    near = np.nonzero(zc >= zc[top] - GAUGE_POINT_DEPTH_MM)[0]
    gp = int(near[np.argmin(yc[near])])
    off_y, off_z = g.track_gauge_mm / 2 - yc[gp], -zc[top]
    # the part of the canted curve that is a graph Z(Y): from the top outward while Y keeps moving
    lo = top
    while lo > 0 and yc[lo - 1] < yc[lo]:
        lo -= 1
    hi = top
    while hi < len(yc) - 1 and yc[hi + 1] > yc[hi]:
        hi += 1
    ys, zs = yc[lo:hi + 1] + off_y, zc[lo:hi + 1] + off_z
    grid = np.arange(ys[0], ys[-1] + 1e-9, h)
    zg = np.interp(grid, ys, zs)
    d1, d2 = _derivatives(zg, h)
    return _Rail(float(grid[0]), zg, d1, d2, cb, sb, float(off_y), float(off_z), float(y[gp]))


def _interp_uniform(y0: float, h: float, arr: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.interp(x, y0 + h * np.arange(arr.shape[0]), arr)


def build(wheels, rails, g: Geometry, y_max_mm: float, dy_mm: float, roll: bool, key: str) -> ContactTable:
    t0 = time.perf_counter()
    h = SAMPLE_STEP_MM
    n = int(round(2 * y_max_mm / dy_mm)) + 1
    ys = np.linspace(-y_max_mm, y_max_mm, n)
    w = [_prepare_wheel(p, h) for p in wheels]
    r = [_prepare_rail(p, g, h) for p in rails]
    r0 = (g.left_wheel_diameter_mm / 2, g.right_wheel_diameter_mm / 2)
    ell0 = g.flange_back_spacing_mm / 2 + MEASURING_CIRCLE_OFFSET_MM
    out = np.empty((n, 9))
    search(w[0].z, w[0].y0, r[0].z, r[0].y0, r0[0], w[1].z, w[1].y0, r[1].z, r[1].y0, r0[1], h, h, ell0, ys,
            roll, SECOND_CONTACT_BARRIER_MM, MAX_ROLL_RAD, out)
    phi = out[:, 0]
    arrays: dict[str, list[np.ndarray]] = {k: [] for k in (
        "wheel_y", "rail_y", "track_y", "radius", "angle", "kw", "kr", "w2", "t2", "c2", "a2", "r2")}

    def point(s: int, fi: np.ndarray) -> tuple[np.ndarray, ...]:
        """Wheel y, outward track Y, radius, angle, curvatures of side s at fractional wheel indices."""
        ws, rs = w[s], r[s]
        ok = np.isfinite(fi) & (fi >= 0)
        fi = np.where(ok, fi, 0.0)
        wy = ws.y0 + fi * h
        wz = _interp_uniform(ws.y0, h, ws.z, wy)
        ps = phi if s == 0 else -phi
        ell, zr = ell0 + wy, wz - r0[s]
        shift = ys if s == 0 else -ys
        big_y = ell * np.cos(ps) - zr * np.sin(ps) + shift
        slope = _interp_uniform(rs.y0, h, rs.d1, big_y)
        curv_r = -_interp_uniform(rs.y0, h, rs.d2, big_y) / (1 + slope ** 2) ** 1.5
        wd1 = _interp_uniform(ws.y0, h, ws.d1, wy)
        curv_w = _interp_uniform(ws.y0, h, ws.d2, wy) / (1 + wd1 ** 2) ** 1.5
        nan = np.where(ok, 1.0, np.nan)
        return (wy * nan, big_y * nan, (r0[s] - wz) * nan, np.arctan(slope) * nan, curv_w * nan, curv_r * nan)

    for s in range(2):
        col = 1 + 4 * s
        wy, big_y, rad, ang, kw, kr = point(s, out[:, col])
        rs = r[s]
        # the contact point back in the rail table's upright frame (undo the placement and the cant)
        zc = _interp_uniform(rs.y0, h, rs.z, big_y) - rs.off_z
        yc = big_y - rs.off_y
        for name, val in (("wheel_y", wy), ("rail_y", yc * rs.cos_b + zc * rs.sin_b), ("track_y", big_y),
                          ("radius", rad), ("angle", ang), ("kw", kw), ("kr", kr)):
            arrays[name].append(val)
        f2 = np.where(out[:, col + 2] >= 0, out[:, col + 2], np.nan)
        wy2, big_y2, rad2, ang2, _, _ = point(s, f2)
        for name, val in (("w2", wy2), ("t2", big_y2), ("c2", out[:, col + 3]), ("a2", ang2), ("r2", rad2)):
            arrays[name].append(val)
    st = {k: np.array(v) for k, v in arrays.items()}
    # nominal flange gap per side: (G - FB - 2 Sd)/2 with Sd the flange thickness 10 mm above the tread
    sd = _flange_thickness(wheels[0])
    return ContactTable(
        y0_mm=float(ys[0]), dy_mm=float(ys[1] - ys[0]), y_mm=ys, wheel_y_mm=st["wheel_y"], rail_y_mm=st["rail_y"],
        track_y_mm=st["track_y"], rolling_radius_mm=st["radius"], contact_angle_rad=st["angle"],
        wheel_curvature_per_mm=st["kw"], rail_curvature_per_mm=st["kr"], second_wheel_y_mm=st["w2"],
        second_track_y_mm=st["t2"], second_clearance_mm=st["c2"], second_contact_angle_rad=st["a2"],
        second_rolling_radius_mm=st["r2"], roll_rad=phi, roll=roll, geometry=g, key=key,
        build_time_s=time.perf_counter() - t0, gauge_point_rail_y_mm=r[0].gauge_point_y,
        flange_gap_nominal_mm=(g.track_gauge_mm - g.flange_back_spacing_mm - 2 * sd) / 2 if math.isfinite(sd)
        else math.nan)


#: Height above the measuring circle's tread at which EN 13715 measures the flange thickness Sd, mm.
FLANGE_THICKNESS_HEIGHT_MM = 10.0


def _flange_thickness(wheel: Profile) -> float:
    """Sd: 70 mm + y of the flange face where it is 10 mm below the measuring circle (z = -10), mm;
    NaN for a wheel without a flange that deep (a cone)."""
    m = wheel.y < 0
    y, z = wheel.y[m], wheel.z[m]
    below = np.nonzero(z <= -FLANGE_THICKNESS_HEIGHT_MM)[0]
    if below.size == 0:
        return math.nan
    k = int(below[-1])  # the flange face: the last point (toward the tread) that deep
    if k + 1 >= len(y):
        return math.nan
    t = (-FLANGE_THICKNESS_HEIGHT_MM - z[k]) / (z[k + 1] - z[k])
    return MEASURING_CIRCLE_OFFSET_MM + float(y[k] + t * (y[k + 1] - y[k]))


__all__ = ["CURVATURE_WINDOW_MM", "GAUGE_POINT_DEPTH_MM", "MAX_ROLL_RAD", "MEASURING_CIRCLE_OFFSET_MM",
           "SAMPLE_STEP_MM", "SECOND_CONTACT_BARRIER_MM", "SLOPE_WINDOW_MM", "build"]
