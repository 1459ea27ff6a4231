"""Contact geometries behind one registry (issue #22 item 2): the paper's cone and a profile pair's table.

A geometry answers what the models ask of it:

- ``linear(vehicle, spec)``: the vehicle with the geometry's constants and its linear contact constants
  (``vehicle.Contact``): the paper's radii, or the table's linearisation (``table_vehicle.on_geometry``);
- ``nonlinear(vehicle, P)``: (P, T) for the non-linear kernels, T the kernel table
  (``contact.table_kernel``; ``PAPER``, empty, on the cone, where the kernels take the paper's equations);
- ``derived(vehicle)``: what a result says about the geometry (where it was linearised).

``GEOMETRIES`` holds them by kind; ``geometry_for(spec)`` picks the kind of a request's ``contact_geometry``
(``"paper"`` or None: the cone; a ``ContactGeometry``: the table).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from raildyn_core.contact.table_kernel import PAPER
from raildyn_core.schema.contact_geometry import ContactGeometry
from raildyn_core.vehicle import Contact, Vehicle, contact_constants


class Geometry(Protocol):
    kind: str

    def linear(self, vehicle: Vehicle, spec: Any) -> tuple[Vehicle, Contact]: ...

    def nonlinear(self, vehicle: Vehicle, P: Any) -> tuple[Any, np.ndarray]: ...

    def derived(self, vehicle: Vehicle) -> dict[str, float]: ...


class PaperCone:
    """The paper's constant cone (gamma_e, gamma_w, eps of (45), lambda of (20)) and flange spring (10)."""

    kind = "paper"

    def linear(self, vehicle: Vehicle, spec: Any) -> tuple[Vehicle, Contact]:
        return vehicle, contact_constants(vehicle)

    def nonlinear(self, vehicle: Vehicle, P: Any) -> tuple[Any, np.ndarray]:
        return P, PAPER

    def derived(self, vehicle: Vehicle) -> dict[str, float]:
        return {}


class ProfileTable:
    """A wheel and rail profile pair's contact table (docs/contact-geometry.md)."""

    kind = "table"

    def linear(self, vehicle: Vehicle, spec: Any) -> tuple[Vehicle, Contact]:
        from raildyn_core.models.table_vehicle import on_geometry

        return on_geometry(vehicle, spec)

    def nonlinear(self, vehicle: Vehicle, P: Any) -> tuple[Any, np.ndarray]:
        from raildyn_core.models.table_vehicle import nonlinear_table

        P, T = nonlinear_table(vehicle, P)
        if T is None:
            raise ValueError("the non-linear model on a profile table needs the vehicle from its linear() step")
        return P, T

    def derived(self, vehicle: Vehicle) -> dict[str, float]:
        lg = getattr(vehicle, "linearisation", None)
        return {} if lg is None else lg.derived()


GEOMETRIES: dict[str, Geometry] = {g.kind: g for g in (PaperCone(), ProfileTable())}


def geometry_for(spec: ContactGeometry | str | None) -> Geometry:
    """The geometry of a request's ``contact_geometry``."""
    if spec is None or spec == "paper":
        return GEOMETRIES["paper"]
    if isinstance(spec, ContactGeometry):
        return GEOMETRIES["table"]
    raise ValueError(f'contact_geometry: "paper" or a geometry object, got {spec!r}')


def geometry_of(vehicle: Vehicle) -> Geometry:
    """The geometry a vehicle was put on (by ``Geometry.linear``)."""
    return GEOMETRIES["table"] if getattr(vehicle, "geometry_json", "") else GEOMETRIES["paper"]


__all__ = ["GEOMETRIES", "Geometry", "PaperCone", "ProfileTable", "geometry_for", "geometry_of"]
