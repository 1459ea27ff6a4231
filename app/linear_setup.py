"""The linear set-up admission needs, per (vehicle, speed), without an eigenvalue problem per scenario.

Admission asks two things of the linear model at a scenario's speed: is it unstable there (the largest
real part of its eigenvalues, ``alpha``, above zero) and which Runge-Kutta step the non-linear run will
take (from the stability limit ``h_max`` of the eigenvalues and the flange frequency). Solving them costs
milliseconds a speed, so a batch of 1000 speeds took seconds to accept.

Here both are tabulated per vehicle (and contact geometry) on a grid of ``GRID_KMH``, each grid point
solved exactly once with the core's own functions, lazily where scenarios fall, and kept for every later
request of this process (on a contact table ``h_max`` includes the limit along the table, about 10 ms
a point more). A scenario's values are interpolated linearly between its two grid points, and
the interpolation is used only where it cannot change the answer: ``alpha`` farther than
``ALPHA_MARGIN`` from zero, and ``h_max`` where ``H_MARGIN`` either side gives the same substep count.
Everything else (a speed close to the critical speed, a step count on a boundary, a user ``step_s``,
a vehicle whose set-up fails at a grid point) is solved exactly at its speed, cached by (vehicle,
geometry, speed): the refusals are the core's.

The margins are several times the interpolation error measured on the default vehicle (largest over
1-400 km/h at the 1 km/h grid, against the exact value half-way: 0.011 1/s for ``alpha``, 0.14 % for
``h_max``, both where the fastest or least damped mode changes); with no margin at all, 1200 random
scenarios (400 speeds, 50-200 Hz) still matched the exact path, and with them 2 % take it.
``tests/service/test_linear_setup.py`` checks the table against the exact solution at speeds drawn
across the range and around the critical speed. A batch spread over a new range of speeds pays one grid
point per km/h of it once (about 3 ms each); a vehicle's table has at most 396 points.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from functools import lru_cache

import numpy as np

from raildyn_core.errors import InputError
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation import linear_response
from raildyn_core.simulation.integrate import SAFETY, choose_step, step_limit
from raildyn_core.simulation.simulate import WorkEstimate, _geometry_key, _linear_system, nonlinear_table

GRID_KMH = 1.0
ALPHA_MARGIN = 0.05  # 1/s: 4.5 x the largest interpolation error of alpha measured at this grid
H_MARGIN = 0.005  # relative: 3.5 x the largest of h_max
MAX_VEHICLES = 64

VehicleKey = tuple[tuple[tuple[str, float], ...], str]


@lru_cache(maxsize=4096)
def exact(vehicle: tuple[tuple[str, float], ...], geometry: str, speed_kmh: float) -> tuple[float, float]:
    """(alpha, h_max) solved at the speed, as ``linear_unstable`` and ``choose_step`` solve them (on a
    contact table h_max is also the limit along the table, ``integrate.table_step_limit``)."""
    A, P = _linear_system(speed_kmh, vehicle, geometry)
    lam = np.linalg.eigvals(A)
    return float(lam.real.max()), float(step_limit(A, P, lam, nonlinear_table(vehicle, geometry)))


class _Table:
    """Grid points of one vehicle: index k -> (alpha, h_max) at k x GRID_KMH, or None where it failed."""

    def __init__(self) -> None:
        self.points: dict[int, tuple[float, float] | None] = {}

    def at(self, key: VehicleKey, k: int) -> tuple[float, float] | None:
        if k not in self.points:
            try:
                self.points[k] = exact(key[0], key[1], k * GRID_KMH)
            except (InputError, ValueError, ArithmeticError):  # the exact path at the scenario's own speed says why
                self.points[k] = None
        return self.points[k]


_tables: OrderedDict[VehicleKey, _Table] = OrderedDict()
_lock = threading.Lock()  # the API runs admissions in its thread pool


def _table(key: VehicleKey) -> _Table:
    with _lock:
        t = _tables.pop(key, None) or _Table()
        _tables[key] = t
        while len(_tables) > MAX_VEHICLES:
            _tables.popitem(last=False)
        return t


def _n_sub(dt_out: float, h_max: float) -> int:
    return max(1, math.ceil(dt_out / (SAFETY * h_max) - 1e-9))  # choose_step's automatic step


def _interpolated(key: VehicleKey, speed_kmh: float) -> tuple[float, float] | None:
    x = speed_kmh / GRID_KMH
    k = math.floor(x)
    table = _table(key)
    lo, hi = table.at(key, k), table.at(key, k + 1)
    if lo is None or hi is None:
        return None
    w = x - k
    return (1 - w) * lo[0] + w * hi[0], (1 - w) * lo[1] + w * hi[1]


def unstable_and_substeps(scenario: Scenario, dt_out: float) -> tuple[bool, int]:
    """(linear model unstable at the speed, substeps per output sample of the automatic RK4 step)."""
    key: VehicleKey = (tuple(sorted(scenario.vehicle.items())), _geometry_key(scenario))
    approx = _interpolated(key, scenario.speed_kmh)
    if approx is not None:
        alpha, h = approx
        n_lo, n_hi = _n_sub(dt_out, h * (1 + H_MARGIN)), _n_sub(dt_out, h * (1 - H_MARGIN))
        if abs(alpha) > ALPHA_MARGIN and n_lo == n_hi:
            return alpha > 0, n_lo
    alpha, h = exact(key[0], key[1], scenario.speed_kmh)
    return alpha > 0, _n_sub(dt_out, h)


def admission_work(scenario: Scenario) -> tuple[WorkEstimate, bool]:
    """``estimate_work(scenario)`` and ``"linear" in models and linear_unstable(scenario)``, the same values,
    from the table. Raises what they raise (a refused ``step_s``, a vehicle without a linear model)."""
    dt_out = 1.0 / scenario.sample_rate_hz
    n_out = int(math.floor(scenario.resolved_duration_s() / dt_out + 1e-9)) + 1
    models = ("linear", "nonlinear") if scenario.models == ["auto"] else tuple(scenario.models)
    unstable, n_sub = unstable_and_substeps(scenario, dt_out)
    steps: dict[str, int] = {}
    for name in models:
        if name == "nonlinear":
            if scenario.step_s is not None:  # the user's step is checked against the exact limit
                vehicle, geometry = tuple(sorted(scenario.vehicle.items())), _geometry_key(scenario)
                A, P = _linear_system(scenario.speed_kmh, vehicle, geometry)
                T = nonlinear_table(vehicle, geometry)
                steps[name] = n_out * choose_step(A, P, dt_out, scenario.step_s, T=T)[1]
            else:
                steps[name] = n_out * n_sub
        else:
            steps[name] = n_out * linear_response.linear_step(dt_out)[1]
    return WorkEstimate(samples=n_out, steps=steps), "linear" in scenario.models and unstable
