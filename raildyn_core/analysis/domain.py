"""Applicability domain of the linear model: the largest irregularity amplitude it may be used for.

The linear model (Kalker's linear creep law) is taken as applicable while, on the reference model
(the non-linear one by default), the creepage sqrt(nu_x^2 + nu_y^2) (eq. 55) stays below the limit
(default 0.0015) at every contact and no wheelset uses up its clearance (|y_w - zeta| <= sigma / 2).

The request is ``domain_schema.py``, the amplitude search ``domain_search.py``, the rows and their runs
``domain_rows.py``; this module runs them and estimates their wall time.

Harmonic and isolated tracks
----------------------------
For each speed and each frequency (or wavelength; or the isolated defect), the largest valid amplitude
is searched on the model named in ``model``:

1. Linear estimate. Creepage and displacement are proportional to the amplitude in the linear model,
   so a_lin = min(limit / c1, (sigma / 2) / y1) with c1 the maximum creepage per mm and y1 the maximum
   |y_w - zeta| per mm: exact (frequency response, ``frequency_response.py``) for a harmonic track,
   from a linear run at 1 mm for an isolated defect.
2. Bracketing and refinement on the model. ``h(a) = max(c(a) / limit, y(a) / (sigma / 2)) - 1`` is
   negative exactly where amplitude a is valid; a run that fails (``SimulationError``) counts as
   invalid with h = +inf. Starting from a_lin, each step estimates the root of h (proportional
   scaling from the largest valid amplitude, then false position inside the bracket, bisection after a
   failure or every third step) and runs the model just below and just above the estimate (half the
   tolerance either side), until the largest valid and the smallest invalid amplitude are within
   ``max(rel_tol * a, abs_tol_mm)`` (defaults 1 % and 0.001 mm). Amplitude 0 is valid (h = -1).
3. The search is capped at ``max_amplitude_mm`` (default 50 mm): if that amplitude is still valid the
   row says so (``limited_by = "max_amplitude"``) and gives the cap. A row stops after ``max_runs``
   runs with ``converged = false`` and the bracket found.

``limited_by`` names the criterion exceeded at the smallest invalid amplitude: ``"creepage"``,
``"flange"``, ``"failure"`` (the run failed), ``"max_amplitude"`` (cap reached) or ``"instability"``
(the speed is at or above the linear critical speed: the linear model has no steady state, every
amplitude counts as invalid and no run is made).

Harmonic runs start in the linear steady state (``simulate.initial_state``) and are judged on the last
half of the run (``duration_s``, default max(20 s, 10 periods)); the non-linear run's remaining start-up
transient is the difference between the two models' steady states, small where the linear model
applies, and decays with the least-damped carbody mode (0.05 damping at 0.46 Hz: e^-1.4 over 10 s).
Isolated defects are judged over the whole run (the scenario's default duration: the defect passes
every wheelset and 8 s of decay follow).

Context
-------
Every row also gives, at its limit amplitude, the carbody floor acceleration, the secondary lateral
stroke, what bounded it, and whether the limit reaches the UIC 518 QN1 / QN2 alignment limits at the
row's speed (``domain_context.py``; the limit amplitude runs once more to keep its states).

Contact geometry
----------------
With a profile ``contact_geometry`` (as on a scenario) every run, the linear estimate and the instability
check use its contact table: the linear model linearised at ``linearisation_amplitude_mm`` (default 3 mm,
``models.table_vehicle``), sigma / 2 the table's flange contact onset. Each row gives that amplitude
(``linearisation_amplitude_mm``) and the result the whole ``linearisation`` block. The linear model's
limit is then the limit of a model linearised at one amplitude: far from it, the table's conicity differs.

Random tracks
-------------
For each quality (QN1, QN2) and speed, the scenario is run once on both models and judged on the
non-linear one (``results.validity``): ``{"speed_kmh", "quality", "linear_model_valid",
"max_creepage", "flange_contact", "max_creepage_linear", ...}``. A failed non-linear run is invalid.
"""

from __future__ import annotations

import time
from typing import Any

