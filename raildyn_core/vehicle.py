"""Vehicle parameters (paper Tables 1 and 2), validation and derived contact quantities.

Table 1 prints totals for the starred quantities; the symbols here are the ones the equations use
(docs/readings.md#table-1-starred-quantities): ``2k_yc = 340 kN/m`` gives ``k_yc = 170 kN/m``,
``4k_yb = 10 MN/m`` gives ``k_yb = 2.5 MN/m`` and so on. ``c_yc = 15.205 kNs/m`` is printed without a factor.

Every parameter has a plausible range for a passenger vehicle (``RANGES``, each with its source; the table
is docs/vehicle-parameters.md). ``validate_overrides``, where overrides enter (scenarios, the API, the CLI,
``Vehicle.with_overrides``), refuses a value outside it naming the parameter, its unit and the range, then
checks the relations between parameters; ``Vehicle.check`` keeps only what makes the model meaningless,
so a library caller may still build a vehicle outside the ranges on purpose.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from raildyn_core.contact import hertz, kalker

G_ACC = 9.81  # m/s^2


@dataclass(frozen=True)
class Vehicle:
    """Parameters by the paper's symbols, SI units (m, kg, N, s, rad)."""

    # masses and inertias (Table 1)
    m_c: float = 34000.0
    m_b: float = 3200.0
    m_w: float = 1650.0
    J_xc: float = 57460.0
    J_zc: float = 2456500.0
    J_xb: float = 3200.0
    J_zb: float = 5000.0
    J_xw: float = 928.125
    J_zw: float = 928.125
    J_yw: float = 349.14
    # geometry (Table 1): half wheelbases, half lateral bases, heights
    a_c: float = 9.5
    a_b: float = 1.28
    b_c: float = 1.0
    b_b: float = 1.0
    h_c: float = 1.3
    h_b1: float = 0.25
    h_b2: float = 0.2
    # secondary suspension, per side of one bogie (Table 1 totals divided as printed)
    c_xc: float = 25.0e3  # 2c_xc = 50 kNs/m
    c_yc: float = 15.205e3  # printed without factor
    c_zc: float = 17.22e3  # 2c_zc = 34.44 kNs/m
    k_xc: float = 170.0e3  # 2k_xc = 340 kN/m
    k_yc: float = 170.0e3  # 2k_yc = 340 kN/m
    k_zc: float = 0.6e6  # 2k_zc = 1.2 MN/m
    k_phic: float = 10.0e3  # N m / rad
    # primary suspension, per axle box (4c_xb = 100 kNs/m ...)
    c_xb: float = 25.0e3
    c_yb: float = 8.9425e3
    c_zb: float = 13.0525e3
    k_xb: float = 35.0e6
    k_yb: float = 2.5e6
    k_zb: float = 1.1e6
    # rail and flange contact
    k_yr: float = 100.0e6
    sigma: float = 0.012  # track clearance, m
    mu: float = 0.36  # friction coefficient (printed "m = 0.36")
    # wheel-rail geometry (Table 2, S78 wheel on UIC 60 rail at 1/20)
    rho_w: float = 0.500  # wheel profile curvature radius (concave), m
    rho_r: float = 0.300  # rail profile curvature radius, m
    gamma_w: float = 0.0495  # contact angle in the median position, rad
    e_w: float = 0.754  # half distance between contact points, m
    r_w: float = 0.4598  # rolling radius, m
    gamma_e: float = 0.1237  # equivalent conicity (given by the paper; an input)
    # steel: E = 210 GPa and nu = 0.3 are the usual values for wheel and rail steel
    # (e.g. Johnson, Contact Mechanics, 1985, Table 3.1; EN 13674-1); G = E / (2 (1 + nu)).
    E: float = 210.0e9
    nu: float = 0.3
    g: float = G_ACC
    # static wheel load Q_w; 0 means (m_c + 2 m_b + 4 m_w) g / 8
    # (docs/readings.md#constants-and-their-sources)
    Q_w: float = 0.0
    # height of the carbody reference points below its centre of gravity (the tables fit points near
    # the floor, about 1.2 m below the centre of gravity: docs/readings.md#simulation-choices)
    h_ref: float = 1.2

    @property
    def G(self) -> float:
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def wheel_load(self) -> float:
        if self.Q_w > 0:
            return self.Q_w
        return (self.m_c + 2 * self.m_b + 4 * self.m_w) * self.g / 8.0

    def with_overrides(self, overrides: dict[str, float] | None) -> Vehicle:
        if not overrides:
            return self
        validate_overrides(overrides)
        v = replace(self, **{k: float(x) for k, x in overrides.items()})
        v.check()
        return v

    def check(self) -> None:
        """Raise ValueError naming the first parameter that makes the model meaningless."""
        for f in fields(self):
            val = getattr(self, f.name)
            if not np.isfinite(val):
                raise ValueError(f"vehicle.{f.name}: must be finite, got {val}")
        positive = [f.name for f in fields(self) if f.name not in ("Q_w", "k_phic", "h_b2", "h_ref", "nu")]
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"vehicle.{name}: must be positive, got {getattr(self, name)}")
        for name in ("Q_w", "k_phic", "h_b2", "h_ref"):
            if getattr(self, name) < 0:
                raise ValueError(f"vehicle.{name}: must not be negative, got {getattr(self, name)}")
        if not 0.0 <= self.nu < 0.5:
            raise ValueError(f"vehicle.nu: Poisson's ratio must be in [0, 0.5), got {self.nu}")
        if self.rho_w <= self.rho_r:
            raise ValueError(f"vehicle.rho_w: the concave wheel profile radius ({self.rho_w} m) must exceed "
                             f"the rail profile radius rho_r ({self.rho_r} m) for a Hertzian contact")
        if self.e_w <= self.r_w * self.gamma_w:
            raise ValueError("vehicle.e_w: e_w must exceed r_w * gamma_w (eq. 20)")
        if self.gamma_w >= 0.5:
            raise ValueError(f"vehicle.gamma_w: contact angle {self.gamma_w} rad is outside the small-angle model")
        if self.mu > 1.0:
            raise ValueError(f"vehicle.mu: friction coefficient {self.mu} above 1 is not a wheel-rail value")


