"""One error type per failure kind, each with a scipy-style status, its message and the time of failure."""

from __future__ import annotations

import numpy as np
import pytest

from raildyn_core.errors import (
    DivergenceError,
    InputError,
    NonFiniteError,
    SimulationError,
    StepTooLargeError,
    WheelLiftError,
    error_for,
)
from raildyn_core.models.linear import state_space
from raildyn_core.models.params import N_STATE, mass_diagonal, pack, wheelset_index
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.integrate import choose_step, failure, rk4_run
from raildyn_core.simulation.simulate import simulate
from raildyn_core.status import Status
from raildyn_core.vehicle import DEFAULT_VEHICLE


def test_a_hunting_run_without_flange_diverges_and_raises_divergence_at_its_time():
    # at 300 km/h, above the critical speed, and with no flange to stop it, the hunting of a wheelset
    # started 3 mm off the centre line grows until it leaves the track
    P = pack(DEFAULT_VEHICLE, 300 / 3.6)._replace(k_yr=0.0)
    dt, n = 0.01, 1000
    h, n_sub = choose_step(state_space(P)[0], P, dt, None)
    Z = np.zeros((4, 2 * n * n_sub + 1))
    x = np.zeros(N_STATE)
    x[wheelset_index(0)] = 0.003
    state = np.zeros((N_STATE, n))
    outs = [np.empty((3, n)), np.empty((8, n)), np.empty((4, n)), np.empty((4, n)), state, np.empty((8, n)),
            np.empty((8, n)), np.empty((8, n))]
    st, k = rk4_run(x, h, n_sub, n, Z, Z, Z, P, 1.0 / mass_diagonal(P), *outs)
    err = failure(st, k * dt)
    assert isinstance(err, DivergenceError) and not isinstance(err, ValueError)
    assert err.status == Status.DIVERGED and err.t_s == pytest.approx(k * dt)
    assert 0.1 < err.t_s < 10.0 and f"t = {err.t_s:.3f} s" in str(err)
    # the failing sample is where the hunting had grown far beyond its start, not an early refusal
    y = np.abs(state[[wheelset_index(j) for j in range(4)], k])
    assert y.max() > 0.01


def test_the_kernel_statuses_map_to_their_kinds():
    assert type(failure(Status.WHEEL_LIFT, 1.0)) is WheelLiftError
    assert type(failure(Status.NON_FINITE, 1.0)) is NonFiniteError
    unknown = error_for(12345, "odd", 2.0)
    assert type(unknown) is SimulationError and unknown.status == Status.FAILED and unknown.t_s == 2.0


def test_a_step_beyond_the_stability_limit_is_an_input_error_through_simulate():
    sc = Scenario.model_validate({"speed_kmh": 160, "track": {"type": "harmonic", "amplitude_mm": 1,
                                                              "wavelength_m": 20}, "models": ["nonlinear"],
                                  "duration_s": 1.0, "step_s": 0.009})
    with pytest.raises(StepTooLargeError) as info:
        simulate(sc)
    assert isinstance(info.value, InputError) and isinstance(info.value, ValueError)
    assert info.value.status == Status.STEP_TOO_LARGE and "stability limit" in info.value.message


def test_the_old_construction_still_works_and_is_no_value_error():
    e = SimulationError("linear model produced a non-finite state")
    assert str(e) == e.message and e.status == Status.FAILED and e.t_s is None
    assert not isinstance(e, ValueError)
