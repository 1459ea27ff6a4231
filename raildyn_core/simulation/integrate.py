"""Time integration: fixed-step classical Runge-Kutta (the paper's method) for the non-linear model,
exact discretisation (matrix exponential, first-order hold on the inputs) for the linear model.

The step is chosen from the fastest eigenvalue of the linear model at the speed: the largest step
for which |R(h lambda)| <= 1 holds for every eigenvalue and the flange contact frequency, where R is
RK4's stability function, times ``SAFETY``; on a contact table also of the model's Jacobian along the
table (``table_step_limit``). A user step beyond that limit is refused.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit
from scipy.linalg import expm

from raildyn_core.contact.normal_load import (
    AUX_CREEP_1,
    AUX_CREEP_2,
    AUX_FLANGE,
    AUX_N_1,
    AUX_N_2,
    AUX_Q_1,
    AUX_Q_2,
    AUX_Y_1,
    AUX_Y_2,
    N_AUX,
)
from raildyn_core.errors import SimulationError, StepTooLargeError, StepTooSmallError, error_for
from raildyn_core.models.nonlinear import rhs, wheelset_jacobian_blocks
from raildyn_core.models.params import N_Q, N_STATE, SIGMA, Params, as_params, mass_diagonal, wheelset_index
from raildyn_core.status import DIVERGED, NO_CONVERGENCE, NON_FINITE, OK, WHEEL_LIFT

#: A user step below this fraction of the automatic one is refused: it buys no accuracy the RK4 error
#: (h^4) would show, and at 1e-6 s it turned a 60 s run into minutes and gigabytes.
MIN_STEP_FRACTION = 0.01
SAFETY = 0.6  # fraction of the RK4 stability limit: margin for creep slopes raised by load transfer
RUNAWAY_M = 0.05  # |y_w - zeta| beyond 50 mm (four times the half clearance): the run has diverged


def rk4_amplification(z: np.ndarray) -> np.ndarray:
    """|R(z)|, R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 (in Horner's form: complex powers are slow)."""
    return np.abs(1 + z * (1 + z * (0.5 + z * (1 / 6 + z / 24))))


#: points per round and rounds of stable_step_limit's bracket search: 64^6 narrows it to 1e-11
_STEP_GRID = 64
_STEP_ROUNDS = 6


def _judged(eigenvalues: np.ndarray, extra_freqs: tuple[float, ...]) -> np.ndarray:
    """The eigenvalues and +-i omega of extra_freqs, without zeros: what the step limit is judged on."""
    lam = np.concatenate([eigenvalues, 1j * np.asarray(extra_freqs, dtype=float)])
    return lam[np.abs(lam) > 0]


def stable_at(h: float, eigenvalues: np.ndarray, extra_freqs: tuple[float, ...] = ()) -> bool:
    """|R_RK4(h lambda)| <= 1 for all eigenvalues with Re <= 0 (and +-i omega for extra_freqs): h is within
    ``stable_step_limit``, tested at h alone."""
    lam = _judged(eigenvalues, extra_freqs)
    return bool(np.all(rk4_amplification(h * lam[lam.real <= 0]) <= 1 + 1e-12))


def stable_step_limit(eigenvalues: np.ndarray, extra_freqs: tuple[float, ...] = ()) -> float:
    """Largest h with |R_RK4(h lambda)| <= 1 for all eigenvalues (and +-i omega for extra_freqs).

    The bracket [stable, unstable] shrinks by ``_STEP_GRID`` per round: every grid point of it is tried
    for all eigenvalues at once, and the first unstable point and the one before it are the next
    bracket. Six rounds give the limit to 1e-11 relative, a quarter of the time of bisection
    (docs/performance.md#measured-reasons-in-the-code): a forked work horse runs it for every job, since
    its cache dies with it."""
    lam = _judged(eigenvalues, extra_freqs)
    lo, hi = 0.0, 3.0 / np.abs(lam).max()
    z = lam[lam.real <= 0]  # unstable modes of the system itself are not the integrator's business
    fractions = np.arange(1, _STEP_GRID + 1) / _STEP_GRID
    for _ in range(_STEP_ROUNDS):
        h = lo + (hi - lo) * fractions  # the last point is hi itself
        stable = np.all(rk4_amplification(np.outer(h, z)) <= 1 + 1e-12, axis=1)
        k = int(np.argmin(stable))  # the first unstable point
        if stable[k]:
            return hi  # nothing unstable up to the bracket's end
        lo, hi = (h[k - 1] if k > 0 else lo), h[k]
    return lo


# ------------------------------------------------------------------ the limit along a contact table
# The linear model's limit is the non-linear model's Jacobian at the centre. On the cone the geometry is
# the same at every displacement; on a table it changes along it: where the contact point jumps (S1002 /
# 60E1: 0.2 mm off the centre, tread to flange root) and before the flange, radius, angle and lever change
# within one cell, and a wheelset's spin, yaw and lateral creep damping couples through them faster than
# at the centre. So on a table the limit is also that of the Jacobian in steady rolling at every cell
# between the flange onsets (docs/contact-geometry.md, "Speed"): the linear limit divided by
# max(1, linear / along the table), 1.12-1.23 on S1002 / 60E1 at 60-280 km/h; 1 on the cone by
# construction (no table). SAFETY stays the margin for the creep slopes in motion, as on the cone.

def table_eigenvalues(P: Params, T: np.ndarray) -> np.ndarray:
    """Eigenvalues of the wheelset's Jacobian block at every cell of the table T between the flange onsets
    that can set RK4's limit (the larger ones), 1/s: 10 right-hand sides and a 5 x 5 problem a cell."""
    blocks = wheelset_jacobian_blocks(P, T, 1.0 / mass_diagonal(P))  # the fast mode is a wheelset's own
    lam = np.linalg.eigvals(blocks).ravel() if blocks.shape[0] else np.zeros(0, dtype=complex)
    lam = lam[np.isfinite(lam)]
    # a step stable for the largest |lambda| has |h lambda| <= 1.4 for those below half of it, inside RK4's
    # region (which holds the left half-disk of radius 2.5): only the rest can set the limit
    return lam[np.abs(lam) >= 0.5 * np.abs(lam).max()] if lam.size else lam


@lru_cache(maxsize=256)
def _table_limit(P: Params, T_bytes: bytes, shape: tuple[int, int], flange_rad_s: float) -> float:
    return stable_step_limit(table_eigenvalues(P, np.frombuffer(T_bytes).reshape(shape)), (flange_rad_s,))


def table_step_limit(P: Params, T: np.ndarray, flange_rad_s: float) -> float:
    """RK4's limit for the Jacobians along the table, s; cached by the parameters and the table's content
    (a sweep repeats both; 15-40 ms CPU a speed otherwise, measured at load 10 on 2 cores)."""
    T = np.ascontiguousarray(T, dtype=np.float64)
    return _table_limit(P, T.tobytes(), T.shape, flange_rad_s)


@lru_cache(maxsize=256)
def _step_limit(A_bytes: bytes, flange_rad_s: float) -> float:
    # cached: a sweep repeats a vehicle and speed, and the eigenvalues and the step search are its set-up
    A = np.frombuffer(A_bytes).reshape(N_STATE, N_STATE)
    return stable_step_limit(np.linalg.eigvals(A), (flange_rad_s,))


@lru_cache(maxsize=256)
def _step_limit_of(eigenvalue_bytes: bytes, flange_rad_s: float) -> float:
    return stable_step_limit(np.frombuffer(eigenvalue_bytes, dtype=complex), (flange_rad_s,))


def step_limit(A: np.ndarray, P: Params | np.ndarray, eigenvalues: np.ndarray | None = None,
               T: np.ndarray | None = None) -> float:
    """RK4's largest stable step for the non-linear model, s (before ``SAFETY``). ``eigenvalues``: those of
    A, if already known (a run has them from its linear system; a forked work horse starts with empty
    caches, so it would solve the same eigenvalue problem twice). ``T``: the run's contact table
    (``contact.table_kernel``); on one the limit is also that of the model's Jacobian along the table
    (``table_step_limit``). None or empty: the paper's cone, where the linear model's limit holds."""
    P = as_params(P)
    flange = math.sqrt(P.k_yr / P.m_w)
    if eigenvalues is None:
        h_max = _step_limit(np.ascontiguousarray(A).tobytes(), flange)
    else:
        h_max = _step_limit_of(np.ascontiguousarray(eigenvalues, dtype=complex).tobytes(), flange)
    if T is not None and T.shape[1] > 0:
        h_max = min(h_max, table_step_limit(P, T, flange))
    return h_max


def choose_step(A: np.ndarray, P: Params | np.ndarray, dt_out: float, step_s: float | None,
                eigenvalues: np.ndarray | None = None, T: np.ndarray | None = None) -> tuple[float, int]:
    """(h, substeps per output sample) for the RK4 integration of the non-linear model, within
    ``step_limit(A, P, eigenvalues, T)``."""
    h_max = step_limit(A, P, eigenvalues, T)
    if step_s is not None:
        if step_s > h_max:
            raise StepTooLargeError(f"step_s = {step_s:.3g} s exceeds the Runge-Kutta stability limit "
                                    f"{h_max:.3g} s at this speed; use a smaller step or omit step_s")
        lo = MIN_STEP_FRACTION * SAFETY * h_max
        if step_s < lo:
            raise StepTooSmallError(f"step_s = {step_s:.3g} s is below {MIN_STEP_FRACTION:g} x the automatic step "
                                    f"{SAFETY * h_max:.3g} s at this speed ({lo:.3g} s): "
                                    "a smaller step adds no accuracy; use a larger step or omit step_s")
        h_target = step_s
    else:
        h_target = SAFETY * h_max
    n_sub = max(1, math.ceil(dt_out / h_target - 1e-9))
    return dt_out / n_sub, n_sub


@njit(cache=True)
def _outputs(xdot, aux, acc, creep, yrel, yflange, x, z, k, state, loads, wheel_y, wheel_q):
    # state and loads (N_1, N_2 per wheelset) let safety.nonlinear_wheel_forces rebuild Y and Q (a test does)
    for r in range(x.shape[0]):
        state[r, k] = x[r]
    for i in range(3):  # carbody y_c'', phi_c'', alpha_c'' (models.linear.reference_points maps them)
        acc[i, k] = xdot[N_Q + i]
    for j in range(4):
        creep[2 * j, k] = aux[j, AUX_CREEP_1]
        creep[2 * j + 1, k] = aux[j, AUX_CREEP_2]
        yrel[j, k] = x[wheelset_index(j)] - z[j]
        yflange[j, k] = aux[j, AUX_FLANGE]
        loads[2 * j, k] = aux[j, AUX_N_1]
        loads[2 * j + 1, k] = aux[j, AUX_N_2]
        wheel_y[2 * j, k] = aux[j, AUX_Y_1]
        wheel_y[2 * j + 1, k] = aux[j, AUX_Y_2]
        wheel_q[2 * j, k] = aux[j, AUX_Q_1]
        wheel_q[2 * j + 1, k] = aux[j, AUX_Q_2]


@njit(cache=True, nogil=True)
def _start_loads(aux, a, b, c, factor):
    # start the next stage's normal-load iteration from a + factor (b - c)
    for j in range(4):
        aux[j, AUX_N_1] = a[j, 0] + factor * (b[j, 0] - c[j, 0])
        aux[j, AUX_N_2] = a[j, 1] + factor * (b[j, 1] - c[j, 1])


@njit(cache=True, nogil=True)
def _keep_loads(aux, into):
    for j in range(4):
        into[j, 0] = aux[j, AUX_N_1]
        into[j, 1] = aux[j, AUX_N_2]


@njit(cache=True, nogil=True)  # nogil: a worker's heartbeat and monitor threads run during a chunk
def rk4_run(x, h, n_sub, n_out, Z, Zd, Zdd, P, T, minv, acc, creep, yrel, yflange, state, loads, wheel_y, wheel_q,
            predict=True):
    """Integrate n_out samples of n_sub RK4 steps; inputs Z* have shape (4, 2 n_sub n_out + 1) at
    half steps; T: the contact geometry's kernel table (``models.nonlinear.rhs``). Fills the output arrays
    at each sample start (acc: the carbody accelerations
    y_c'', phi_c'', alpha_c''; state (38, n_out): x; loads (8, n_out): N_1, N_2 of each wheelset;
    wheel_y, wheel_q (8, n_out): each wheel's Y and Q, CONTACT_LABELS order).
    ``predict``: each stage starts its normal-load iteration from predicted loads instead of the
    last stage's: k2 and k4, half a step after k1 and k3, from the loads extrapolated linearly in
    time; k1 and k3, at the time of the stage before them, from that stage's loads plus the offset
    the same pair of stages had one step earlier (14 % fewer creep-force evaluations at 160 km/h;
    the loads the iteration ends at are the same to its tolerance).
    Returns (status, failing sample)."""
    n = x.shape[0]
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    xt = np.empty(n)
    aux = np.zeros((4, N_AUX))  # zero loads: the first normal-load iteration starts from Q_w
    # loads of each stage in this step and (_last) in the step before
    n1, n2, n3, n4 = np.zeros((4, 2)), np.zeros((4, 2)), np.zeros((4, 2)), np.zeros((4, 2))
    n1_last, n2_last, n4_last = np.zeros((4, 2)), np.zeros((4, 2)), np.zeros((4, 2))
    step = 0
    for s in range(n_out):
        for m in range(n_sub):
            i = 2 * (s * n_sub + m)
            if predict and step >= 2:  # k4 of the last step, plus the k4 -> k1 offset of the one before
                _start_loads(aux, n4, n1, n4_last, 1.0)
            st = rhs(x, Z[:, i], Zd[:, i], Zdd[:, i], P, T, minv, k1, aux)
            if m == 0:
                _outputs(k1, aux, acc, creep, yrel, yflange, x, Z[:, i], s, state, loads, wheel_y, wheel_q)
            if st != OK:
                return st, s
            if predict:
                n1_last[:, :] = n1
                _keep_loads(aux, n1)
                if step >= 1:  # half of the change over the last step, to t + h / 2
                    _start_loads(aux, n1, n1, n1_last, 0.5)
            for r in range(n):
                xt[r] = x[r] + 0.5 * h * k1[r]
            st = rhs(xt, Z[:, i + 1], Zd[:, i + 1], Zdd[:, i + 1], P, T, minv, k2, aux)
            if predict:
                n2_last[:, :] = n2
                _keep_loads(aux, n2)
                if step >= 1:  # k2, plus the k2 -> k3 offset of the last step
                    _start_loads(aux, n2, n3, n2_last, 1.0)
            for r in range(n):
                xt[r] = x[r] + 0.5 * h * k2[r]
            st2 = rhs(xt, Z[:, i + 1], Zd[:, i + 1], Zdd[:, i + 1], P, T, minv, k3, aux)
            if predict:  # k3 at t + h / 2, k1 at t: the same change again, to t + h
                _keep_loads(aux, n3)
                _start_loads(aux, n3, n3, n1, 1.0)
            for r in range(n):
                xt[r] = x[r] + h * k3[r]
            st3 = rhs(xt, Z[:, i + 2], Zd[:, i + 2], Zdd[:, i + 2], P, T, minv, k4, aux)
            if st != OK or st2 != OK or st3 != OK:
                return max(st, st2, st3), s
            if predict:
                n4_last[:, :] = n4
                _keep_loads(aux, n4)
            step += 1
            bad = False
            for r in range(n):
                x[r] += h / 6.0 * (k1[r] + 2.0 * k2[r] + 2.0 * k3[r] + k4[r])
                if not math.isfinite(x[r]):
                    bad = True
            if bad:
                return NON_FINITE, s
            for j in range(4):
                if abs(x[wheelset_index(j)] - Z[j, i + 2]) > RUNAWAY_M:
                    return DIVERGED, s
    return OK, n_out


def failure_message(status: int, t_s: float) -> str:
    reasons = {
        WHEEL_LIFT: "a wheel unloaded completely (normal load <= 0): wheel lift is outside the model",
        NO_CONVERGENCE: "the normal-load iteration (32)-(37) did not converge",
        DIVERGED: f"the solution diverged (a wheelset more than {RUNAWAY_M * 1e3:.0f} mm off the track centre line)",
        NON_FINITE: "the solution diverged (a non-finite value in the state)",
    }
    return f"non-linear model failed at t = {t_s:.3f} s: {reasons.get(status, f'status {status}')}"


def failure(status: int, t_s: float, halvings: int = 0) -> SimulationError:
    """The error of the kind a failing ``rk4_run`` status names, at time t_s: ``raise failure(st, t)``.
    ``halvings``: the automatic step was halved that often and the run failed at each (``rk4_driver``)."""
    message = failure_message(status, t_s)
    if halvings:
        message += (f" (also at 1/{2 ** halvings} of the automatic step: the model's failure, not the step's)")
    return error_for(status, message, t_s)


def foh_discretisation(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact step of x' = A x + B u for u linear over the step: x+ = Phi x + G0 u_k + G1 u_k+1."""
    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A * h
    M[:n, n:n + m] = B * h
    M[n:n + m, n + m:] = np.eye(m)
    E = expm(M)
    Phi, Gam1, Gam2 = E[:n, :n], E[:n, n:n + m], E[:n, n + m:]
    return Phi, Gam1 - Gam2, Gam2


@njit(cache=True, nogil=True)
def linear_run(x, Phi, W, n_sub, n_out, X):
    """March x+ = Phi x + W[:, i]; W (n, n_sub n_out) holds the input part of each step, formed by
    one matrix product outside the loop. X[:, s] = state at sample s."""
    n = x.shape[0]
    xn = np.empty(n)
    for s in range(n_out):
        X[:, s] = x
        for m in range(n_sub):
            i = s * n_sub + m
            for r in range(n):
                acc_ = W[r, i]
                for c in range(n):
                    acc_ += Phi[r, c] * x[c]
                xn[r] = acc_
            for r in range(n):
                x[r] = xn[r]
        for r in range(n):
            if not math.isfinite(x[r]):
                return NON_FINITE, s
    return OK, n_out


__all__ = ["DIVERGED", "N_STATE", "OK", "SIGMA", "choose_step", "failure", "foh_discretisation", "linear_run",
           "rk4_run", "stable_at"]
