"""Contact geometry of a wheelset on a track from profile tables: the contact search and the table.

For each lateral displacement y of the wheelset (mm, positive to the left) on a uniform grid, per side
(0 = left, 1 = right): the contact point on the wheel and on the rail, the rolling radius, the contact
angle, the transverse curvatures Hertz needs, and the second (flange) contact point where the gap has a
second minimum; with ``roll=True`` the wheelset's roll angle is found too (both wheels touching).

Method (docs/contact-geometry.md). Each side works in its own *outward* track frame (Y lateral, away
from the track centre; Z up): the rail canted by the inclination (head toward the track centre) and
placed so that its gauge point (the innermost point within 14 mm below the top of rail) is at Y = G/2;
the wheel's measuring circle at Y = FB/2 + 70 mm + the side's outward shift (+y left, -y right). The
contact point is the minimum over the wheel's points of the vertical gap between the wheel and the rail
(a rigid contact: no penetration), refined to a fraction of the grid by a parabola. Without roll (the
EN 15302 search) each side is found on its own. With roll the roll angle phi solves
g_left(phi) = g_right(-phi), the two minimum gaps equal, so that one vertical position of the axle
closes both (regula falsi in numba, the gap being monotonic in phi).

The table is built once per content (a hash of the profile tables and the parameters) and cached;
its arrays are on a uniform y grid (``y0_mm``, ``dy_mm``) so that compiled kernels interpolate them by
index arithmetic (:func:`lookup`).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from raildyn_core.contact.profiles import Profile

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
#: A contact point is on the flange when its contact angle exceeds this, rad (45 deg: the tread and the
#: flange root of new profiles stay far below, the flange flank of S1002 is at 70 deg).
FLANGE_CONTACT_ANGLE_RAD = math.pi / 4
#: Smallest rise of the gap between two local minima for the second to count as a distinct contact, mm.
SECOND_CONTACT_BARRIER_MM = 1e-3
#: Roll bracket, rad: a wheelset climbing its flange by 20 mm rolls by 20/1500 ~ 0.013 rad.
MAX_ROLL_RAD = 0.05


@dataclass(frozen=True)
class Geometry:
    """Track and wheelset dimensions of a contact table (mm; inclination as a tangent)."""

    track_gauge_mm: float = 1435.0
    rail_inclination: float = 0.025
    flange_back_spacing_mm: float = 1360.0
    left_wheel_diameter_mm: float = 920.0
    right_wheel_diameter_mm: float = 920.0


@dataclass
class ContactTable:
    """The contact geometry against the wheelset displacement y (uniform grid). Arrays of shape (n,) or
    (2, n) with side 0 = left, 1 = right; lengths in mm, angles in rad, curvatures in 1/mm.

    ``contact_angle_rad``: angle of the contact normal from the vertical in the track frame, positive
    when it tilts toward the track centre (the flange side of that wheel); in the wheelset's frame it is
    ``contact_angle_rad - roll`` (left) and ``+ roll`` (right). ``wheel_curvature``: +convex toward the
    rail (a hollow tread is negative); ``rail_curvature``: +convex (a crown). ``second_*``: the flange (or
    other) second minimum of the gap, NaN where the profiles give none; ``second_clearance_mm`` is its
    vertical clearance (0: two-point contact).
    """

    y0_mm: float
    dy_mm: float
    y_mm: np.ndarray
    wheel_y_mm: np.ndarray  # contact point on the wheel, wheel profile frame
    rail_y_mm: np.ndarray  # contact point on the rail, the rail table's (upright) frame
    track_y_mm: np.ndarray  # contact point's distance from the track centre
    rolling_radius_mm: np.ndarray
    contact_angle_rad: np.ndarray
    wheel_curvature_per_mm: np.ndarray
    rail_curvature_per_mm: np.ndarray
    second_wheel_y_mm: np.ndarray
    second_track_y_mm: np.ndarray
    second_clearance_mm: np.ndarray
    second_contact_angle_rad: np.ndarray
    second_rolling_radius_mm: np.ndarray
    roll_rad: np.ndarray
    roll: bool
    geometry: Geometry
    key: str
    build_time_s: float = 0.0
    gauge_point_rail_y_mm: float = 0.0  # the gauge point on the rail table (upright frame)
    flange_gap_nominal_mm: float = field(default=math.nan)

    @property
    def delta_r_mm(self) -> np.ndarray:
        """r_left - r_right, mm."""
        return self.rolling_radius_mm[0] - self.rolling_radius_mm[1]

    def flange_contact_y_mm(self, angle_rad: float = FLANGE_CONTACT_ANGLE_RAD) -> tuple[float, float]:
        """(left, right): the displacement where the contact point first reaches ``angle_rad`` (the left
        wheel's flange, y > 0; the right one's, y < 0), interpolated; NaN if never in the table."""
        out = []
        for side, sign in ((0, 1.0), (1, -1.0)):
            y = sign * self.y_mm
            a = self.contact_angle_rad[side]
            order = np.argsort(y)
            y, a = y[order], a[order]
            m = y >= 0
            y, a = y[m], a[m]
            hit = np.nonzero(a >= angle_rad)[0]
            if hit.size == 0:
                out.append(math.nan)
                continue
            k = int(hit[0])
            if k == 0:
                out.append(sign * float(y[0]))
                continue
            t = (angle_rad - a[k - 1]) / (a[k] - a[k - 1])
            out.append(sign * float(y[k - 1] + t * (y[k] - y[k - 1])))
        return out[0], out[1]

    def kernel_arrays(self) -> tuple[float, float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(y0, dy, rolling radius (2, n), contact angle (2, n), roll (n,), second clearance (2, n)):
        contiguous float64 arrays for :func:`lookup` in compiled code."""
        c = np.ascontiguousarray
        return (self.y0_mm, self.dy_mm, c(self.rolling_radius_mm), c(self.contact_angle_rad), c(self.roll_rad),
                c(self.second_clearance_mm))


