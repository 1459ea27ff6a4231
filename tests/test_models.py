"""The two vehicle models: structure of the linear system, and the non-linear model's Jacobian."""

import numpy as np
import pytest

from raildyn_core.models import linear, nonlinear
from raildyn_core.models.params import N_Q, N_STATE, bogie_of_wheelset, mass_diagonal, pack, wheelset_index
from raildyn_core.models.suspension import suspension_forces
from raildyn_core.vehicle import DEFAULT_VEHICLE


def _jacobian(P, eps=1e-7):
    minv = 1.0 / mass_diagonal(P)
    z = np.zeros(4)
    base, _, st = nonlinear.rhs_numpy(np.zeros(N_STATE), z, z, z, P, minv)
    assert st == 0
    cols = []
    for k in range(N_STATE):
        x = np.zeros(N_STATE)
        x[k] = eps
        xp, _, _ = nonlinear.rhs_numpy(x, z, z, z, P, minv)
        x[k] = -eps
        xm, _, _ = nonlinear.rhs_numpy(x, z, z, z, P, minv)
        cols.append((xp - xm) / (2 * eps))
    return base, np.column_stack(cols)


@pytest.mark.parametrize("speed_kmh", [100, 200])
@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_nonlinear_jacobian_at_rest_matches_state_space(speed_kmh):
    """With a friction coefficient so large that Polach's law stays in its linear range, the
    non-linear model linearised at rest on ideal track must be the state-space model, up to the
    terms the paper's linearisation drops (listed in models/linear.py), each below 1 % of
    the row they sit in."""
    P = pack(DEFAULT_VEHICLE, speed_kmh / 3.6)._replace(mu=1e6)
    A, _ = linear.state_space(P)
    base, J = _jacobian(P)
    assert np.max(np.abs(base)) < 1e-9  # rest on ideal track is an equilibrium
    rows = np.abs(A).max(axis=1, keepdims=True) + 1e-30
    rel = np.abs(J - A) / rows
    assert rel.max() < 0.01, f"worst relative entry {rel.max():.3g} at {np.unravel_index(rel.argmax(), rel.shape)}"
    # carbody and bogie rows contain no contact terms: identical
    assert np.allclose(J[N_Q:N_Q + 9], A[N_Q:N_Q + 9], rtol=1e-6, atol=1e-6 * rows[N_Q:N_Q + 9])


def test_polach_at_default_friction_softens_the_creep_slopes_a_little():
    """At the default mu the static spin creepage a gamma_w / r_w already uses part of Polach's
    curve, so the creep damping of the wheelset lateral rate is a few percent below Kalker's."""
    P = pack(DEFAULT_VEHICLE, 200 / 3.6)
    A, _ = linear.state_space(P)
    _, J = _jacobian(P)
    w = wheelset_index(0)
    ratio = J[N_Q + w, N_Q + w] / A[N_Q + w, N_Q + w]
    assert 0.85 < ratio < 1.0


def test_carbody_modes_near_the_paper_frequencies():
    """Section 5 a): the carbody natural frequencies are 0.46, 0.78 and 1.21 Hz."""
    for speed in (100, 200):
        A, _ = linear.state_space(pack(DEFAULT_VEHICLE, speed / 3.6))
        ev = np.linalg.eigvals(A)
        f = np.sort(ev[ev.imag > 0].imag / (2 * np.pi))
        for target in (0.46, 0.78, 1.21):
            assert np.min(np.abs(f - target)) < 0.02


def test_linear_spin_equation_is_decoupled_and_stable():
    """(54): after linearisation the wheelset spin speed omega_w is independent."""
    P = pack(DEFAULT_VEHICLE, 150 / 3.6)
    A, B = linear.state_space(P)
    spin = slice(2 * N_Q, N_STATE)
    assert np.all(A[spin, :2 * N_Q] == 0) and np.all(B[spin] == 0)
    assert np.all(np.diag(A[spin, spin]) < 0)


@pytest.mark.parametrize("d_mm,dy,al", [(0.5, 0.01, 1e-4), (3.0, 0.05, 2e-3), (6.5, 0.1, 4e-3)],
                         ids=["small", "saturating", "flange"])