PARAMETER_NAMES = tuple(f.name for f in fields(Vehicle))

UNITS = {
    **{k: "kg" for k in ("m_c", "m_b", "m_w")},
    **{k: "kg m^2" for k in ("J_xc", "J_zc", "J_xb", "J_zb", "J_xw", "J_zw", "J_yw")},
    **{k: "m" for k in ("a_c", "a_b", "b_c", "b_b", "h_c", "h_b1", "h_b2", "sigma", "rho_w", "rho_r",
                        "e_w", "r_w", "h_ref")},
    **{k: "N s/m" for k in ("c_xc", "c_yc", "c_zc", "c_xb", "c_yb", "c_zb")},
    **{k: "N/m" for k in ("k_xc", "k_yc", "k_zc", "k_xb", "k_yb", "k_zb", "k_yr")},
    "k_phic": "N m/rad", "mu": "-", "gamma_w": "rad", "gamma_e": "-", "E": "Pa", "nu": "-",
    "g": "m/s^2", "Q_w": "N",
}


@dataclass(frozen=True)
class Range:
    """Plausible values of one parameter for a passenger vehicle on standard-gauge track, SI units.

    ``zero`` marks a parameter whose 0 means "derived" (``Q_w``): 0 or a value in [lo, hi].
    ``source`` says where the bounds come from (docs/vehicle-parameters.md has the table).
    """

    lo: float
    hi: float
    source: str
    zero: bool = False

    def contains(self, x: float) -> bool:
        return (self.zero and x == 0.0) or self.lo <= x <= self.hi  # False for nan