@njit(cache=True)
def lookup(y0, dy, arr, y):
    """Linear interpolation of a uniform-grid table ``arr`` (shape (n,)) at y, clamped to its ends."""
    n = arr.shape[0]
    u = (y - y0) / dy
    if u <= 0.0:
        return arr[0]
    if u >= n - 1:
        return arr[n - 1]
    j = int(u)
    t = u - j
    return arr[j] * (1.0 - t) + arr[j + 1] * t


# ------------------------------------------------------------------------------------------- kernels


@njit(cache=True)
def _side_gaps(wz, wy0, hw, rz, ry0, hr, ell0, r0, shift, phi, gap):
    """Vertical gap wheel - rail at each wheel sample (inf off the rail) for an outward shift and a roll
    phi raising this wheel, relative to the axle centre's height; returns the index of the minimum."""
    c, s = math.cos(phi), math.sin(phi)
    nr = rz.shape[0]
    best = np.inf
    ib = -1
    for i in range(wz.shape[0]):
        ell = ell0 + wy0 + i * hw
        zr = wz[i] - r0
        yy = ell * c - zr * s + shift
        zz = zr * c + ell * s
        u = (yy - ry0) / hr
        if u < 0.0 or u >= nr - 1:
            gap[i] = np.inf
            continue
        j = int(u)
        t = u - j
        g = zz - (rz[j] * (1.0 - t) + rz[j + 1] * t)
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
    nr = rz.shape[0]
    m_n = idx.shape[0]
    vals = np.empty(m_n)
    best = np.inf
    kb = -1
    for m in range(m_n):
        i = idx[m]
        ell = ell0 + wy0 + i * hw
        zr = wz[i] - r0
        yy = ell * c - zr * s + shift
        u = (yy - ry0) / hr
        if u < 0.0 or u >= nr - 1:
            vals[m] = np.inf
            continue
        j = int(u)
        t = u - j
        g = zr * c + ell * s - (rz[j] * (1.0 - t) + rz[j + 1] * t)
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
def _search(wz_l, wy0_l, rz_l, ry0_l, r0_l, wz_r, wy0_r, rz_r, ry0_r, r0_r, hw, hr, ell0, ys, roll, barrier,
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


# ------------------------------------------------------------------------------------ preparation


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


def table_key(wheels: tuple[Profile, Profile], rails: tuple[Profile, Profile], g: Geometry, y_max_mm: float,
              dy_mm: float, roll: bool) -> str:
    h = hashlib.sha256()
    for p in (*wheels, *rails):
        h.update(p.key())
    h.update(repr((g, y_max_mm, dy_mm, roll, SAMPLE_STEP_MM, SLOPE_WINDOW_MM, CURVATURE_WINDOW_MM)).encode())
    return h.hexdigest()


_CACHE: OrderedDict[str, ContactTable] = OrderedDict()
CACHE_SIZE = 32


def contact_table(wheel: Profile, rail: Profile, geometry: Geometry | None = None, *,
                  right_wheel: Profile | None = None, right_rail: Profile | None = None,
                  y_max_mm: float = 12.0, dy_mm: float = 0.05, roll: bool = True) -> ContactTable:
    """The contact table of the pair over y in [-y_max_mm, y_max_mm] (step dy_mm), cached by content.
    ``roll=False`` is the EN 15302 search (rigid profiles, no wheelset roll)."""
    g = geometry or Geometry()
    wheels = (wheel, right_wheel or wheel)
    rails = (rail, right_rail or rail)
    key = table_key(wheels, rails, g, y_max_mm, dy_mm, roll)
    hit = _CACHE.get(key)
    if hit is not None:
        _CACHE.move_to_end(key)
        return hit
    table = _build(wheels, rails, g, y_max_mm, dy_mm, roll, key)
    _CACHE[key] = table
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return table


def _build(wheels, rails, g: Geometry, y_max_mm: float, dy_mm: float, roll: bool, key: str) -> ContactTable:
    t0 = time.perf_counter()
    h = SAMPLE_STEP_MM
    n = int(round(2 * y_max_mm / dy_mm)) + 1
    ys = np.linspace(-y_max_mm, y_max_mm, n)
    w = [_prepare_wheel(p, h) for p in wheels]
    r = [_prepare_rail(p, g, h) for p in rails]
    r0 = (g.left_wheel_diameter_mm / 2, g.right_wheel_diameter_mm / 2)
    ell0 = g.flange_back_spacing_mm / 2 + MEASURING_CIRCLE_OFFSET_MM
    out = np.empty((n, 9))
    _search(w[0].z, w[0].y0, r[0].z, r[0].y0, r0[0], w[1].z, w[1].y0, r[1].z, r[1].y0, r0[1], h, h, ell0, ys,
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


__all__ = ["ContactTable", "FLANGE_CONTACT_ANGLE_RAD", "GAUGE_POINT_DEPTH_MM", "Geometry", "contact_table",
           "lookup", "table_key"]
