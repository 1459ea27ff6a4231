"""Exceptions of the core, one type per failure kind. Messages say what failed and why, in words an
engineer can act on.

Every error carries a scipy-style ``status`` (a ``Status`` member), its ``message`` and, for a failure
during a time integration, the time ``t_s`` at which it happened. ``InputError`` kinds are requests the
model cannot serve as asked (a step out of range, a speed above the critical speed): they are also
``ValueError`` so that input checks catch them. The other kinds are numerical failures of a run whose
inputs were valid (divergence, a non-finite state, wheel lift).
"""

from __future__ import annotations

from raildyn_core.status import Status


class SimulationError(Exception):
    """A run that cannot give trustworthy numbers. ``SimulationError(message)`` is the unclassified kind."""

    default_status = Status.FAILED

    def __init__(self, message: str, *, status: int | None = None, t_s: float | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.status = Status(status if status is not None else self.default_status)
        self.t_s = t_s


class InputError(SimulationError, ValueError):
    """The request asks for something the model cannot do (the caller can change it)."""


class StepTooLargeError(InputError):
    default_status = Status.STEP_TOO_LARGE


class StepTooSmallError(InputError):
    default_status = Status.STEP_TOO_SMALL


class UnstableModelError(InputError):
    """The linear model has an unstable mode at the requested speed (above its critical speed)."""

    default_status = Status.UNSTABLE


class WheelLiftError(SimulationError):
    default_status = Status.WHEEL_LIFT


class NoConvergenceError(SimulationError):
    default_status = Status.NO_CONVERGENCE


class DivergenceError(SimulationError):
    """A wheelset ran away from the track centre line."""

    default_status = Status.DIVERGED


class NonFiniteError(SimulationError):
    default_status = Status.NON_FINITE


_BY_STATUS: dict[Status, type[SimulationError]] = {
    cls.default_status: cls
    for cls in (StepTooLargeError, StepTooSmallError, UnstableModelError, WheelLiftError, NoConvergenceError,
                DivergenceError, NonFiniteError)
}


def error_for(status: int, message: str, t_s: float | None = None) -> SimulationError:
    """The exception of the kind a failing status names (``SimulationError`` for an unknown one)."""
    try:
        cls = _BY_STATUS[Status(status)]
    except (ValueError, KeyError):
        return SimulationError(message, t_s=t_s)
    return cls(message, t_s=t_s)