# Sources, abbreviated in ``Range.source`` (full references in docs/vehicle-parameters.md):
#   paper    - the paper's vehicle, Tables 1-2 (inside every range)
#   MB       - the Manchester Benchmark passenger vehicle (Iwnicki, Vehicle System Dynamics 30, 1998)
#   Iwnicki  - Handbook of Railway Vehicle Dynamics (Iwnicki, ed., CRC 2006/2020), the chapters on
#              suspension components, wheel-rail contact and track
#   EN 15528 - line categories by axle load (largest 25 t) ; EN 13715 / EN 13674-1 - wheel and rail
#              profiles (S1002 / UIC 60 geometry) ; EN 13260 / EN 13979 - wheelsets and wheels
# A range is the span of the cited vehicles and components, rounded outward; it is what the model's
# assumptions (small angles, Hertz contact, a two-axle bogie under a coach) can stand for.
_PASSENGER = "paper; MB; Iwnicki"
RANGES: dict[str, Range] = {
    # masses: coaches 20-70 t (light EMU cars to loaded double-deck coaches), bogie frames 1-10 t
    # (trailer to motor bogies), wheelsets 0.8-3 t (trailer to powered, with axle boxes)
    "m_c": Range(20.0e3, 70.0e3, "passenger coach bodies 20-70 t; paper 34 t, MB 32 t"),
    "m_b": Range(1.0e3, 10.0e3, "bogie frames, trailer to motor bogie; paper 3.2 t, MB 2.6 t"),
    "m_w": Range(0.8e3, 3.0e3, "wheelsets with axle boxes, trailer to powered; paper 1.65 t, MB 1.8 t"),
    # inertias: mass x radius of gyration^2 over the masses' ranges (carbody roll 0.7-2 m, yaw: a body
    # 18-28 m long; bogie 0.6-1.4 m; wheelset roll/yaw 0.6-0.9 m, spin 0.25-0.45 m)
    "J_xc": Range(1.0e4, 3.0e5, "coach mass x roll gyration radius 0.7-2 m; paper 5.7e4, MB 5.7e4"),
    "J_zc": Range(5.0e5, 6.0e6, "coach mass x yaw gyration radius of an 18-28 m body; paper 2.5e6, MB 2.0e6"),
    "J_xb": Range(400.0, 2.0e4, "bogie frame roll; paper 3.2e3, MB 1.7e3"),
    "J_zb": Range(500.0, 3.0e4, "bogie frame yaw; paper 5.0e3, MB 3.1e3"),
    "J_xw": Range(300.0, 3.0e3, "wheelset roll; paper 928, MB 1120"),
    "J_zw": Range(300.0, 3.0e3, "wheelset yaw; paper 928, MB 1120"),
    "J_yw": Range(50.0, 600.0, "wheelset spin (with brake discs); paper 349, MB 112"),
    # geometry
    "a_c": Range(5.0, 12.0, "half bogie pitch, coaches 10-24 m between pivots; paper and MB 9.5 m"),
    "a_b": Range(0.9, 1.8, "half bogie wheelbase, 1.8-3.6 m wheelbases; paper and MB 1.28 m"),
    "b_c": Range(0.6, 1.4, "half lateral spacing of the secondary springs; paper 1.0 m"),
    "b_b": Range(0.6, 1.3, "half lateral spacing of the axle boxes (standard gauge); paper 1.0 m"),
    "h_c": Range(0.5, 2.5, "carbody centre of gravity above the secondary plane; paper 1.3 m"),
    "h_b1": Range(0.02, 0.6, "axle below the bogie centre of gravity; paper 0.25 m"),
    "h_b2": Range(0.0, 0.6, "secondary plane above the bogie centre of gravity; paper 0.2 m"),
    "h_ref": Range(0.0, 2.5, "reference points below the carbody centre of gravity (floor level at most "
                             "the body's height); paper reading 1.2 m"),
    # secondary suspension per side of a bogie; yaw dampers reach several hundred kN s/m
    "c_xc": Range(1.0e3, 1.0e6, "secondary longitudinal (yaw) damping per side; " + _PASSENGER),
    "c_yc": Range(1.0e3, 2.0e5, "secondary lateral damping per side; " + _PASSENGER),
    "c_zc": Range(1.0e3, 2.0e5, "secondary vertical damping per side; " + _PASSENGER),
    "k_xc": Range(2.0e4, 2.0e6, "secondary longitudinal stiffness per side (air springs, flexicoils); "
                                "paper 170 kN/m, MB 160 kN/m"),
    "k_yc": Range(2.0e4, 2.0e6, "secondary lateral stiffness per side; paper 170 kN/m, MB 160 kN/m"),
    "k_zc": Range(1.0e5, 3.0e6, "secondary vertical stiffness per side; paper 600 kN/m, MB 430 kN/m"),
    "k_phic": Range(0.0, 5.0e6, "anti-roll bar, none to a stiff bar of a few MN m/rad; paper 10 kN m/rad"),
    # primary suspension per axle box
    "c_xb": Range(1.0e3, 2.0e5, "primary longitudinal damping per axle box; " + _PASSENGER),
    "c_yb": Range(1.0e3, 2.0e5, "primary lateral damping per axle box; " + _PASSENGER),
    "c_zb": Range(1.0e3, 2.0e5, "primary vertical damping per axle box; " + _PASSENGER),
    "k_xb": Range(2.0e6, 1.5e8, "primary longitudinal stiffness per axle box, radial-steering to stiff "
                                "high-speed bogies; paper 35 MN/m, MB 31.4 MN/m"),
    "k_yb": Range(3.0e5, 5.0e7, "primary lateral stiffness per axle box; paper 2.5 MN/m, MB 3.9 MN/m"),
    "k_zb": Range(2.0e5, 5.0e6, "primary vertical stiffness per axle box; paper 1.1 MN/m, MB 1.2 MN/m"),
    # rail and flange contact
    "k_yr": Range(1.0e7, 1.0e9, "lateral rail (and fastening) stiffness at flange contact; paper 100 MN/m"),
    "sigma": Range(0.002, 0.02, "flangeway clearance, tight gauge to worn wheels and rails; paper 12 mm"),
    "mu": Range(0.05, 0.6, "wheel-rail friction, contaminated/wet to dry rail; paper 0.36"),
    # wheel-rail geometry (tread contact: the model linearises about it)
    "rho_w": Range(0.1, 3.0, "concave wheel profile radius at the contact, new to hollow-worn treads "
                             "(S1002, EN 13715); paper 0.5 m"),
    "rho_r": Range(0.05, 1.0, "rail head profile radius at the contact (UIC 60 crown 0.3 m, gauge corner "
                              "0.013-0.08 m; EN 13674-1); paper 0.3 m"),
    "gamma_w": Range(0.005, 0.3, "contact angle at the centred position, tread (1/40 to 1/20 cones) to "
                                 "the flange root; paper 0.0495 rad"),
    "e_w": Range(0.5, 0.9, "half distance of the contact points, metre to broad gauge; paper 0.754 m"),
    "r_w": Range(0.3, 0.65, "rolling radius, small trailer wheels to locomotive wheels (EN 13979); "
                            "paper 0.4598 m, MB 0.46 m"),
    "gamma_e": Range(0.01, 0.6, "equivalent conicity, nearly cylindrical to worn profiles; paper 0.1237"),
    # physical constants: tight ranges
    "E": Range(190.0e9, 220.0e9, "Young's modulus of wheel and rail steels (Johnson, Contact Mechanics, "
                                 "Table 3.1; EN 13674-1); paper 210 GPa"),
    "nu": Range(0.25, 0.35, "Poisson's ratio of steel; paper 0.3"),
    "g": Range(9.78, 9.84, "gravity at the earth's surface, equator to poles (WGS 84: 9.780-9.832 m/s^2)"),
    "Q_w": Range(20.0e3, 130.0e3, "static wheel load, axle loads 4-26 t (EN 15528 categories end at 25 t); "
                                  "0: from the masses", zero=True),
}


