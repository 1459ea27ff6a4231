"""Status codes of the compiled kernels, in one home.

The kernels return plain ints (numba compiles these module-level constants in); Python code reads them
through ``RunStatus``, whose members have the same values. ``errors.error_for`` turns a failing status
into the exception of its kind.
"""

from __future__ import annotations

from enum import IntEnum

OK = 0
#: a wheel's normal load reached zero in the load-transfer iteration (37)
WHEEL_LIFT = 1
#: the load-transfer iteration (32)-(37) did not converge
NO_CONVERGENCE = 2
#: a wheelset left the track by more than ``integrate.RUNAWAY_M``
DIVERGED = 10
#: a state became NaN or infinite
NON_FINITE = 11


class RunStatus(IntEnum):
    """scipy-style status of a run: 0 success, positive a failure of the kind named (the service's task
    life cycle is another enum, ``service.storage.TaskStatus``; its failure kinds derive from this one)."""

    OK = OK
    WHEEL_LIFT = WHEEL_LIFT
    NO_CONVERGENCE = NO_CONVERGENCE
    DIVERGED = DIVERGED
    NON_FINITE = NON_FINITE
    # raised in Python, never returned by a kernel
    UNSTABLE = 20  # the linear model has an unstable mode at this speed
    STEP_TOO_LARGE = 30  # a user step beyond the Runge-Kutta stability limit
    STEP_TOO_SMALL = 31  # a user step far below the automatic one
    FAILED = 99  # a failure not classified further (``SimulationError(message)``)
