"""Contact geometry of a wheelset on a track from profile tables: the table of a pair, cached by content.

For each lateral displacement y of the wheelset (mm, positive to the left) on a uniform grid, per side
(0 = left, 1 = right): the contact point on the wheel and on the rail, the rolling radius, the contact
angle, the transverse curvatures Hertz needs, and the second (flange) contact point where the gap has a
second minimum; with ``roll=True`` the wheelset's roll angle is found too (both wheels touching).

The method is in docs/contact-geometry.md. The table's data and its interpolation are ``table_data``,
its construction ``table_build`` (the compiled search: ``contact_search``); here is the entry point:
each table is built once per content (a hash of the profile tables and the parameters) and cached.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict

from raildyn_core.contact.profiles import Profile
from raildyn_core.contact.table_build import (
    CURVATURE_WINDOW_MM,
    GAUGE_POINT_DEPTH_MM,
    SAMPLE_STEP_MM,
    SLOPE_WINDOW_MM,
    build,
)
from raildyn_core.contact.table_data import FLANGE_CONTACT_ANGLE_RAD, ContactTable, Geometry, lookup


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
    table = build(wheels, rails, g, y_max_mm, dy_mm, roll, key)
    _CACHE[key] = table
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return table


__all__ = ["ContactTable", "FLANGE_CONTACT_ANGLE_RAD", "GAUGE_POINT_DEPTH_MM", "Geometry", "contact_table",
           "lookup", "table_key"]
