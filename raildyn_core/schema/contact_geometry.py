"""The ``contact_geometry`` object of a request: a wheel and rail profile pair on a track
(contract: "Contact geometry"; conventions: docs/contact-geometry.md).

Here, not in ``analysis.conicity``, because the scenario uses it too (``Scenario.contact_geometry``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from raildyn_core.contact.profiles import MIN_POINTS, Profile, ProfileError, profile_from_spec
from raildyn_core.request_base import Request

if TYPE_CHECKING:  # at run time imported where used: table_data brings numba (0.2 s of the API's start-up)
    from raildyn_core.contact.table_data import ContactTable, Geometry

#: Vehicle parameters that a profile geometry replaces: sent with one, they are refused (422) naming them.
#: sigma is the paper's flange clearance, which the profiles give; k_yr (the rail's lateral stiffness) is not
#: replaced: the non-linear model's flange is the profiles' Hertz contact in series with it.
REPLACED_BY_GEOMETRY = ("gamma_e", "gamma_w", "rho_w", "rho_r", "r_w", "e_w", "sigma")


def conflicting_overrides(overrides: dict[str, float]) -> list[str]:
    """The vehicle overrides that a profile geometry replaces, sorted."""
    return sorted(set(overrides) & set(REPLACED_BY_GEOMETRY))


def refuse_replaced_overrides(vehicle: dict[str, float], geometry: object) -> None:
    """The 422 of a request (scenario, domain) whose vehicle overrides what its profile geometry gives."""
    bad = [] if isinstance(geometry, str) else conflicting_overrides(vehicle)
    if bad:
        raise PydanticCustomError(
            "geometry_override", "vehicle: {names} cannot be set with a profile contact_geometry, which "
            "gives them (the contact table's conicity, contact angle, radii and flange); leave them out or "
            'use contact_geometry "paper"', {"names": ", ".join(bad), "field": "vehicle"})



class PointTable(Request):
    """A profile as a point table in mm, y strictly increasing (conventions: docs/contact-geometry.md)."""

    y_mm: list[float] = Field(min_length=MIN_POINTS, max_length=20_000)
    z_mm: list[float] = Field(min_length=MIN_POINTS, max_length=20_000)


class CsvProfile(Request):
    """A profile as the text of a two-column CSV (y, z in mm; one header line allowed)."""

    csv: str = Field(min_length=1, max_length=2_000_000)


ProfileSpec = Annotated[str | PointTable | CsvProfile,
                        Field(description="a shipped name, a point table {y_mm, z_mm} or {csv: text}")]
# the shipped names as the schema's enums (contact.profiles' WHEEL_PROFILES and RAIL_PROFILES; a test keeps
# them equal), so a schema-valid name is one that exists
WheelProfileSpec = Annotated[Literal["S1002"] | PointTable | CsvProfile,
                             Field(description="the shipped \"S1002\", a point table {y_mm, z_mm} or {csv: text}")]
RailProfileSpec = Annotated[Literal["60E1", "UIC60"] | PointTable | CsvProfile,
                            Field(description="the shipped \"60E1\" (\"UIC60\" the same), a point table {y_mm, z_mm} "
                                              "or {csv: text}")]

class ContactGeometry(Request):
    """A wheel and rail profile pair on a track (the ``contact_geometry`` object of a request)."""

    wheel_profile: WheelProfileSpec = Field(default="S1002", description="\"S1002\" or a table (wheel frame)")
    rail_profile: RailProfileSpec = Field(default="60E1", description="\"60E1\" or a table (upright rail)")
    right_wheel_profile: WheelProfileSpec | None = Field(default=None,
                                                         description="when the right differs (else mirror)")
    right_rail_profile: RailProfileSpec | None = Field(default=None, description="when the right differs (else mirror)")
    track_gauge_mm: float = Field(default=1435.0, ge=1300.0, le=1750.0, description="between gauge points, mm")
    rail_inclination: float = Field(default=0.025, ge=0.0, le=0.1, description="cant as a tangent (1:40 = 0.025)")
    flange_back_spacing_mm: float = Field(default=1360.0, ge=1250.0, le=1700.0, description="mm")
    wheel_diameter_mm: float = Field(default=920.0, ge=300.0, le=1500.0, description="both wheels, mm")
    left_wheel_diameter_mm: float | None = Field(default=None, ge=300.0, le=1500.0, description="mm")
    right_wheel_diameter_mm: float | None = Field(default=None, ge=300.0, le=1500.0, description="mm")
    linearisation_amplitude_mm: float = Field(default=3.0, gt=0.0, le=10.0,
                                              description="amplitude at which the linear model is linearised, mm")

    @field_validator("wheel_profile", "right_wheel_profile", "rail_profile", "right_rail_profile")
    @classmethod
    def _valid_table(cls, v, info):
        if v is not None:
            kind = "wheel" if "wheel" in info.field_name else "rail"
            try:
                profile_from_spec(v, kind=kind, field=info.field_name)
            except ProfileError as e:
                raise PydanticCustomError("profile", e.reason) from None
        return v

    @model_validator(mode="after")
    def _play(self) -> ContactGeometry:
        if self.flange_back_spacing_mm >= self.track_gauge_mm - 20:
            raise ValueError(f"flange_back_spacing_mm {self.flange_back_spacing_mm:g} must be at least 20 mm below "
                             f"track_gauge_mm {self.track_gauge_mm:g} (the flanges need room)")
        return self

    def profiles(self) -> tuple[Profile, Profile, Profile | None, Profile | None]:
        def get(v, kind, name):
            return None if v is None else profile_from_spec(v, kind=kind, field=name)
        return (get(self.wheel_profile, "wheel", "wheel_profile"), get(self.rail_profile, "rail", "rail_profile"),
                get(self.right_wheel_profile, "wheel", "right_wheel_profile"),
                get(self.right_rail_profile, "rail", "right_rail_profile"))

    def geometry(self) -> Geometry:
        from raildyn_core.contact.table_data import Geometry

        return Geometry(track_gauge_mm=self.track_gauge_mm, rail_inclination=self.rail_inclination,
                        flange_back_spacing_mm=self.flange_back_spacing_mm,
                        left_wheel_diameter_mm=self.left_wheel_diameter_mm or self.wheel_diameter_mm,
                        right_wheel_diameter_mm=self.right_wheel_diameter_mm or self.wheel_diameter_mm)

    def table(self, *, roll: bool, y_max_mm: float = 12.0, dy_mm: float = 0.05) -> ContactTable:
        from raildyn_core.contact.contact_table import contact_table  # its numba kernels: not at the schema's import

        w, r, wr, rr = self.profiles()
        return contact_table(w, r, self.geometry(), right_wheel=wr, right_rail=rr, y_max_mm=y_max_mm, dy_mm=dy_mm,
                             roll=roll)
