"""The vehicle on a profile contact geometry for the sensitivities, and the geometry's own parameters.

On a profile pair (``contact_geometry``) the linear model's wheel-rail constants come from the contact table
(``models.table_vehicle``), so

- a vehicle parameter is perturbed on the vehicle *before* it is put on the table (``on_geometry`` again):
  Q_w, E, nu and G then act through the table's Hertz ellipse and Kalker coefficients, as they act through
  the paper's radii on the cone; the parameters the geometry replaces (``REPLACED_BY_GEOMETRY``) have no row;
- the geometry's parameters (track gauge, rail inclination, flange-back spacing, wheel diameter) get rows
  ``contact_geometry.<field>``: the state matrix is a central difference on contact tables rebuilt at
  p +- h, with the steps of ``GEOMETRY_STEPS``.

The steps are absolute, and chosen for two properties of the table's constants:

- they are not smooth everywhere: on S1002 / 60E1 the centred wheelset's contact point jumps from the
  tread (gamma_w 0.024) to near the flange root (0.063) 0.46 mm narrower than 1435 mm, 0.00088 below 1:40
  and 0.46 mm more flange-back spacing. A step across such a jump gives a difference quotient, no
  derivative: each row compares the forward and the backward difference of the critical eigenvalue and
  says so in its note when they differ by more than ``ONE_SIDED_TOL`` of the larger (a jump flips or
  multiplies one of them; the staircase below moves them by up to 35 %). The steps stay clear of the
  jumps at the defaults;
- they are staircases on a smooth trend. The table is sampled every 0.05 mm of lateral displacement
  (``ContactGeometry.table``), and a change of gauge or flange-back spacing by h moves each rail or wheel
  by h / 2: the constants step with period 0.1 mm of gauge. A step of whole periods samples both sides
  in the same phase, so the staircase cancels: 0.2 mm (half a period, 0.05 mm, is 1.3 % off; on a table
  sampled 4x finer +-0.1 mm agrees with it to 0.5 %). A rotation of the rail moves its contact point
  along the 60E1 points irregularly: V_cr steps every 1e-4 or so of inclination, so its step, 4e-4, spans
  several of them; its derivative is known to about 10 % (halving the step moves it by that much). The
  wheel diameter is smooth.

Halving the steps changes the elasticities to gauge, flange-back spacing and wheel diameter by less than
1 %, to the inclination by less than 15 % (tests/test_sensitivity_profiles.py).
"""

from __future__ import annotations

from dataclasses import replace

from raildyn_core.models.table_vehicle import on_geometry
from raildyn_core.schema.contact_geometry import REPLACED_BY_GEOMETRY, ContactGeometry
from raildyn_core.vehicle import Vehicle

#: central-difference step of each geometry parameter, in its unit (module docstring: whole periods of the
#: table's grid for gauge and flange-back spacing, clear of the contact-point jumps of S1002 / 60E1)
GEOMETRY_STEPS: dict[str, float] = {"track_gauge_mm": 0.2, "rail_inclination": 4e-4,
                                    "flange_back_spacing_mm": 0.2, "wheel_diameter_mm": 1.0}
GEOMETRY_UNITS = {"track_gauge_mm": "mm", "rail_inclination": "-", "flange_back_spacing_mm": "mm",
                  "wheel_diameter_mm": "mm"}
#: relative disagreement of the forward and backward differences above which a row warns of a jump
ONE_SIDED_TOL = 0.5
PREFIX = "contact_geometry."


def with_parameter(g: ContactGeometry, name: str, value: float) -> ContactGeometry:
    """The geometry with one parameter set; the wheel diameter moves every diameter given by the same amount."""
    if name == "wheel_diameter_mm":
        d = value - g.wheel_diameter_mm
        upd = {k: getattr(g, k) + d for k in ("left_wheel_diameter_mm", "right_wheel_diameter_mm")
               if getattr(g, k) is not None}
        return g.model_copy(update={"wheel_diameter_mm": value, **upd})
    return ContactGeometry.model_validate({**g.model_dump(), name: value})


class OnGeometry:
    """Perturbed vehicles on one contact geometry (or on the paper's cone when ``geometry`` is None)."""

    def __init__(self, base: Vehicle, geometry: ContactGeometry | None):
        self.base, self.geometry = base, geometry
        self.vehicle = base if geometry is None else on_geometry(base, geometry)[0]

    def parameters(self, names: tuple[str, ...]) -> tuple[str, ...]:
        """The vehicle parameters with a row: on a table, not those the geometry gives."""
        return names if self.geometry is None else tuple(n for n in names if n not in REPLACED_BY_GEOMETRY)

    def with_vehicle(self, name: str, value: float) -> Vehicle:
        v = replace(self.base if self.geometry is not None else self.vehicle, **{name: float(value)})
        v.check()
        return v if self.geometry is None else on_geometry(v, self.geometry)[0]

    def geometry_parameters(self) -> tuple[str, ...]:
        return () if self.geometry is None else tuple(GEOMETRY_STEPS)

    def geometry_value(self, name: str) -> float:
        assert self.geometry is not None
        return float(getattr(self.geometry, name))

    def with_geometry(self, name: str, value: float) -> Vehicle:
        assert self.geometry is not None
        return on_geometry(self.base, with_parameter(self.geometry, name, value))[0]

    def geometry_triple(self, name: str) -> tuple[Vehicle, Vehicle, float]:
        """(vehicle at p + h, at p - h, h)."""
        p0, h = self.geometry_value(name), GEOMETRY_STEPS[name]
        return self.with_geometry(name, p0 + h), self.with_geometry(name, p0 - h), h


def one_sided_note(forward: float, backward: float, name: str) -> str:
    """The row's note when the forward and backward differences disagree (a jump within the step)."""
    scale = max(abs(forward), abs(backward))
    if scale == 0 or abs(forward - backward) <= ONE_SIDED_TOL * scale:
        return ""
    return (f"the forward and backward differences disagree ({forward:.4g} and {backward:.4g} per unit): the "
            f"contact table's constants jump within +-{GEOMETRY_STEPS[name]:g}, the value is no derivative")


def describe_steps() -> str:
    return ("central differences of the state matrix (critical speed) and of the spectral comfort on contact "
            "tables rebuilt at p +- h, h = " + ", ".join(f"{k} {v:g} {GEOMETRY_UNITS[k]}"
                                                         for k, v in GEOMETRY_STEPS.items())
            + "; vehicle parameters perturbed before the vehicle is put on the table")


__all__ = ["GEOMETRY_STEPS", "GEOMETRY_UNITS", "OnGeometry", "PREFIX", "describe_steps", "one_sided_note",
           "with_parameter"]
