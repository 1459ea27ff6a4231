"""Automatic fidelity, ``"models": ["auto"]``: the linear model where it is valid, the non-linear one
where it may not be.

The linear model is valid while the creepage stays below the creepage limit and no wheelset uses up
half the flange clearance sigma (``results.validity``, judged on the non-linear run). ``auto`` runs the
linear model, predicts that verdict from the linear run alone, and runs the non-linear model only
when the prediction says the linear result may be invalid:

    keep the linear result  iff  CREEPAGE_MARGIN * max creepage_lin < creepage_limit
                            and  DISPLACEMENT_MARGIN * max |y_w - zeta|_lin < sigma / 2

Each margin is the largest ratio non-linear / linear of its indicator found on a calibration sweep
(bench/auto_fidelity_sweep.py: 228 cases, 60-240 km/h, harmonic at 0.46, 0.78 and 1.21 Hz, isolated,
random and measured tracks, amplitudes 0.5 to 12 mm), over the runs without flange contact, rounded
up. Then on that sweep a kept linear result has a non-linear creepage below 1.30 / 1.35 of the limit
and a non-linear |y_w - zeta| below sigma / 2: the rule never keeps a linear result the non-linear run
calls invalid (the script checks it and prints the table). Outside the swept ranges (other vehicles,
speeds near the critical speed, wavelengths far from the carbody modes) the margins are an
extrapolation. The non-linear model's creepage exceeds the linear one's where Polach's law saturates and load
transfer lowers the creep stiffness of the unloaded wheel; its |y_w - zeta| exceeds the linear one's
for the same reason, which is why the margins are above 1.

When ``auto`` runs the non-linear model it runs both (the linear run is cheap and the comparison is
informative) and ``fidelity.used`` names the non-linear one. A speed above the linear critical speed
(the linear run is refused) goes straight to the non-linear model.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from .errors import SimulationError
from .scenario import Fidelity, ModelResult, Scenario

if TYPE_CHECKING:
    from .simulate import Simulation

#: Calibrated on bench/auto_fidelity_sweep.py (228 cases): the non-linear max creepage reached at most
#: 1.30 times the linear one in the runs without flange contact; 1.35 leaves room.
CREEPAGE_MARGIN = 1.35
#: Same sweep: the non-linear max |y_w - zeta| reached at most 1.185 times the linear one; 1.2.
DISPLACEMENT_MARGIN = 1.2


def predict(linear: ModelResult, creepage_limit: float, sigma_m: float) -> tuple[bool, str, dict[str, float]]:
    """(keep the linear result, reason, indicators) from the linear run's summary alone."""
    c = linear.creepage.max
    y = max(linear.max_lateral_displacement_mm)
    half_mm = 0.5 * sigma_m * 1e3
    ind = {"creepage": c, "creepage_limit": creepage_limit, "creepage_ratio": CREEPAGE_MARGIN * c / creepage_limit,
           "displacement_mm": y, "half_clearance_mm": half_mm,
           "displacement_ratio": DISPLACEMENT_MARGIN * y / half_mm}
    over = []
    if ind["creepage_ratio"] >= 1.0:
        over.append(f"its max creepage {c:.3g} times the margin {CREEPAGE_MARGIN:g} reaches the limit "
                    f"{creepage_limit:g}")
    if ind["displacement_ratio"] >= 1.0:
        over.append(f"its max |y_w - zeta| {y:.2f} mm times the margin {DISPLACEMENT_MARGIN:g} reaches half "
                    f"the clearance, {half_mm:.1f} mm")
    if over:
        return False, "the linear result may be invalid: " + "; ".join(over), ind
    return True, (f"the linear result is valid with margin: max creepage {c:.3g} "
                  f"(x {CREEPAGE_MARGIN:g} < {creepage_limit:g}), max |y_w - zeta| {y:.2f} mm "
                  f"(x {DISPLACEMENT_MARGIN:g} < {half_mm:.1f} mm)"), ind


def simulate_auto(scenario: Scenario, simulate: Callable[..., Simulation],
                  progress: Callable[[float], None] | None = None) -> Simulation:
    """``simulate`` for ``"models": ["auto"]``: see the module docstring. ``simulate`` is
    ``raildyn_core.simulate.simulate``, passed in so that this module does not import it back."""
    from .vehicle import DEFAULT_VEHICLE

    def part(lo: float, hi: float) -> Callable[[float], None] | None:
        return (lambda f: progress(lo + (hi - lo) * f)) if progress else None

    sigma = DEFAULT_VEHICLE.with_overrides(scenario.vehicle).sigma
    try:
        lin = simulate(scenario.model_copy(update={"models": ["linear"]}), part(0.0, 0.1))
    except SimulationError as e:
        if "unstable" not in str(e):
            raise
        sim = simulate(scenario.model_copy(update={"models": ["nonlinear"]}), part(0.1, 1.0))
        sim.result.fidelity = Fidelity(used="nonlinear", reason=f"the linear run was refused: {e}")
        return sim
    keep, reason, ind = predict(lin.result.models["linear"], scenario.creepage_limit, sigma)
    if keep:
        lin.result.fidelity = Fidelity(used="linear", reason=reason, predicted=ind)
        if progress:
            progress(1.0)
        return lin
    sim = simulate(scenario.model_copy(update={"models": ["linear", "nonlinear"]}), part(0.1, 1.0))
    sim.result.fidelity = Fidelity(used="nonlinear", reason=reason, predicted=ind)
    return sim
