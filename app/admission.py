"""Checks a scenario passes before it is queued, each known at submission and fatal later:

- the non-linear run's ``step_s`` within [MIN_STEP_FRACTION x, 1 x] the automatic step's range;
- its work, the integration steps of all its models (``raildyn_core.simulate.estimate_work``), within
  ``max_work_steps``: a run's cost is its steps, not its samples (5 km/h over 200 km is 900 M steps);
- a linear run below the linear critical speed, where the linear model has a steady state at all.

Each failure is a 422 naming the field, the value and the limit.
"""

from __future__ import annotations

from functools import lru_cache

from app.core.config import Settings
from app.problems import unprocessable
from raildyn_core.errors import InputError
from raildyn_core.scenario import Scenario


@lru_cache(maxsize=64)
def critical_speed_kmh(vehicle: tuple[tuple[str, float], ...]) -> float | None:
    """The linear critical speed of a vehicle, km/h; None when the search finds none."""
    from raildyn_core.analysis import critical_speed

    try:
        v = critical_speed(dict(vehicle) or None).get("critical_speed_kmh")
    except (ValueError, ArithmeticError):
        return None
    return float(v) if v is not None else None


def check_scenario(scenario: Scenario, settings: Settings) -> None:
    """Raise a 422 problem if the scenario cannot run within the service's limits."""
    from raildyn_core.simulate import estimate_work, linear_unstable

    try:
        work = estimate_work(scenario)
        unstable = "linear" in scenario.models and linear_unstable(scenario)
    except InputError as e:  # only the user's step can be refused before the run
        raise unprocessable("step_s", str(e)) from None
    except (ValueError, ArithmeticError) as e:  # each parameter in range, the vehicle as a whole is not
        raise unprocessable("vehicle", f"the vehicle has no meaningful linear model: {e}") from None
    if work.total_steps > settings.max_work_steps:
        field = "step_s" if scenario.step_s is not None else "duration_s"
        per_model = ", ".join(f"{m} {n}" for m, n in work.steps.items())
        raise unprocessable(field, f"work estimate {work.total_steps} integration steps ({per_model}) exceeds "
                                   f"the limit of {settings.max_work_steps} steps: shorten the run, lower "
                                   "sample_rate_hz or raise step_s", "work_budget")
    if unstable:
        vcr = critical_speed_kmh(tuple(sorted(scenario.vehicle.items())))
        where = (f"above its critical speed of {vcr:.1f} km/h" if vcr is not None
                 else "with no stable speed found: this vehicle's linear model is unstable")
        raise unprocessable("models", f"the linear model is unstable at {scenario.speed_kmh:g} km/h, {where}: it "
                                      'has no steady state there; use "models": ["nonlinear"]', "above_critical_speed")
