"""The contact table as data: the track's dimensions, the table's arrays, and their interpolation.

``ContactTable`` holds the contact geometry against the wheelset's lateral displacement on a uniform y
grid (``y0_mm``, ``dy_mm``), so that compiled kernels interpolate it by index arithmetic (:func:`lookup`).
It is built by ``table_build`` and cached by ``contact_table``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

#: A contact point is on the flange when its contact angle exceeds this, rad (45 deg: the tread and the
#: flange root of new profiles stay far below, the flange flank of S1002 is at 70 deg).
FLANGE_CONTACT_ANGLE_RAD = math.pi / 4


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


__all__ = ["ContactTable", "FLANGE_CONTACT_ANGLE_RAD", "Geometry", "lookup"]
