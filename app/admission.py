"""Checks a scenario passes before it is queued, each known at submission and fatal later:

- the non-linear run's ``step_s`` within [MIN_STEP_FRACTION x, 1 x] the automatic step's range;
- its work, the integration steps of all its models (``raildyn_core.simulation.simulate.estimate_work``), within
  ``max_work_steps``: a run's cost is its steps, not its samples (5 km/h over 200 km is 900 M steps);
- the time-series samples it stores, duration x sample rate x models, within ``max_stored_samples``
  (400 s at 5000 Hz with both models stored 1.28 GB of blobs);
- the job time-out its estimate asks for within ``max_job_timeout_s``;
- a linear run below the linear critical speed, where the linear model has a steady state at all.

Each failure is a 422 naming the field, the value and the limit. ``check_planned`` does the same for the
sum over a request's runs (a batch's scenarios, a domain analysis's runs): steps and stored samples.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING

from raildyn_core.errors import InputError
from raildyn_core.schema.scenario import Scenario
from service.config import Settings
from service.problems import unprocessable

if TYPE_CHECKING:  # the core's simulation modules load numba: only when a check runs
    from raildyn_core.simulation.simulate import WorkEstimate

#: the scenario's default output rate, Hz: above it, the rate is what made a run store too much
DEFAULT_SAMPLE_RATE_HZ = Scenario.model_fields["sample_rate_hz"].default


@lru_cache(maxsize=64)
def critical_speed_kmh(vehicle: tuple[tuple[str, float], ...], geometry: str = "paper") -> float | None:
    """The linear critical speed of a vehicle on a contact geometry (``_geometry_key``'s form), km/h; None
    when the search finds none."""
    from raildyn_core.analysis import critical_speed
    from raildyn_core.schema.contact_geometry import ContactGeometry

    geom = geometry if geometry == "paper" else ContactGeometry.model_validate_json(geometry)
    try:
        v = critical_speed(dict(vehicle) or None, contact_geometry=geom).get("critical_speed_kmh")
    except (ValueError, ArithmeticError):
        return None
    return float(v) if v is not None else None


def stored_samples(work: WorkEstimate) -> int:
    """Time-series samples a run stores: its output samples for each model it may run."""
    return work.samples * len(work.steps)


def timeout_s(estimate_s: float, settings: Settings) -> int:
    """Job time-out of a run estimated to take ``estimate_s``: factor x estimate + margin, s."""
    return math.ceil(settings.job_timeout_factor * estimate_s + settings.job_timeout_margin_s)


def check_timeout(field: str, estimate_s: float, settings: Settings) -> int:
    """The job time-out of a run estimated to take ``estimate_s``; a 422 on ``field`` beyond the maximum."""
    t = timeout_s(estimate_s, settings)
    if t > settings.max_job_timeout_s:
        raise unprocessable(field, f"estimated wall time {estimate_s:.0f} s asks for a job time-out of {t} s, above "
                                   f"the maximum of {settings.max_job_timeout_s} s (RAILDYN_MAX_JOB_TIMEOUT_S): "
                                   "plan less work in one request", "job_timeout")
    return t


def check_planned(field: str, what: str, steps: int, samples: int, settings: Settings) -> None:
    """A 422 on ``field`` when a request's runs together plan more than ``max_planned_steps`` integration
    steps or store more than ``max_batch_stored_samples`` time-series samples."""
    if steps > settings.max_planned_steps:
        raise unprocessable(field, f"planned work {steps} integration steps ({what}) exceeds the limit of "
                                   f"{settings.max_planned_steps} steps per request (RAILDYN_MAX_PLANNED_STEPS): "
                                   "split the request or shorten its runs", "planned_work")
    limit = settings.max_batch_stored_samples
    if samples > limit:
        raise unprocessable(field, f"planned storage {samples} time-series samples ({what}) exceeds the limit of "
                                   f"{limit} samples per request (RAILDYN_MAX_BATCH_STORED_SAMPLES): split the "
                                   "request, shorten its runs or lower sample_rate_hz", "stored_samples")


def check_scenario(scenario: Scenario, settings: Settings) -> WorkEstimate:
    """Raise a 422 problem if the scenario cannot run within the service's limits; its work estimate."""
    from app.linear_setup import admission_work  # the core's estimate_work and linear_unstable, tabulated

    try:
        work, unstable = admission_work(scenario)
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
    stored = stored_samples(work)
    if stored > settings.max_stored_samples:
        field = "sample_rate_hz" if scenario.sample_rate_hz > DEFAULT_SAMPLE_RATE_HZ else "duration_s"
        raise unprocessable(field, f"stores {stored} time-series samples ({work.samples} samples x {len(work.steps)} "
                                   f"model(s): duration_s x sample_rate_hz + 1 each), above the limit of "
                                   f"{settings.max_stored_samples} samples per scenario (RAILDYN_MAX_STORED_SAMPLES): "
                                   "shorten the run, lower sample_rate_hz or run one model", "stored_samples")
    check_timeout("duration_s", work.wall_time_s(), settings)
    if unstable:
        from raildyn_core.simulation.simulate import _geometry_key

        # the refusal quotes the critical speed of the geometry it ran on, not the paper cone's
        vcr = critical_speed_kmh(tuple(sorted(scenario.vehicle.items())), _geometry_key(scenario))
        where = (f"above its critical speed of {vcr:.1f} km/h" if vcr is not None
                 else "with no stable speed found: this vehicle's linear model is unstable")
        raise unprocessable("models", f"the linear model is unstable at {scenario.speed_kmh:g} km/h, {where}: it "
                                      'has no steady state there; use "models": ["nonlinear"]', "above_critical_speed")
    return work
