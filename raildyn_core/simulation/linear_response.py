"""The linear model's response computed exactly and at once: y = C x + D u for a stack of output rows.

Two routes, chosen per track:

- Harmonic track: the response from the steady state (``simulate.initial_state``) is the steady state
  itself, x(t) = Re(x_hat e^(i omega t)) with (i omega I - A) x_hat = B u_hat: evaluated in closed form
  at every sample, with no time stepping (and no first-order hold of the input: exact in continuous
  time).
- Any other track: the exact discretisation of the reference path (matrix exponential, first-order hold
  of the input over each step h, ``integrate.foh_discretisation``), marched in the real modal
  coordinates of A, where the step matrix is block diagonal (1 x 1 blocks for real eigenvalues, 2 x 2
  for complex pairs): two multiplications per state and step instead of a 38 x 38 product. The input
  part of every step and the outputs are matrix products over whole chunks. Same discretisation, same
  numbers to rounding (tests/test_fast_paths.py); if A is not safely diagonalisable (a defective or
  badly conditioned eigenbasis) the march runs in the original coordinates instead.

Outputs are rows of one linear map of state and input (``output_blocks``): each block is a name and its
(C, D) pair, so a new output of the linear model is one more block.

Everything that depends only on the vehicle parameters, the speed and the step (state space, eigenbasis,
discretisation, output matrices) is cached (``linear_system``): a sweep that repeats a vehicle and a speed
builds it once.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
from numba import njit

from raildyn_core.errors import NonFiniteError
from raildyn_core.models import linear
from raildyn_core.models.params import N_STATE, Params, as_params
from raildyn_core.simulation.integrate import foh_discretisation, linear_run
from raildyn_core.status import NON_FINITE, OK

#: Largest step of the exact discretisation: it only limits the first-order hold of the track input;
#: 5 ms changes maxima and RMS of a 160 km/h QN1 run by 0.05 % against 1 ms.
LINEAR_MAX_STEP_S = 5.0e-3
#: Output samples and steps per chunk: the work arrays of a chunk (about 1 MB) stay in the 2 MB L2 cache
#: of the development machine; 2048 samples ran the input product 2.5x faster than 8192.
CHUNK_SAMPLES = 2048
CHUNK_STEPS = 4096
#: The modal march is used when the eigenbasis's condition number is below this (rounding of the march
#: grows with it: 1e8 still leaves 1e-8 relative) and the step matrix is block diagonal in it to this
#: relative accuracy.
MAX_CONDITION = 1e8
BLOCK_TOLERANCE = 1e-9
#: The right wheel's Y and Q rows are taken as +-(the left wheel's) + a constant when they agree with it
#: to this relative accuracy (in the linear model Y_2 - Y_1 and Q_1 + Q_2 are constants: measured 4e-16)
PAIR_TOLERANCE = 1e-12

#: The products here are small (tens of rows): BLAS threads only contend with each other and with the
#: other runs of a worker host, which made them 20x slower on a loaded two-core machine.
BLAS_THREADS = 1

Excitation = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
Progress = Callable[[float], None]
#: (t (m,), U (m, 8)) -> None: writes the input rows [zeta_1..4, zeta'_1..4] at the times t into U
Inputs = Callable[[np.ndarray, np.ndarray], None]


def output_blocks(P: Params | np.ndarray, A: np.ndarray,
                  B: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """(name, C, D, y0) of every output y = C x + D u + y0 of a linear run: reference-point accelerations
    (3), creepages nu_x1, nu_x2, nu_y per wheelset (12), wheelset displacement relative to the track
    y_w - zeta (4), wheel forces Y (8) then Q (8) per contact (``safety.linear_force_rows``)."""
    from raildyn_core.post import safety
    def linear_block(name, C, D):
        return name, C, D, np.zeros(C.shape[0])

    return [linear_block("acc", *linear.acceleration_rows(P, A, B)),
            linear_block("creepage", *linear.creepage_rows(P)),
            linear_block("y_rel", *linear.relative_displacement_rows()),
            ("wheel_force", *safety.linear_force_rows(P))]


@lru_cache(maxsize=1)
def _blas_controller():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def few_blas_threads():
    """Context in which BLAS runs on ``BLAS_THREADS`` threads."""
    return _blas_controller().limit(limits=BLAS_THREADS, user_api="blas")


def linear_step(dt_out: float) -> tuple[float, int]:
    """(h, substeps per output sample) of the exact discretisation."""
    n_sub = max(1, math.ceil(dt_out / LINEAR_MAX_STEP_S - 1e-9))
    return dt_out / n_sub, n_sub


@dataclass(frozen=True)
class LinearSystem:
    """The linear model at one speed and output step, ready to run (read-only arrays, cached)."""

    A: np.ndarray
    B: np.ndarray
    eigenvalues: np.ndarray
    h: float
    n_sub: int
    names: tuple[str, ...]  # output blocks, in row order
    slices: dict  # name -> row slice of C and D
    C: np.ndarray  # outputs from the state
    D: np.ndarray  # outputs from the input
    y0: np.ndarray  # constant part of the outputs (static wheel loads)
    modal: bool  # False: the march runs in the original coordinates
    T: np.ndarray  # x = T xm
    T_inv: np.ndarray
    Phi: np.ndarray  # step matrix in the march coordinates (block diagonal if modal)
    diag: np.ndarray  # modal: Phi[r, r]
    off: np.ndarray  # modal: the other entry of r's row in its 2 x 2 block (0 for a real eigenvalue)
    n_pairs: int  # modal: complex pairs, rows (2p, 2p + 1) for p < n_pairs; real modes after them
    G1: np.ndarray  # FOH input matrix of u_k+1 in the march coordinates (x+ = Phi x + G0 u_k + G1 u_k+1):
    # the march runs on x~ = x - G1 u
    GtT: np.ndarray  # (Phi G1 + G0)^T in the march coordinates (8, n): the input part of a step of x~
    Ca: np.ndarray  # [C T, C T G1 + D, y0]: outputs from [x~; u; 1]
    pairs: tuple | None  # (first, sign, offset): rows first + 2k + 1 = sign[k] x rows first + 2k + offset[k]


def _real_modal_basis(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """(eigenvalues, T, T^-1, partner) with T^-1 A T real block diagonal, or None if ill-conditioned."""
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) > MAX_CONDITION:
        return None
    # conjugate pairs next to each other, positive imaginary part first, as cdf2rdf expects
    order, used = [], np.zeros(lam.size, bool)
    for k in np.argsort(-lam.imag, kind="stable"):
        if used[k] or lam[k].imag < 0:
            continue
        used[k] = True
        order.append(k)
        if lam[k].imag > 0:
            rest = np.flatnonzero(~used)
            c = rest[np.argmin(np.abs(lam[rest] - lam[k].conj()))]
            used[c] = True
            order.append(c)
    if len(order) != lam.size:
        return None
    lam, V = lam[order], V[:, order]
    _, T = scipy.linalg.cdf2rdf(lam, V)
    partner = np.arange(lam.size)
    for k in range(lam.size - 1):
        if lam[k].imag > 0:
            partner[k], partner[k + 1] = k + 1, k
    T_inv = np.linalg.inv(T)
    return lam, T, T_inv, partner


def _readonly(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.setflags(write=False)


@lru_cache(maxsize=256)
def _system(P: Params, dt_out: float) -> LinearSystem:
    A, B = linear.state_space(P)
    h, n_sub = linear_step(dt_out)
    Phi, G0, G1 = foh_discretisation(A, B, h)
    blocks = output_blocks(P, A, B)
    names = tuple(b[0] for b in blocks)
    slices, r0 = {}, 0
    for name, Cb, _, _ in blocks:
        slices[name] = slice(r0, r0 + Cb.shape[0])
        r0 += Cb.shape[0]
    C = np.vstack([b[1] for b in blocks])
    D = np.vstack([b[2] for b in blocks])
    y0 = np.concatenate([b[3] for b in blocks])
    basis = _real_modal_basis(A)
    modal = basis is not None
    if basis is not None:
        lam, T, T_inv, partner = basis
        Phi_m = T_inv @ Phi @ T
        idx = np.arange(N_STATE)
        diag = Phi_m[idx, idx].copy()
        off = np.where(partner != idx, Phi_m[idx, partner], 0.0)
        rest = Phi_m.copy()
        rest[idx, idx] = 0.0
        rest[idx, partner] = 0.0
        n_pairs = int(np.count_nonzero(lam.imag > 0))
        pairs_first = bool(np.all(partner[0:2 * n_pairs:2] == np.arange(1, 2 * n_pairs, 2))
                           and np.all(partner[2 * n_pairs:] == idx[2 * n_pairs:]))
        modal = pairs_first and bool(np.abs(rest).max() <= BLOCK_TOLERANCE * np.abs(Phi_m).max())
        Phi_step = Phi_m - rest  # the block-diagonal step the march applies
    if not modal:
        lam = np.linalg.eigvals(A)
        T = T_inv = np.eye(N_STATE)
        Phi_m = Phi_step = Phi
        diag, off = np.diag(Phi).copy(), np.zeros(N_STATE)
        n_pairs = 0
    G0_m, G1_m, C_m = T_inv @ G0, T_inv @ G1, C @ T  # in the march coordinates
    Ca = np.ascontiguousarray(np.hstack([C_m, C_m @ G1_m + D, y0[:, None]]))
    sys_ = LinearSystem(A=A, B=B, eigenvalues=lam, h=h, n_sub=n_sub, names=names, slices=slices, C=C, D=D, y0=y0,
                        modal=modal, T=T, T_inv=T_inv, Phi=np.ascontiguousarray(Phi_m), diag=diag, off=off,
                        n_pairs=n_pairs, G1=G1_m, GtT=np.ascontiguousarray((Phi_step @ G1_m + G0_m).T),
                        Ca=Ca, pairs=_affine_pairs(Ca, slices.get("wheel_force")))
    _readonly(sys_.A, sys_.B, sys_.eigenvalues, sys_.C, sys_.D, sys_.y0, sys_.T, sys_.T_inv, sys_.Phi, sys_.diag,
              sys_.off, sys_.G1, sys_.GtT, sys_.Ca)
    return sys_


def _affine_pairs(Ca: np.ndarray, block: slice | None) -> tuple | None:
    """(first, sign, offset) if the block, the last of Ca's rows, is pairs (left, right) with right = sign x
    left + offset in every column but the constant one; else None (the march then computes every row)."""
    if block is None or block.stop != Ca.shape[0] or (block.stop - block.start) % 2:
        return None
    left, right = Ca[block.start::2], Ca[block.start + 1::2]
    scale = np.abs(left[:, :-1]).max(axis=1)
    sign = np.where(np.abs(right[:, :-1] - left[:, :-1]).max(axis=1) <= PAIR_TOLERANCE * scale, 1.0, -1.0)
    if not np.all(np.abs(right[:, :-1] - sign[:, None] * left[:, :-1]).max(axis=1) <= PAIR_TOLERANCE * scale):
        return None
    offset = right[:, -1] - sign * left[:, -1]
    _readonly(sign, offset)
    return block.start, sign, offset


@njit(cache=True, nogil=True)
def _affine_rows(left, right, sign, offset):
    """right[k] = sign[k] left[k] + offset[k] (rows of the output chunk)."""
    for k in range(left.shape[0]):
        for j in range(left.shape[1]):
            right[k, j] = sign[k] * left[k, j] + offset[k]


def linear_system(P: Params | np.ndarray, dt_out: float) -> LinearSystem:
    """The (cached) linear model for parameters P (speed included) and output step dt_out."""
    return _system(as_params(P), float(dt_out))  # Params is hashable: the cache key as it is


@njit(cache=True, nogil=True)
def modal_run(x, n_pairs, diag, off, W, n_sub, n_out, X):
    """March x+ = Phi x + W[i] in modal coordinates: complex pairs first, as rows (2p, 2p + 1) with the
    2 x 2 step block [[diag[a], off[a]], [off[b], diag[b]]], then real modes with step diag[r].
    Time-major arrays (a row per step, measured 2x faster here than a row per state): W (n_sub n_out, n)
    the input part of each step, X (n_out, >= n) the state at each sample start in its first n columns.
    Returns (status, failing sample)."""
    n = x.shape[0]
    for s in range(n_out):
        for r in range(n):
            X[s, r] = x[r]
        for m in range(n_sub):
            i = s * n_sub + m
            for p in range(n_pairs):
                a = 2 * p
                xa, xb = x[a], x[a + 1]
                x[a] = diag[a] * xa + off[a] * xb + W[i, a]
                x[a + 1] = off[a + 1] * xa + diag[a + 1] * xb + W[i, a + 1]
            for r in range(2 * n_pairs, n):
                x[r] = diag[r] * x[r] + W[i, r]
    # checked once per chunk, not per sample (a fifth of the kernel's time): in this linear recursion a
    # non-finite value never turns finite again (nan and inf propagate through x d + x' o + w), so the
    # first sample whose state after its steps is non-finite is found afterwards in X
    finite = True
    for r in range(n):
        finite = finite and math.isfinite(x[r])
    if finite:
        return OK, n_out
    for s in range(1, n_out):
        for r in range(n):
            if not math.isfinite(X[s, r]):
                return NON_FINITE, s - 1
    return NON_FINITE, n_out - 1


def _chunk(n_sub: int) -> int:
    return max(1, min(CHUNK_SAMPLES, CHUNK_STEPS // n_sub))


def march(sys_: LinearSystem, excitation: Excitation, x0: np.ndarray, n: int, dt: float,
          progress: Progress | None = None, inputs: Inputs | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(Y, U): every output row and the input u = [zeta, zeta'] at the n samples, from state x0 at t = 0,
    by the exact discretisation (modal march, or the original coordinates if not ``sys_.modal``).

    The march runs on x~ = x - G1 u, for which the first-order-hold step needs one input product,
    x~+ = Phi x~ + (Phi G1 + G0) u_k, and the outputs take x = x~ + G1 u inside their own map
    (``LinearSystem.Ca``): the same exact discretisation with half the input arithmetic. ``inputs``, if
    given, writes the excitation's zeta and zeta' straight into the march's input rows (the same numbers,
    one pass: ``Irregularity.inputs_into``)."""
    Y = np.empty((sys_.C.shape[0], n))
    U_out = np.empty((8, n))
    chunk = _chunk(sys_.n_sub)
    buffers = _Buffers(chunk, sys_.n_sub)
    z0, zd0, _ = excitation(np.zeros(1))
    xm = np.ascontiguousarray(sys_.T_inv @ x0 - sys_.G1 @ np.concatenate([z0[:, 0], zd0[:, 0]]))
    with few_blas_threads():
        for s0 in range(0, n, chunk):
            _march_chunk(sys_, excitation, inputs, xm, s0, min(chunk, n - s0), dt, Y, U_out, buffers)
            if progress:
                progress(min(s0 + chunk, n) / n)
    return Y, U_out


