"""RK4's stability limit of the non-linear model's own Jacobian along a run on S1002 / 60E1 (issue #23):
what the automatic step's margin (``integrate.SAFETY``) has to cover beyond the limit in steady rolling
along the table (``integrate.table_step_limit``).

A 40 s QN1 (seed 1) run at 1.25 ms; at every 5th output sample the full 38 x 38 Jacobian by central
differences of the compiled right-hand side (each normal-load iteration from the sample's loads), and its
RK4 limit with the flange frequency; the minimum and percentiles, and the minimum by the largest
|y_w - zeta| of the four wheelsets at the sample.

    PYTHONPATH=. python bench/step_in_motion.py [--cone] [speed_kmh ...]     (default 160 280)
    PYTHONPATH=. python bench/step_in_motion.py --windows

``--cone``: the paper's cone instead (no table: the limit along the table is not defined there).
``--windows``: instead, the bench's 120 s run at the automatic 2.5 ms (bench/nonlinear_on_table.py's) with
the four wheelsets' Jacobian blocks (what ``rk4_driver.checked_chunks`` checks) at every sample: how
many samples, and how many windows of 0.05-2 s, would allow a 5 ms step within ``SAFETY``.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from raildyn_core.contact.normal_load import AUX_N_1, AUX_N_2, N_AUX
from raildyn_core.models.nonlinear import rhs, wheelset_jacobians_along
from raildyn_core.models.params import N_STATE, mass_diagonal
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.integrate import SAFETY, stable_step_limit, table_step_limit
from raildyn_core.simulation.rk4_driver import rk4_chunks
from raildyn_core.simulation.simulate import excitation, initial_state, prepare

EVERY = 5


@njit(cache=True)
def _jacobian(x, z, zd, zdd, P, T, minv, loads):
    J = np.empty((N_STATE, N_STATE))
    xp, xm = np.empty(N_STATE), np.empty(N_STATE)
    aux = np.zeros((4, N_AUX))
    for c in range(N_STATE):
        e = 1e-7 * max(1e-3, abs(x[c]))
        x0 = x[c]
        for sign, out in ((1.0, xp), (-1.0, xm)):
            x[c] = x0 + sign * e
            for j in range(4):
                aux[j, AUX_N_1], aux[j, AUX_N_2] = loads[2 * j], loads[2 * j + 1]
            rhs(x, z, zd, zdd, P, T, minv, out, aux)
        x[c] = x0
        for i in range(N_STATE):
            J[i, c] = (xp[i] - xm[i]) / (2 * e)
    return J


def _run(speed_kmh: float, duration_s: float, step_s: float, cone: bool = False):
    """(set-up, 1 / masses, flange frequency, the chunks) of a QN1 seed 1 run at the step."""
    doc = {"speed_kmh": speed_kmh, "track": {"type": "random", "quality": "QN1", "seed": 1}, "models": ["nonlinear"],
           "duration_s": duration_s, "step_s": step_s, **({} if cone else {"contact_geometry": {}})}
    s = prepare(Scenario.model_validate(doc))
    n_sub = int(round(s.dt_out / step_s))
    chunks = rk4_chunks(initial_state(s), s.dt_out / n_sub, n_sub, s.n_out, s.dt_out, s.P, lambda t: excitation(s, t),
                        T=s.T)
    return s, 1.0 / mass_diagonal(s.P), float(np.sqrt(s.P.k_yr / s.P.m_w)), chunks


def along(speed_kmh: float, cone: bool = False) -> None:
    s, minv, flange, chunks = _run(speed_kmh, 40.0, 0.00125, cone)
    limits, dmax = [], []
    for c in chunks:
        c.raise_on_failure(s.dt_out)
        Z, Zd, Zdd = (c.at_samples(a) for a in (c.Z, c.Zd, c.Zdd))
        for k in range(0, c.m, EVERY):
            J = _jacobian(c.state[:, k].copy(), Z[:, k].copy(), Zd[:, k].copy(), Zdd[:, k].copy(), s.P, s.T, minv,
                          c.loads[:, k].copy())
            limits.append(stable_step_limit(np.linalg.eigvals(J), (flange,)))
            dmax.append(float(np.abs(c.yrel[:, k]).max()) * 1e3)
    lim, d = np.array(limits) * 1e3, np.array(dmax)
    lin = stable_step_limit(np.linalg.eigvals(s.A), (flange,)) * 1e3
    tab = table_step_limit(s.P, s.T, flange) * 1e3 if s.T is not None and s.T.shape[1] else float("inf")
    p = np.percentile(lim, [0, 1, 5, 50])
    along_table = f"steady rolling along the table {tab:.2f} ms" if math.isfinite(tab) else "the cone (no table)"
    print(f"{speed_kmh:.0f} km/h: linear limit {lin:.2f} ms, {along_table}; along the run min {p[0]:.2f} ms "
          f"({p[0] / min(lin, tab):.2f} of the smaller), 1 % {p[1]:.2f}, 5 % {p[2]:.2f}, median {p[3]:.2f} "
          f"({lim.size} samples)")
    for lo, hi in ((0, 2), (2, 5), (5, 6.26), (6.26, 7), (7, 50)):
        m = (d >= lo) & (d < hi)
        if m.any():
            print(f"    max |y_w - zeta| {lo:.1f}-{hi:.1f} mm: {m.sum():4d} samples, min limit {lim[m].min():.2f} ms")


def windows(speed_kmh: float = 160.0, step_s: float = 0.005) -> None:
    s, minv, flange, chunks = _run(speed_kmh, 120.0, 0.0025)
    limits = []
    for c in chunks:
        c.raise_on_failure(s.dt_out)
        Z, Zd, Zdd = (np.ascontiguousarray(c.at_samples(a)) for a in (c.Z, c.Zd, c.Zdd))
        blocks = wheelset_jacobians_along(c.state, Z, Zd, Zdd, c.loads, 1, s.P, s.T, minv)
        # a sample's limit is that of its four blocks' eigenvalues together (the smallest of theirs)
        lam = np.linalg.eigvals(blocks).reshape(blocks.shape[0], -1)
        limits += [stable_step_limit(sample, (flange,)) for sample in lam]
    lim = np.array(limits)
    ok = lim >= step_s / SAFETY
    print(f"{speed_kmh:.0f} km/h, 120 s at 2.5 ms: the blocks' limit {lim.min() * 1e3:.2f} ms at least; "
          f"{step_s * 1e3:g} ms within SAFETY at {ok.mean() * 100:.1f} % of {lim.size} samples")
    for w in (10, 20, 40, 100, 200, 400):
        n = lim.size // w
        share = ok[:n * w].reshape(n, w).all(axis=1).mean()
        print(f"    windows of {w * s.dt_out:.2f} s allowing it: {share * 100:.1f} %")


if __name__ == "__main__":
    args = sys.argv[1:]
    if "--windows" in args:
        windows()
        sys.exit()
    cone = "--cone" in args
    for v in [float(a) for a in args if a != "--cone"] or [160.0, 280.0]:
        along(v, cone)