def test_normal_loads_end_at_a_fixed_point_of_32_37(d_mm, dy, al):
    """The iteration stops once the loads change by < TOL Q_w; restarted from its own result it must stop
    at once (one iteration) and move the loads by far less than that: they solve (32)-(37). The lateral
    force then moves by less than TOL relative: the forces of the first call were computed at loads within
    TOL Q_w of the final ones, and a creep force grows as N^(2/3)."""
    from raildyn_core.contact.normal_load import (
        AUX_ITERATIONS,
        AUX_LATERAL,
        AUX_N_1,
        AUX_N_2,
        N_AUX,
        OK,
        TOL,
        wheelset_forces,
    )

    P = pack(DEFAULT_VEHICLE, 200 / 3.6)
    args = (d_mm * 1e-3, dy, al, 0.02, 0.1, 0.0, 0.0, 1e-3, 0.0, -2e3, P)
    first = np.zeros(N_AUX)
    assert wheelset_forces(*args, first) == OK
    again = first.copy()
    assert wheelset_forces(*args, again) == OK
    assert again[AUX_ITERATIONS] == 1
    assert abs(again[AUX_N_1] - first[AUX_N_1]) + abs(again[AUX_N_2] - first[AUX_N_2]) < TOL * P.Q_w
    assert abs(again[AUX_LATERAL] - first[AUX_LATERAL]) < TOL * abs(first[AUX_LATERAL]) + 1e-6


@pytest.mark.parametrize("speed_kmh", [60, 160, 280])
def test_vectorised_state_space_equals_the_column_by_column_reading(speed_kmh):
    """The old route: x' of each unit state and input through the compiled suspension kernel and the
    wheelset contact forces, one column at a time."""
    P = pack(DEFAULT_VEHICLE, speed_kmh / 3.6)
    minv = 1.0 / mass_diagonal(P)

    def rates(x, u):
        q, qd = np.ascontiguousarray(x[:N_Q]), np.ascontiguousarray(x[N_Q:2 * N_Q])
        f = suspension_forces(q, qd, P)
        xdot = np.zeros(N_STATE)
        for j in range(4):
            w, k = wheelset_index(j), bogie_of_wheelset(j)
            lat, yaw, spin = linear.wheelset_linear_forces(q[w] - u[j], qd[w], q[w + 1], qd[w + 1], x[2 * N_Q + j],
                                                           u[4 + j], q[k + 1], qd[k + 1], P)
            f[w] += lat
            f[w + 1] += yaw
            xdot[2 * N_Q + j] = spin / P.J_yw
        xdot[:N_Q] = qd
        xdot[N_Q:2 * N_Q] = f * minv
        return xdot

    A_old = np.column_stack([rates(e, np.zeros(linear.N_INPUT)) for e in np.eye(N_STATE)])
    B_old = np.column_stack([rates(np.zeros(N_STATE), e) for e in np.eye(linear.N_INPUT)])
    A, B = linear.state_space(P)
    assert A.shape == (N_STATE, N_STATE) and B.shape == (N_STATE, linear.N_INPUT)
    assert np.abs(A - A_old).max() <= 1e-12 * np.abs(A_old).max()
    assert np.abs(B - B_old).max() <= 1e-12 * np.abs(B_old).max()
    # the same from the float array an old cache key rebuilds
    assert np.array_equal(linear.state_space(np.array(P))[0], A)


def test_the_kernels_cube_root_is_numpys_to_rounding():
    """The normal-load iteration's cube root (Halley steps near 1, np.cbrt beyond) within 8 ulp of np.cbrt
    across the load ratios a run meets and beyond, in a kernel compiled with the contact kernels' flags."""
    from numba import njit

    from raildyn_core.contact.normal_load import cbrt_near_one
    from raildyn_core.contact.polach import FAST

    @njit(fastmath=FAST)
    def roots(r):
        out = np.empty_like(r)
        for i in range(r.size):
            out[i] = cbrt_near_one(r[i])
        return out

    rng = np.random.default_rng(3)
    r = np.concatenate([rng.uniform(0.74, 1.26, 200_000), np.linspace(0.75, 1.25, 10_001), [1.0],
                        10.0 ** rng.uniform(-6, 1, 10_000)])
    ref = np.cbrt(r)
    assert roots(np.array([1.0]))[0] == 1.0  # at rest exactly: the two wheels' forces cancel exactly
    assert np.all(np.abs(roots(r) - ref) <= 8 * np.spacing(ref))  # 5 measured, near 0.8
