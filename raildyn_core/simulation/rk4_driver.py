"""The driver of the compiled RK4 loop of the non-linear model (``integrate.rk4_run``), in chunks.

``rk4_run`` integrates a given number of output samples from inputs at every half step; a run of many
samples calls it chunk by chunk, so that the inputs of one chunk bound the memory and Python runs between
chunks (a job time-out signal is acted on there). ``rk4_chunks`` is that loop: it builds each chunk's
inputs from the track excitation (or none: ideal track), calls the kernel with the state carried over,
and yields the chunk's outputs for the caller to keep what it needs.

``checked_chunks`` is the same loop with the automatic step's two checks (docs/contact-geometry.md,
"Speed"): a run that fails is run again at half the step, twice, before its failure counts as the
model's; and on a contact table the step must stay within ``SAFETY`` of RK4's limit for the model's own
Jacobian along the run (its wheelset blocks every ``CHECK_EVERY_S``), else the run is done again at a
step that does. The Jacobian in steady rolling along the table (``integrate.table_step_limit``) does not
bound it in motion: on S1002 / 60E1 hunting into flange contact at 280 km/h it reached 0.59 of that.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from raildyn_core.contact.table_kernel import PAPER
from raildyn_core.models.nonlinear import wheelset_jacobians_along
from raildyn_core.models.params import N_STATE, Params, mass_diagonal
from raildyn_core.simulation.integrate import SAFETY, failure, rk4_run, stable_at, stable_step_limit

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
    halvings: int = 0  # the automatic step was halved that often after failures (``checked_chunks``)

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


#: Halvings of the automatic step a failed run is done again at before its failure counts as the model's.
REFINE = 2
#: Spacing of the samples at which the Jacobian along a run on a table is checked, s: 10 right-hand sides
#: and four 5 x 5 eigenproblems a check, 8-10 % of a 160 km/h run's integration at 2.5 ms
#: (bench/nonlinear_on_table.py; every 0.1 s about twice that); at 0.2 s the checks still send the 300 Hz,
#: 280 km/h run of the tests back to 1.67 ms.
CHECK_EVERY_S = 0.2
#: Runs done again because the step exceeded the limit along the run, at most (each at a smaller step).
MAX_RESTEPS = 3


def along_run_eigenvalues(c: Chunk, P: Params, T: np.ndarray, dt_out: float) -> np.ndarray:
    """Eigenvalues of the wheelsets' Jacobian blocks at the chunk's samples every CHECK_EVERY_S, 1/s."""
    every = max(1, int(round(CHECK_EVERY_S / dt_out)))
    Z, Zd, Zdd = (np.ascontiguousarray(c.at_samples(a)) for a in (c.Z, c.Zd, c.Zdd))
    blocks = wheelset_jacobians_along(c.state, Z, Zd, Zdd, c.loads, every, P, T, 1.0 / mass_diagonal(P))
    lam = np.linalg.eigvals(blocks.reshape(-1, 5, 5)).ravel()
    return lam[np.isfinite(lam)]


def checked_chunks(x0: np.ndarray, h: float, n_sub: int, n_out: int, dt_out: float, P: Params,
                   excitation: Excitation | None, T: np.ndarray | None, automatic: bool) -> Iterator[Chunk]:
    """``rk4_chunks`` from state x0 (not changed), with the automatic step's checks when ``automatic``
    (a user's step_s is kept). A run done again is yielded again from its first chunk, so the caller
    keeps chunks by ``Chunk.samples`` and takes the step of the last one (``dt_out / Chunk.n_sub``). The
    last chunk is a failed one when the run fails at every step tried."""
    table = T if T is not None and T.shape[1] > 0 else None
    flange = (math.sqrt(P.k_yr / P.m_w),)
    halvings = resteps = 0
    while True:
        again = False
        for c in rk4_chunks(x0.copy(), h, n_sub, n_out, dt_out, P, excitation, T=T):
            c.halvings = halvings
            if c.status != 0:
                if automatic and halvings < REFINE:
                    h, n_sub, halvings, again = 0.5 * h, 2 * n_sub, halvings + 1, True
                    break
                yield c
                return
            if automatic and table is not None and resteps < MAX_RESTEPS:
                lam = along_run_eigenvalues(c, P, table, dt_out)
                if not stable_at(h / SAFETY, lam, flange):  # the step is not within SAFETY of the limit
                    limit = stable_step_limit(lam, flange)
                    n_sub = max(2 * n_sub, math.ceil(dt_out / (SAFETY * limit) - 1e-9))
                    h, resteps, again = dt_out / n_sub, resteps + 1, True
                    break
            yield c
        if not again:
            return


__all__ = ["CHECK_EVERY_S", "CHUNK_SAMPLES", "CHUNK_STEPS", "MAX_RESTEPS", "REFINE", "Chunk", "Excitation",
           "along_run_eigenvalues", "checked_chunks", "default_chunk", "rk4_chunks"]
