"""The linear model's periodic steady state under harmonic input: x = (i omega I - A)^-1 B u, in one home.

With signal(t) = Re(X e^{i omega t}) the state phasor x of an input phasor u solves
(i omega I - A) x = B u. Three callers need it: the harmonic run's initial state
(``simulation.simulate``), the frequency response (``analysis.frequency_response``, also behind the
stochastic response) and the spectral ride comfort of the sensitivities (``analysis.sensitivity``). They
are below the analyses, so the simulation can use it without importing them.

``solve``: one frequency, one LU solve. ``solve_many``: many frequencies through one eigendecomposition,
checked by its residual, with ``shifted_solve`` (a balanced Schur form, no eigenvectors) where it fails.
``output_phasors``: only the outputs C x at many frequencies, in modal coordinates without forming x
(3.5x less CPU than C times ``solve_many``, equal to 3e-15; a sensitivity analysis calls it 89 times), the
Schur form when the eigenvectors are ill-conditioned.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

#: shifted_solve refuses a system whose condition number exceeds this (forward error above ~1e-4)
MAX_SHIFTED_CONDITION = 1e12
#: frequencies, spread over the set, at which shifted_solve estimates the condition (LAPACK ztrcon)
N_CONDITION_CHECKS = 32
#: residual of the modal answer, relative to |B u|, above which a frequency is solved again
MAX_MODAL_RESIDUAL = 1e-8
#: above this condition number of the eigenvector matrix ``output_phasors`` goes through the Schur form
MAX_MODAL_CONDITION = 1e8


def solve(A: np.ndarray, bu: np.ndarray, omega: float) -> np.ndarray:
    """x (n,) complex with (i omega I - A) x = bu (n,)."""
    return np.linalg.solve(1j * omega * np.eye(A.shape[0]) - A, bu)


def solve_many(A: np.ndarray, bu: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """X (n, m) with (i omega_k I - A) X[:, k] = bu[:, k] for the angular frequencies omega (m,).

    One eigendecomposition A = V diag(lambda) V^-1 serves every frequency: x = V (V^-1 B u) / (i omega -
    lambda). When V is ill-conditioned (near-defective eigenvalues) that can lose digits, so the residual
    of (i omega I - A) x = B u is checked and the frequencies above ``MAX_MODAL_RESIDUAL`` of |B u| are
    solved again by ``shifted_solve``, which does not depend on the eigenvectors.
    """
    lam, vec = np.linalg.eig(A)
    x = vec @ (np.linalg.solve(vec, bu) / (1j * omega[np.newaxis, :] - lam[:, np.newaxis]))
    resid = np.abs(1j * omega * x - A @ x - bu).max(axis=0)
    bad = np.flatnonzero(resid > MAX_MODAL_RESIDUAL * np.maximum(np.abs(bu).max(axis=0), 1e-300))
    if bad.size:
        x[:, bad] = shifted_solve(A, bu[:, bad], omega[bad])
    return x


def output_phasors(A: np.ndarray, B: np.ndarray, C: np.ndarray, u: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """C x (m, p) of the input phasors u (m, k) at the angular frequencies omega (m,), one row each."""
    lam, W = np.linalg.eig(A)
    if np.linalg.cond(W) < MAX_MODAL_CONDITION:
        # (i omega I - A)^-1 = W diag(1 / (i omega - lambda)) W^-1: one eigenproblem instead of a solve per
        # frequency (12x faster; agrees with the solves to 1e-13 for the paper's vehicle)
        q = (u @ np.linalg.solve(W, B).T) / (1j * omega[:, None] - lam[None, :])
        return q @ (C @ W).T
    return (C @ shifted_solve(A, B @ u.T, omega)).T  # near-defective: the Schur form needs no eigenvectors


def shifted_solve(A: np.ndarray, R: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """X (n, m) with (i omega_k I - A) X[:, k] = R[:, k] for every k, through one balanced Schur form.

    A = S Z T Z^H S^-1 (diagonal balancing S, scipy.linalg.matrix_balance; complex Schur T upper
    triangular) turns each shifted system into a triangular one, solved for all frequencies at once by
    back substitution (n row steps over m columns): O(n^2 m) against O(n^3 m) for a solve per frequency
    (an order of magnitude faster for n = 38, m = 800). Unitary Z keeps it backward stable whatever the
    eigenvectors' conditioning; the balancing keeps the stiffness and mass rows' different scales out of
    the error (without it the answer agreed with per-frequency LU solves to 1e-11, with it to 3e-14).
    """
    Ab, S = scipy.linalg.matrix_balance(A)
    T, Z = scipy.linalg.schur(Ab.astype(complex), output="complex")
    s = 1j * np.asarray(omega, dtype=float)
    n = A.shape[0]
    # forward error <= condition x backward error (~1e-16): refuse where no digit of the answer would hold
    for k in np.unique(np.linspace(0, s.size - 1, min(s.size, N_CONDITION_CHECKS)).astype(int)):
        rcond, _ = scipy.linalg.lapack.ztrcon(s[k] * np.eye(n) - T)
        if not rcond > 1.0 / MAX_SHIFTED_CONDITION:
            raise ValueError(f"the linear model's frequency response is numerically singular for these "
                             f"parameters: condition number {1 / max(rcond, 1e-300):.1e} at "
                             f"{omega[k] / (2 * np.pi):.3g} Hz")
    Y = Z.conj().T @ np.linalg.solve(S, R)
    for k in range(n - 1, -1, -1):
        if k < n - 1:
            Y[k] += T[k, k + 1:] @ Y[k + 1:]
        Y[k] /= s - T[k, k]
    return S @ (Z @ Y)


__all__ = ["MAX_MODAL_CONDITION", "MAX_MODAL_RESIDUAL", "MAX_SHIFTED_CONDITION", "N_CONDITION_CHECKS",
           "output_phasors", "shifted_solve", "solve", "solve_many"]
