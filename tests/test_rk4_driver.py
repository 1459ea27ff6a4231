"""The chunked driver of the compiled RK4 loop (raildyn_core.simulation.rk4_driver)."""

from __future__ import annotations

import numpy as np
import pytest

from raildyn_core.errors import SimulationError
from raildyn_core.models.linear import state_space
from raildyn_core.models.params import N_STATE, pack, wheelset_index
from raildyn_core.simulation.integrate import choose_step
from raildyn_core.simulation.rk4_driver import rk4_chunks
from raildyn_core.vehicle import DEFAULT_VEHICLE

DT = 0.005


def _setup(speed_kmh: float, disturbance_m: float) -> tuple[np.ndarray, float, int, np.ndarray]:
    P = pack(DEFAULT_VEHICLE, speed_kmh / 3.6)
    h, n_sub = choose_step(state_space(P)[0], P, DT, None)
    x = np.zeros(N_STATE)
    x[[wheelset_index(j) for j in range(4)]] = disturbance_m  # every wheelset displaced laterally
    return P, h, n_sub, x


def test_the_run_does_not_depend_on_how_it_is_chunked():
    # each call restarts only the normal-load iteration's starting guess: the same run to the iteration's
    # tolerance TOL (relative load change), which the states feel at most at about TOL relative
    from raildyn_core.contact.normal_load import TOL

    runs = []
    for chunk in (None, 7, 100):
        P, h, n_sub, x = _setup(300.0, 5e-3)
        chunks = list(rk4_chunks(x, h, n_sub, 400, DT, P, chunk=chunk))
        assert [c.start for c in chunks] == list(range(0, 400, chunk or 400))
        runs.append((np.hstack([c.yrel for c in chunks]), np.hstack([c.state for c in chunks]), x.copy()))
    for yrel, state, x_end in runs[1:]:
        assert np.abs(yrel - runs[0][0]).max() < 0.1 * TOL * np.abs(runs[0][0]).max()  # 0.05 TOL measured
        # per state (positions, velocities, sliding speeds): 0.35 TOL at most measured, in the spin states
        scale = np.abs(runs[0][1]).max(axis=1) + 1e-12
        assert (np.abs(state - runs[0][1]).max(axis=1) <= TOL * scale).all()
        assert (np.abs(x_end - runs[0][2]) <= TOL * scale).all()  # the state is carried over in place
    assert np.abs(runs[0][0]).max() > 1e-3  # it moved: at 300 km/h the disturbance does not just vanish


def test_a_failed_chunk_is_the_last_and_says_when():
    P, h, n_sub, x = _setup(160.0, 0.5)  # half a metre off the track: outside the model at once
    chunks = list(rk4_chunks(x, h, n_sub, 4000, DT, P, chunk=100))
    assert len(chunks) == 1 and chunks[0].status != 0
    with pytest.raises(SimulationError, match=r"t = 0\.000 s") as e:
        chunks[0].raise_on_failure(DT)
    assert type(e.value) is not SimulationError and e.value.status == chunks[0].status  # its kind
    assert e.value.t_s == 0.0


def _bisected_step_limit(lam: np.ndarray) -> float:
    """The step limit by plain bisection on h, 60 halvings: the reference for the grid search."""
    from raildyn_core.simulation.integrate import rk4_amplification

    lo, hi = 0.0, 3.0 / np.abs(lam).max()
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.all(rk4_amplification(mid * lam[lam.real <= 0]) <= 1 + 1e-12):
            lo = mid
        else:
            hi = mid
    return lo


@pytest.mark.parametrize("speed_kmh", [30.0, 100.0, 160.0, 250.0])
def test_the_step_limit_is_the_edge_of_rk4s_stability_region(speed_kmh):
    """stable_step_limit agrees with a 60-halving bisection to 1e-10 relative, every eigenvalue (and the
    flange frequency) is inside RK4's stability region at it, and one is outside just beyond it."""
    from raildyn_core.simulation.integrate import rk4_amplification, stable_step_limit

    P = pack(DEFAULT_VEHICLE, speed_kmh / 3.6)
    flange = float(np.sqrt(P.k_yr / P.m_w))
    lam = np.concatenate([np.linalg.eigvals(state_space(P)[0]), [1j * flange]])
    h = stable_step_limit(lam[:-1], (flange,))
    assert h == pytest.approx(_bisected_step_limit(lam), rel=1e-10)
    z = lam[lam.real <= 0]
    assert np.all(rk4_amplification(h * z) <= 1 + 1e-12)
    assert np.any(rk4_amplification(h * (1 + 1e-8) * z) > 1 + 1e-12)


def test_the_step_from_known_eigenvalues_is_the_step_from_the_matrix():
    """A run passes its linear system's eigenvalues to choose_step instead of solving A's again."""
    from raildyn_core.simulation.linear_response import linear_system

    for speed_kmh in (60.0, 160.0, 280.0):
        P = pack(DEFAULT_VEHICLE, speed_kmh / 3.6)
        A = state_space(P)[0]
        eig = linear_system(P, DT).eigenvalues
        h, n_sub = choose_step(A, P, DT, None, eig)
        assert n_sub == choose_step(A, P, DT, None)[1]
        assert h == pytest.approx(choose_step(A, P, DT, None)[0], rel=1e-12)
