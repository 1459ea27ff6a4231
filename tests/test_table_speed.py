"""The non-linear model's speed on a contact table (issue #23 item 6): what its shortcuts must keep.

The kernel's angle sum must be the cosine and sine of the interpolated contact angle; the automatic RK4
step on S1002 / 60E1 must give the statistics of a run at half that step.
"""

import math

import numpy as np

from raildyn_core.contact.table_load import rotated


def test_angle_sum_is_the_cosine_and_sine_of_the_interpolated_angle():
    # on both sides of the polynomials' range (|dg| <= 0.1 rad) and at the contact angles the tables have
    worst = 0.0
    for g0 in np.linspace(-0.3, 1.3, 33):
        for dg in np.concatenate([np.linspace(-0.3, 0.3, 61), [1e-12, -1e-7, 0.0999999, 0.1000001]]):
            c, s = rotated(math.cos(g0), math.sin(g0), dg, g0 + dg)
            worst = max(worst, abs(c - math.cos(g0 + dg)), abs(s - math.sin(g0 + dg)))
    assert worst < 1e-15  # rounding of the node values and the sum: a few ulp


def _table_run(duration_s: float, seed: int = 1, step_s: float | None = None) -> dict:
    doc = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1", "seed": seed}, "models": ["nonlinear"],
           "duration_s": duration_s, "contact_geometry": {}}
    return doc if step_s is None else {**doc, "step_s": step_s}


def _local_step_limits(doc: dict, stride: int) -> tuple[float, np.ndarray]:
    """(the run's automatic step, RK4's stability limit of the model's own Jacobian at every ``stride``-th
    output sample of the run after 2 s), s: central differences of the compiled right-hand side."""
    from raildyn_core.models.nonlinear import rhs_numpy
    from raildyn_core.models.params import N_STATE, mass_diagonal
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.integrate import choose_step, stable_step_limit
    from raildyn_core.simulation.rk4_driver import rk4_chunks
    from raildyn_core.simulation.simulate import excitation, initial_state, prepare

    s = prepare(Scenario.model_validate(doc))
    h, n_sub = choose_step(s.A, s.P, s.dt_out, None)
    minv = 1.0 / mass_diagonal(s.P)
    limits = []
    for c in rk4_chunks(initial_state(s), h, n_sub, s.n_out, s.dt_out, s.P, lambda t: excitation(s, t), T=s.T):
        z, zd, zdd = (c.at_samples(a) for a in (c.Z, c.Zd, c.Zdd))
        for k in range(0, c.m, stride):
            if (c.start + k) * s.dt_out < 2.0:
                continue
            x = c.state[:, k]
            J = np.empty((N_STATE, N_STATE))
            for col in range(N_STATE):
                e = 1e-7 * max(1e-3, abs(x[col]))
                xp, xm = x.copy(), x.copy()
                xp[col] += e
                xm[col] -= e
                J[:, col] = (rhs_numpy(xp, z[:, k], zd[:, k], zdd[:, k], s.P, minv, s.T)[0]
                             - rhs_numpy(xm, z[:, k], zd[:, k], zdd[:, k], s.P, minv, s.T)[0]) / (2 * e)
            limits.append(stable_step_limit(np.linalg.eigvals(J)))
    return h, np.array(limits)


def test_automatic_step_on_the_table_stays_inside_rk4s_region_of_the_models_own_jacobian():
    """What integrate.SAFETY is for: the step is chosen from the linearisation's eigenvalues, and the
    non-linear model's creep slopes rise above them. On S1002 / 60E1 at 160 km/h the fastest local mode
    (a wheelset's spin, yaw and lateral creep damping, at the contact's jump 0.2 mm off the centre) needs
    up to 1.5 x the linearisation's rate: the smallest local limit at every 7th sample of
    20 s is 5.5 ms here (5.1 ms on the run at 1.25 ms), so the automatic 2.5 ms is 0.46 of it, where
    5 ms would be 0.91 of it."""
    h, limits = _local_step_limits(_table_run(20.0), stride=7)
    assert h == 0.0025
    assert h <= 0.8 * limits.min()
    assert 0.005 > 0.8 * limits.min()  # the margin is needed: the next step up, 5 ms, would not keep it


def test_table_run_statistics_agree_with_half_the_step():
    """Halving the automatic step moves a 60 s run's statistics by no more than the run's own sensitivity:
    the contact jumps between tread and flange root near the centre, so two steps' trajectories part
    within seconds and the statistics scatter. Measured 1.8 % at most on the accelerations' maxima
    and RMS and 0.6 % on the largest creepage (seeds 2 and 3: 1.3 % and 4 %); 5 ms against 2.5 ms moves
    this run's front maximum by 4.1 %, and a step outside RK4's region would diverge."""
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import simulate

    def points(doc):
        m = simulate(Scenario.model_validate(doc)).result.models["nonlinear"]
        acc = [m.acceleration[p].max for p in ("centre", "front", "rear")] + \
              [m.acceleration[p].rms for p in ("centre", "front", "rear")]
        return np.array(acc), m.creepage.max, m.step_s

    acc, creep, h = points(_table_run(60.0))
    acc_half, creep_half, _ = points(_table_run(60.0, step_s=h / 2))
    assert np.abs(acc / acc_half - 1).max() < 0.03
    assert abs(creep / creep_half - 1) < 0.03