def range_error(name: str, value: float) -> str | None:
    """Why ``value`` is not a plausible ``name``, naming the parameter, its unit and the range; None if it is."""
    r = RANGES[name]
    if r.contains(value):
        return None
    unit = UNITS[name]
    u = "" if unit == "-" else f" {unit}"
    span = f"{'0 or ' if r.zero else ''}{r.lo:g} to {r.hi:g}{u}"
    hint = ""
    for factor, what in ((1e3, "kilo-units (t for kg, kN for N)"), (1e-3, "milli-units (mm for m)")):
        if r.contains(value * factor) and value != 0:
            hint = f"; SI units are expected: was it given in {what}?"
    return f"vehicle.{name} = {value:g}{u} is outside the plausible range {span} ({r.source}){hint}"


def validate_overrides(overrides: dict[str, float]) -> None:
    """Check names and values of parameter overrides; raise ValueError naming the field."""
    unknown = sorted(set(overrides) - set(PARAMETER_NAMES))
    if unknown:
        raise ValueError(f"unknown vehicle parameter(s) {unknown}; known: {', '.join(PARAMETER_NAMES)}")
    for name, x in overrides.items():  # one field at a time first: the message names it
        msg = range_error(name, float(x))
        if msg is not None:
            raise ValueError(msg)
    v = replace(DEFAULT_VEHICLE, **{k: float(v) for k, v in overrides.items()})
    v.check()
    if overrides:  # each value in range, yet together they may leave no wheel-rail contact to compute
        try:
            with np.errstate(all="ignore"):
                c = contact_constants(v)
        except (ValueError, ArithmeticError) as e:
            raise ValueError(f"vehicle: these parameters give no Hertz contact: {e}") from None
        bad = next((f.name for f in fields(c) if not np.isfinite(getattr(c, f.name)) or getattr(c, f.name) == 0
                    and f.name in ("Q_w", "a", "b", "f11", "f22")), None)
        if bad is not None:
            raise ValueError(f"vehicle: these parameters give a contact constant {bad} = {getattr(c, bad)}")
        with np.errstate(all="ignore"):
            derived = derived_dict(v, c)
        bad = next((k for k, x in derived.items() if isinstance(x, float) and not np.isfinite(x)), None)
        if bad is not None:  # e.g. gamma_e -> 0: an infinite kinematic wavelength
            raise ValueError(f"vehicle: these parameters give a derived {bad} = {derived[bad]}")