class _Buffers:
    """Work arrays of one march, allocated once and reused by every chunk (fresh memory is faulted in page
    by page, at a cost comparable to the arithmetic on it). Time-major: a row per step or sample."""

    def __init__(self, chunk: int, n_sub: int):
        self.Xa = np.empty((chunk, N_STATE + 9))  # [x~, u, 1] at each sample start
        self.Xa[:, N_STATE + 8] = 1.0
        # u at every step: with one step per sample, the input columns of Xa themselves (no copy); otherwise
        # columns of a wider array, so that the track's kernel sees one array layout and compiles once
        self.U = (self.Xa[:, N_STATE:N_STATE + 8] if n_sub == 1 else np.empty((chunk * n_sub, 9))[:, :8])
        self.W = np.empty((chunk * n_sub, N_STATE))  # input part of every step


def _march_chunk(sys_: LinearSystem, excitation: Excitation, inputs: Inputs | None, xm: np.ndarray, s0: int,
                 m: int, dt: float, Y: np.ndarray, U_out: np.ndarray, buf: _Buffers) -> None:
    """Samples s0 .. s0 + m - 1 into Y and U_out; advances the march state xm (of x~) in place.

    Two products carry the arithmetic (BLAS): the input part of every step, u_k (Phi G1 + G0)^T, and every
    output, [Cm, Cm G1 + D, y0] [x~; u; 1] (the march writes x~ into that stacked array). Of the layouts
    measured (time- or state-major march, output product with or without a transposed operand) this one
    was fastest."""
    n_sub = sys_.n_sub
    steps = m * n_sub
    t = (s0 + np.arange(steps) / n_sub) * dt
    U = buf.U[:steps]
    if inputs is None:
        z, zd, _ = excitation(t)
        U[:, :4] = z.T
        U[:, 4:] = zd.T
    else:
        inputs(t, U)
    W = buf.W[:steps]
    np.matmul(U, sys_.GtT, out=W)
    n_x = N_STATE
    Xa = buf.Xa[:m]
    if n_sub > 1:
        Xa[:, n_x:n_x + 8] = U[0:steps:n_sub]
    if sys_.modal:
        st, k = modal_run(xm, sys_.n_pairs, sys_.diag, sys_.off, W, n_sub, m, Xa)
    else:
        st, k = linear_run(xm, sys_.Phi, W.T, n_sub, m, Xa[:, :n_x].T)
    if st != OK:
        t_fail = (s0 + k + 1) * dt  # the state after sample k's steps
        raise NonFiniteError(f"linear model produced a non-finite state at t = {t_fail:.3f} s", t_s=t_fail)
    sl = slice(s0, s0 + m)
    U_out[:, sl] = Xa[:, n_x:n_x + 8].T
    if sys_.pairs is None:
        np.matmul(sys_.Ca, Xa.T, out=Y[:, sl])
    else:  # the right wheels' force rows from the left ones': 8 of 35 rows of the largest product
        first, sign, offset = sys_.pairs
        np.matmul(sys_.Ca[:first], Xa.T, out=Y[:first, sl])
        np.matmul(sys_.Ca[first::2], Xa.T, out=Y[first::2, sl])  # strided rows: still one BLAS call
        _affine_rows(Y[first::2, sl], Y[first + 1::2, sl], sign, offset)


