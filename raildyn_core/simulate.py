"""The contract's import path for running a scenario (``from raildyn_core.simulate import simulate``).

The code lives in ``raildyn_core.simulation.simulate`` (docs/architecture.md)."""

from raildyn_core.simulation.simulate import Simulation, estimate_work, simulate

__all__ = ["Simulation", "estimate_work", "simulate"]