@dataclass(frozen=True)
class Contact:
    """Derived wheel-rail quantities at the static load (the linear model's constants)."""

    Q_w: float  # static wheel load, N
    a: float  # contact ellipse semi-axis, rolling direction, m
    b: float  # contact ellipse semi-axis, lateral, m
    C11: float
    C22: float
    C23: float
    f11: float  # G a b C11, N
    f22: float  # G a b C22, N
    f23: float  # G (ab)^1.5 C23, N m
    chi_x: float  # eq. (41), chi_x = f11 / Q_w
    chi_y: float
    chi_s: float  # f23 / (r_w Q_w)
    lam: float  # lambda of eq. (20)
    eps_r: float  # eq. (45)
    eps_w: float
    gamma_e_from_radii: float  # rho_w gamma_w / (rho_w - rho_r), compared with the given gamma_e
    hertz_A: float  # half relative curvature, rolling direction, 1/m
    hertz_B: float  # half relative curvature, lateral, 1/m


def contact_constants(v: Vehicle) -> Contact:
    Q = v.wheel_load
    A, B = curvatures(v)
    a, b = hertz.semi_axes(Q, A, B, v.E, v.nu)
    C11, C22, C23 = kalker.coefficients(a / b, v.nu)
    G = v.G
    f11 = G * a * b * C11
    f22 = G * a * b * C22
    f23 = G * (a * b) ** 1.5 * C23
    d = v.e_w - v.r_w * v.gamma_w
    return Contact(
        Q_w=Q, a=a, b=b, C11=C11, C22=C22, C23=C23, f11=f11, f22=f22, f23=f23,
        chi_x=f11 / Q, chi_y=f22 / Q, chi_s=f23 / (v.r_w * Q),
        lam=v.r_w * v.gamma_w / d,
        eps_r=v.e_w / (v.rho_w - v.rho_r) * (v.e_w + v.rho_w * v.gamma_w) / d,
        eps_w=v.e_w / (v.rho_w - v.rho_r) * (v.e_w + v.rho_r * v.gamma_w) / d,
        gamma_e_from_radii=v.rho_w * v.gamma_w / (v.rho_w - v.rho_r),
        hertz_A=A, hertz_B=B,
    )


def curvatures(v: Vehicle) -> tuple[float, float]:
    """Hertz half relative curvatures (A rolling direction, B lateral), 1/m.

    Rolling direction: the wheel's rolling radius against a straight rail. Lateral: a concave wheel
    profile (radius rho_w) on a convex rail head (rho_r < rho_w), the conformal case in which the
    equivalent conicity is rho_w gamma_w / (rho_w - rho_r).
    """
    return 0.5 / v.r_w, 0.5 * (1.0 / v.rho_r - 1.0 / v.rho_w)


def vehicle_report(overrides: dict[str, float] | None = None) -> dict:
    """Parameters with units and the derived quantities, JSON-ready."""
    v = DEFAULT_VEHICLE.with_overrides(overrides)
    c = contact_constants(v)
    return {
        "parameters": {k: {"value": val, "unit": UNITS[k]} for k, val in asdict(v).items()},
        "derived": derived_dict(v, c),
    }


def derived_dict(v: Vehicle, c: Contact) -> dict[str, float]:
    return {
        "G_pa": v.G, "Q_w_n": c.Q_w, "a_m": c.a, "b_m": c.b, "a_over_b": c.a / c.b,
        "C11": c.C11, "C22": c.C22, "C23": c.C23, "f11_n": c.f11, "f22_n": c.f22, "f23_nm": c.f23,
        "chi_x": c.chi_x, "chi_y": c.chi_y, "chi_s": c.chi_s, "lambda": c.lam,
        "eps_r": c.eps_r, "eps_w": c.eps_w, "gamma_e": v.gamma_e,
        "gamma_e_from_radii": c.gamma_e_from_radii,
        "kinematic_wavelength_m": 2 * np.pi * np.sqrt(v.r_w * v.e_w / v.gamma_e),
    }


DEFAULT_VEHICLE = Vehicle()