@njit(cache=True, nogil=True)
def _norm_row(a, c, out):
    # one contiguous row per loop, no aliasing between them in sight: LLVM vectorises the square root
    for k in range(a.size):
        out[k] = math.sqrt(a[k] * a[k] + c[k] * c[k])


@njit(cache=True, nogil=True)
def contact_creepages_into(nu, out):
    """out (8, n): creepage sqrt(nu_x^2 + nu_y^2) per contact from nu (12, n) = [nu_x1, nu_x2, nu_y] per
    wheelset (the ``creepage`` output block). The numpy form's numbers (same operations) in a quarter of
    its time: it made three passes and two temporaries (1.4 against 0.4 ms per 300 s run)."""
    for w in range(nu.shape[0] // 3):
        for side in range(2):
            _norm_row(nu[3 * w + side], nu[3 * w + 2], out[2 * w + side])


def harmonic(sys_: LinearSystem, excitation: Excitation, omega: float, x_hat: np.ndarray, n: int, dt: float,
             progress: Progress | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(Y, U) of the steady state x(t) = Re(x_hat e^(i omega t)) at the n samples, in closed form; the
    input is the track's own (``excitation``), the state part the phasor C x_hat."""
    t = np.arange(n) * dt
    z, zd, _ = excitation(t)
    U = np.vstack([z, zd])
    cx = sys_.C @ x_hat
    phase = omega * t
    with few_blas_threads():
        Y = np.column_stack([cx.real, -cx.imag]) @ np.vstack([np.cos(phase), np.sin(phase)])
        Y += sys_.D @ U
    Y += sys_.y0[:, None]
    if progress:
        progress(1.0)
    return Y, U


def split(sys_: LinearSystem, Y: np.ndarray) -> dict[str, np.ndarray]:
    """Output name -> its rows of Y."""
    return {name: Y[sys_.slices[name]] for name in sys_.names}


def reference_march(sys_: LinearSystem, excitation: Excitation, x0: np.ndarray, n: int, dt: float,
                    h_max: float = LINEAR_MAX_STEP_S) -> tuple[np.ndarray, np.ndarray]:
    """(Y, U) by the original path: the exact step in the original coordinates, one 38 x 38 product per
    step, at steps of at most h_max. The fast paths are tested against it."""
    n_sub = max(1, math.ceil(dt / h_max - 1e-9))
    Phi, G0, G1 = foh_discretisation(sys_.A, sys_.B, dt / n_sub)
    t = np.arange((n - 1) * n_sub + 1) / n_sub * dt
    z, zd, _ = excitation(t)
    U = np.vstack([z, zd])
    W = np.ascontiguousarray(G0 @ U[:, :-1] + G1 @ U[:, 1:])
    W = np.hstack([W, np.zeros((N_STATE, n_sub))])
    X = np.empty((N_STATE, n))
    st, k = linear_run(np.array(x0, dtype=float), Phi, W, n_sub, n, X)
    if st != OK:
        raise NonFiniteError(f"reference march produced a non-finite state at t = {(k + 1) * dt:.3f} s",
                             t_s=(k + 1) * dt)
    Us = U[:, ::n_sub]
    return sys_.C @ X + sys_.D @ Us + sys_.y0[:, None], Us