from raildyn_core.analysis.domain_context import uic518_table
from raildyn_core.analysis.domain_rows import (
    Progress,
    harmonic_rows,
    isolated_rows,
    planned_runs,
    random_rows,
    request_vehicle,
)
from raildyn_core.analysis.domain_schema import (
    DomainRequest,
    HarmonicDomainTrack,
    IsolatedDomainTrack,
    RandomDomainTrack,
)
from raildyn_core.analysis.domain_search import largest_valid_amplitude
from raildyn_core.analysis.modes import linear_system, linearisation_of
from raildyn_core.simulation.simulate import WorkEstimate, estimate_work


def domain(request: dict | DomainRequest, progress: Progress | None = None) -> dict[str, Any]:
    """Applicability domain of the linear model (see the module docstring).

    Parameters
    ----------
    request : dict or DomainRequest
        ``{"speeds_kmh": [...], "track": {"type": "harmonic", "frequencies_hz" | "wavelengths_m": [...]}
        | {"type": "isolated", "length_m": 10} | {"type": "random", "qualities": [...], "seed": 0},
        "creepage_limit": 0.0015, "max_amplitude_mm": 50, ...}``; unknown fields are errors.
    progress : callable, optional
        Called with the fraction of rows done.

    Returns
    -------
    dict
        ``{"rows": [...], "request": {...normalised}, "creepage_limit", "half_clearance_mm",
        "wall_time_s", "method"}``, and on a profile ``contact_geometry`` ``"linearisation"`` (where the
        linear model was linearised, as ``modes``); rows as in the module docstring.
    """
    req = request if isinstance(request, DomainRequest) else DomainRequest.model_validate(request)
    t0 = time.perf_counter()
    if isinstance(req.track, HarmonicDomainTrack):
        rows = harmonic_rows(req, progress)
    elif isinstance(req.track, IsolatedDomainTrack):
        rows = isolated_rows(req, progress)
    else:
        rows = random_rows(req, progress)
    veh = request_vehicle(req)
    P, _, _ = linear_system(req.speeds_kmh[0], veh)
    lin = linearisation_of(veh)
    return {
        **({"linearisation": lin} if lin is not None else {}),
        "rows": rows,
        "request": req.model_dump(mode="json"),
        "creepage_limit": req.creepage_limit,
        "half_clearance_mm": float(0.5 * P.sigma * 1e3),
        "uic518": uic518_table(),
        "wall_time_s": time.perf_counter() - t0,
        "method": ("largest amplitude with max creepage < limit and |y_w - zeta| <= sigma/2 on the "
                   f"{req.model} model, bracketed from the linear estimate to max({req.rel_tol:g} a, "
                   f"{req.abs_tol_mm:g} mm); a failed run counts as invalid"
                   if not isinstance(req.track, RandomDomainTrack) else
                   "one run per quality and speed, judged on the non-linear model"),
    }


def planned_work(request: dict | DomainRequest, strict: bool = False) -> list[tuple[WorkEstimate, int]]:
    """``simulate``'s work estimate of each run the rows may make, with how often it runs
    (``domain_rows.planned_runs``). Raises ValueError or ArithmeticError for a vehicle with no meaningful
    linear model (its steps cannot be chosen); with ``strict``, pydantic's ValidationError for a run that
    is not a valid scenario (too short a ``duration_s``) instead of leaving it out."""
    req = request if isinstance(request, DomainRequest) else DomainRequest.model_validate(request)
    return [(estimate_work(sc), n) for sc, n in planned_runs(req, strict)]


def estimate_wall_time_s(request: dict | DomainRequest, work: list[tuple[WorkEstimate, int]] | None = None) -> float:
    """A generous estimate of ``domain``'s wall time (for job timeouts), s: the sum of ``simulate``'s
    step-based estimate over every run the rows may make (``work``: ``planned_work(request)`` if known).
    A vehicle with no meaningful linear model fails the analysis at once: 5 s, like a refused run."""
    req = request if isinstance(request, DomainRequest) else DomainRequest.model_validate(request)
    if work is None:
        try:
            work = planned_work(req)
        except (ValueError, ArithmeticError):
            return 5.0
    return sum(n * w.wall_time_s() for w, n in work)


__all__ = ["domain", "DomainRequest", "largest_valid_amplitude", "estimate_wall_time_s", "planned_work"]
