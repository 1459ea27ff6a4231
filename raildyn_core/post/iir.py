"""Cascaded second-order IIR sections: the compiled stand-in for ``scipy.signal.sosfilt``.

Every run filters its accelerations through the Wd weighting, and importing ``scipy.signal`` cost
0.5 s of a fresh process's 2.3-3.0 s start-up (its package init loads all of it, scipy.stats with it).
This kernel keeps scipy.signal off the run path; tests/test_comfort.py checks it against ``sosfilt``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _sosfilt_rows(sos: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    # direct form II transposed, from rest, each row of x on its own; sections in cascade per sample. The
    # rows advance together, a sample at a time: their recursions are independent chains the core overlaps
    # (a row at a time waited on each multiply-add's latency: 1.2 against 0.65 ms for 3 x 60,000 samples)
    n_sec = sos.shape[0]
    z = np.zeros((x.shape[0], n_sec, 2))
    for k in range(x.shape[1]):
        for r in range(x.shape[0]):
            v = x[r, k]
            for s in range(n_sec):
                out = sos[s, 0] * v + z[r, s, 0]
                z[r, s, 0] = sos[s, 1] * v - sos[s, 4] * out + z[r, s, 1]
                z[r, s, 1] = sos[s, 2] * v - sos[s, 5] * out
                v = out
            y[r, k] = v


def sosfilt(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Filter along the last axis of a 1-D or 2-D array by second-order sections, from rest.

    Parameters
    ----------
    sos : ndarray, shape (n_sections, 6)
        Rows ``[b0, b1, b2, 1, a1, a2]`` (a0 normalised to 1, as ``scipy.signal`` writes them).
    x : ndarray, shape (n,) or (m, n)
        Signal(s), float64.

    Returns
    -------
    ndarray, same shape as ``x``
        ``scipy.signal.sosfilt(sos, x, axis=-1)`` to rounding.
    """
    sos = np.ascontiguousarray(sos, dtype=np.float64)
    if sos.ndim != 2 or sos.shape[1] != 6 or not np.all(sos[:, 3] == 1.0):
        raise ValueError("sos must have shape (n_sections, 6) with a0 = 1 in every row")
    x = np.asarray(x, dtype=np.float64)
    if x.ndim not in (1, 2):
        raise ValueError(f"sosfilt takes a 1-D or 2-D array, not {x.ndim}-D")
    rows = np.ascontiguousarray(x.reshape(-1, x.shape[-1]))
    y = np.empty_like(rows)
    _sosfilt_rows(sos, rows, y)
    return y.reshape(x.shape)
