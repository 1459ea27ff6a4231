"""The driver of the compiled RK4 loop of the non-linear model (``integrate.rk4_run``), in chunks.

``rk4_run`` integrates a given number of output samples from inputs at every half step; a run of many
samples calls it chunk by chunk, so that the inputs of one chunk bound the memory and Python runs between
chunks (a job time-out signal is acted on there). ``rk4_chunks`` is that loop: it builds each chunk's
inputs from the track excitation (or none: ideal track), calls the kernel with the state carried over,
and yields the chunk's outputs for the caller to keep what it needs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from raildyn_core.contact.table_kernel import PAPER
from raildyn_core.models.params import N_STATE, Params, mass_diagonal
from raildyn_core.simulation.integrate import failure, rk4_run

#: Integration steps per call of the compiled loop at most: bounds its memory (inputs at half steps) and
#: its duration (~0.5 s of RK4), after which Python runs again and a job time-out signal is acted on.
CHUNK_STEPS = 50_000
#: Output samples per call at most: a chunk's inputs (about 0.4 MB at one step per sample) stay in cache.
CHUNK_SAMPLES = 2000

#: (Z, Zd, Zdd) of the four wheelsets, each (4, len(t)), at times t (s)
Excitation = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass
class Chunk:
    """One call's outputs: samples ``start`` to ``start + m`` of the run (the kernel's arrays, named as in
    ``rk4_run``), its inputs at half steps, and its status (non-zero: it failed at sample ``failed_at``)."""

    start: int
    m: int
    n_sub: int
    Z: np.ndarray
    Zd: np.ndarray
    Zdd: np.ndarray
    acc: np.ndarray
    creep: np.ndarray
    yrel: np.ndarray
    yflange: np.ndarray
    state: np.ndarray
    loads: np.ndarray
    wheel_y: np.ndarray
    wheel_q: np.ndarray
    status: int
    failed_at: int
    halvings: int = 0  # the automatic step was halved that often after failures (``simulate.run_nonlinear``)

    @property
    def samples(self) -> slice:
        """This chunk's samples within the run."""
        return slice(self.start, self.start + self.m)

    def at_samples(self, a: np.ndarray) -> np.ndarray:
        """An input at half steps (``Z``, ``Zd``, ``Zdd``) at the output samples."""
        return a[:, 0:2 * self.m * self.n_sub:2 * self.n_sub]

    def raise_on_failure(self, dt_out: float) -> None:
        """Raise the error of the failure's kind (``integrate.failure``), at its time, if the chunk failed."""
        if self.status != 0:
            raise failure(self.status, self.failed_at * dt_out, self.halvings)


def default_chunk(n_sub: int) -> int:
    """Output samples per call: CHUNK_SAMPLES, fewer when CHUNK_STEPS integration steps allow fewer."""
    return max(1, min(CHUNK_SAMPLES, CHUNK_STEPS // n_sub))


def rk4_chunks(x: np.ndarray, h: float, n_sub: int, n_out: int, dt_out: float, P: Params,
               excitation: Excitation | None = None, chunk: int | None = None,
               T: np.ndarray | None = None) -> Iterator[Chunk]:
    """Integrate ``n_out`` output samples (``n_sub`` RK4 steps of ``h`` each, ``h n_sub = dt_out``) of the
    non-linear model with parameters ``P`` from state ``x``, which is updated in place.

    ``excitation(t)`` gives the track inputs at times t; None is ideal track (zero inputs). ``chunk``:
    output samples per call of the kernel (default ``default_chunk(n_sub)``). ``T``: the contact geometry's
    kernel table (``contact.table_kernel``); None: the paper's cone. Yields every chunk, the
    last one a failed chunk when a call fails.
    """
    minv = 1.0 / mass_diagonal(P)
    geo = PAPER if T is None else T
    chunk = chunk or default_chunk(n_sub)
    for s0 in range(0, n_out, chunk):
        m = min(chunk, n_out - s0)
        n_in = 2 * m * n_sub + 1
        if excitation is None:
            Z = Zd = Zdd = np.zeros((4, n_in))
        else:
            t = (s0 + np.arange(n_in) / (2 * n_sub)) * dt_out
            Z, Zd, Zdd = (np.ascontiguousarray(a) for a in excitation(t))
        c = Chunk(start=s0, m=m, n_sub=n_sub, Z=Z, Zd=Zd, Zdd=Zdd, acc=np.empty((3, m)), creep=np.empty((8, m)),
                  yrel=np.empty((4, m)), yflange=np.empty((4, m)), state=np.empty((N_STATE, m)),
                  loads=np.empty((8, m)), wheel_y=np.empty((8, m)), wheel_q=np.empty((8, m)), status=0, failed_at=0)
        st, k = rk4_run(x, h, n_sub, m, Z, Zd, Zdd, P, geo, minv, c.acc, c.creep, c.yrel, c.yflange, c.state, c.loads,
                        c.wheel_y, c.wheel_q)
        c.status, c.failed_at = int(st), s0 + int(k)
        yield c
        if c.status != 0:
            return


__all__ = ["CHUNK_SAMPLES", "CHUNK_STEPS", "Chunk", "Excitation", "default_chunk", "rk4_chunks"]
