"""The non-linear model's speed on a contact table (issue #23 item 6): what its shortcuts must keep.

The kernel's angle sum must be the cosine and sine of the interpolated contact angle; the automatic RK4
step on S1002 / 60E1 must give the statistics of a run at half that step.
"""

import math

import numpy as np
import pytest

from raildyn_core.contact.table_load import rotated


def test_angle_sum_is_the_cosine_and_sine_of_the_interpolated_angle():
    # on both sides of the polynomials' range (|dg| <= 0.1 rad) and at the contact angles the tables have
    worst = 0.0
    for g0 in np.linspace(-0.3, 1.3, 33):
        for dg in np.concatenate([np.linspace(-0.3, 0.3, 61), [1e-12, -1e-7, 0.0999999, 0.1000001]]):
            c, s = rotated(math.cos(g0), math.sin(g0), dg, g0 + dg)
            worst = max(worst, abs(c - math.cos(g0 + dg)), abs(s - math.sin(g0 + dg)))
    assert worst < 1e-15  # rounding of the node values and the sum: a few ulp


def _table_run(duration_s: float, seed: int = 1, step_s: float | None = None, speed_kmh: float = 160) -> dict:
    doc = {"speed_kmh": speed_kmh, "track": {"type": "random", "quality": "QN1", "seed": seed}, "models": ["nonlinear"],
           "duration_s": duration_s, "contact_geometry": {}}
    return doc if step_s is None else {**doc, "step_s": step_s}


def _local_step_limits(doc: dict, stride: int) -> tuple[float, np.ndarray]:
    """(the run's step, RK4's stability limit of the model's own Jacobian at every ``stride``-th
    output sample of the run after 2 s), s: central differences of the compiled right-hand side."""
    from raildyn_core.models.nonlinear import rhs_numpy
    from raildyn_core.models.params import N_STATE, mass_diagonal
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.integrate import choose_step, stable_step_limit
    from raildyn_core.simulation.rk4_driver import rk4_chunks
    from raildyn_core.simulation.simulate import excitation, initial_state, prepare

    s = prepare(Scenario.model_validate(doc))
    h, n_sub = choose_step(s.A, s.P, s.dt_out, doc.get("step_s"), T=s.T)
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
    """What integrate.SAFETY is for: the step is chosen from the Jacobian's eigenvalues at rest (at the
    centre and along the table, ``integrate.table_step_limit``), and in motion the creep slopes rise above
    them. On S1002 / 60E1 at 160 km/h the fastest local mode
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


@pytest.mark.parametrize("speed", [180, 220, 260, 280])
def test_automatic_step_at_high_speed_stays_inside_the_models_own_jacobian(speed):
    """From 174 km/h the linear model's limit alone allowed 5 ms on S1002 / 60E1, 0.9-1.0 of the smallest
    limit of the model's own Jacobian along a run (its wheelsets' spin and yaw creep damping at the contact
    jump and before the flange). With the limit along the table the step keeps SAFETY's margin of the
    run's local limits: 2.5 ms against 5.0-6.1 ms (every 3rd sample of 8 s)."""
    h, limits = _local_step_limits(_table_run(8.0, speed_kmh=speed), stride=3)
    assert h <= 0.8 * limits.min()


def test_the_limit_along_the_table_binds_above_the_linear_one():
    """The contact jump 0.2 mm off the centre and the last cells before the flange make the model's
    Jacobian in steady rolling faster than at the centre (the linear model): its RK4 limit is 0.8-0.9 of
    the linear one from 120 to 280 km/h, and the wheelset's own block (``nonlinear.wheelset_jacobian_blocks``) gives the
    whole model's limit at the binding cell (the fast mode is the wheelset's own)."""
    from raildyn_core.contact.table_load import H_DY, H_ONSET_1, H_ONSET_2, H_Y0, HEAD
    from raildyn_core.models.nonlinear import rhs_numpy, wheelset_jacobian_blocks
    from raildyn_core.models.params import N_Q, N_STATE, mass_diagonal, wheelset_index
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.integrate import stable_step_limit, table_step_limit
    from raildyn_core.simulation.simulate import prepare

    for speed in (120, 180, 280):
        s = prepare(Scenario.model_validate(_table_run(1.0, speed_kmh=speed)))
        P, T = s.P, s.T
        flange = math.sqrt(P.k_yr / P.m_w)
        linear = stable_step_limit(np.linalg.eigvals(s.A), (flange,))
        along = table_step_limit(P, T, flange)
        assert 0.7 * linear < along < 0.95 * linear, speed
    # the binding cell at 280 km/h: the whole 38-state Jacobian there, by central differences
    minv = 1.0 / mass_diagonal(P)
    blocks = wheelset_jacobian_blocks(P, T, minv)
    worst = int(np.argmin([stable_step_limit(np.linalg.eigvals(b), (flange,)) for b in blocks]))
    inside = [k for k in range(T.shape[1] - 1)
              if T[HEAD, H_ONSET_2] < T[HEAD, H_Y0] + (k + 0.5) * T[HEAD, H_DY] < T[HEAD, H_ONSET_1]]
    d = T[HEAD, H_Y0] + (inside[worst] + 0.5) * T[HEAD, H_DY]
    x = np.zeros(N_STATE)
    x[wheelset_index(0)] = d
    r_mean = np.mean([np.interp(d, T[HEAD, H_Y0] + T[HEAD, H_DY] * np.arange(T.shape[1]), T[i]) for i in (0, 1)])
    x[2 * N_Q] = -(r_mean - P.r_w) / P.r_w * P.V / P.r_w
    J = np.empty((N_STATE, N_STATE))
    z = np.zeros(4)
    for col in range(N_STATE):
        e = 1e-7 * max(1e-3, abs(x[col]))
        xp, xm = x.copy(), x.copy()
        xp[col] += e
        xm[col] -= e
        J[:, col] = (rhs_numpy(xp, z, z, z, P, minv, T)[0] - rhs_numpy(xm, z, z, z, P, minv, T)[0]) / (2 * e)
    assert stable_step_limit(np.linalg.eigvals(J), (flange,)) == pytest.approx(along, rel=0.01)


def test_the_cone_keeps_the_linear_models_step():
    """The paper's cone has no table (its geometry is the centre's everywhere): its step is the linear one's."""
    from raildyn_core.contact.table_kernel import PAPER
    from raildyn_core.models.linear import state_space
    from raildyn_core.models.params import pack
    from raildyn_core.simulation.integrate import choose_step
    from raildyn_core.vehicle import DEFAULT_VEHICLE

    for v in (60, 160, 280):
        P = pack(DEFAULT_VEHICLE, v / 3.6)
        A = state_space(P)[0]
        assert choose_step(A, P, 0.005, None, T=PAPER) == choose_step(A, P, 0.005, None)


@pytest.mark.parametrize("speed", [260, 280])
def test_high_speed_runs_that_lost_a_wheel_at_5_ms_run_through(speed):
    """60 s of QN1 seed 1 on S1002 / 60E1 stopped with WheelLiftError at 43 s (260 km/h) and 22 s (280 km/h)
    at the former automatic 5 ms step; at the step the limit along the table gives they run through."""
    from raildyn_core.errors import WheelLiftError
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import simulate

    m = simulate(Scenario.model_validate(_table_run(60.0, speed_kmh=speed))).result.models["nonlinear"]
    assert m.step_s == 0.0025
    with pytest.raises(WheelLiftError):  # the same run at 5 ms: what the automatic step gave before
        simulate(Scenario.model_validate(_table_run(60.0, speed_kmh=speed, step_s=0.005)))


def test_180_kmh_statistics_against_half_the_step():
    """At 180 km/h the former automatic 5 ms step put the largest creepage 18 % off a run at 1.25 ms. At the
    automatic 2.5 ms the acceleration maxima are within 0.4 % of it, their RMS within 3 % and the largest
    creepage within 7.8 % (30 s of the track: 5 %), while the runs at 1.25 and 0.625 ms agree to 0.4 %:
    what is left is RK4's accuracy where the right-hand side changes slope within a step (the contact
    crossing the jump 0.2 mm off the centre, which excites the wheelset's spin mode), not its stability."""
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import simulate

    def stats(doc):
        m = simulate(Scenario.model_validate(doc)).result.models["nonlinear"]
        acc = [m.acceleration[p].max for p in ("centre", "front", "rear")] + \
              [m.acceleration[p].rms for p in ("centre", "front", "rear")]
        return np.array(acc), m.creepage.max, m.step_s

    acc, creep, h = stats(_table_run(60.0, speed_kmh=180))
    assert h == 0.0025
    acc_half, creep_half, _ = stats(_table_run(60.0, speed_kmh=180, step_s=h / 2))
    acc_5, creep_5, _ = stats(_table_run(60.0, speed_kmh=180, step_s=0.005))
    assert np.abs(acc / acc_half - 1).max() < 0.04
    assert abs(creep / creep_half - 1) < 0.1
    assert abs(creep / creep_half - 1) < 0.6 * abs(creep_5 / creep_half - 1)


def test_a_failure_at_the_automatic_step_is_run_again_at_half_the_step():
    """At 250 Hz the automatic step at 280 km/h on S1002 / 60E1 is 4 ms, and 40 s of QN1 seed 1 lose a wheel
    at 8.4 s at it (the hunting vehicle's Jacobian on its way into flange contact has RK4 limits down to 4.4 ms: 0.6 of
    the limit in steady rolling along the table). The failure is RK4's, not the model's: the whole run is
    done again at 2 ms, which runs through, and the result is that run's, step and all."""
    from raildyn_core.errors import WheelLiftError
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import simulate

    doc = {**_table_run(40.0, speed_kmh=280), "sample_rate_hz": 250}
    with pytest.raises(WheelLiftError, match=r"t = 8\.\d+ s"):  # 4 ms, kept as a user's step
        simulate(Scenario.model_validate({**doc, "step_s": 0.004}))
    auto = simulate(Scenario.model_validate(doc)).result.models["nonlinear"]
    half = simulate(Scenario.model_validate({**doc, "step_s": 0.002})).result.models["nonlinear"]
    assert auto.step_s == half.step_s == 0.002
    assert auto.creepage.max == half.creepage.max
    assert [p.rms for p in auto.acceleration.values()] == [p.rms for p in half.acceleration.values()]


def test_a_failure_that_stays_at_a_quarter_of_the_step_is_the_models():
    # a 25 mm isolated defect at 200 km/h unloads a wheel within 0.3 s, at every step (tests/test_simulate.py)
    from raildyn_core.errors import WheelLiftError
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import simulate

    doc = {"speed_kmh": 200, "track": {"type": "isolated", "amplitude_mm": 25.0}, "models": ["nonlinear"],
           "duration_s": 2, "sample_rate_hz": 100}
    with pytest.raises(WheelLiftError) as e:
        simulate(Scenario.model_validate(doc))
    assert "also at 1/4 of the automatic step" in str(e.value) and 0.1 < e.value.t_s < 0.3
    with pytest.raises(WheelLiftError) as user:  # a user's step is not refined, and says nothing of it
        simulate(Scenario.model_validate({**doc, "step_s": 0.005}))
    assert "automatic step" not in str(user.value)


def test_a_step_outside_safetys_margin_of_the_jacobian_along_the_run_is_refused_and_the_run_done_again():
    """At 300 Hz the automatic step at 280 km/h on S1002 / 60E1 starts at 3.33 ms (0.45 of the limit in
    steady rolling along the table), and 40 s of QN1 seed 1 ran through at it with the carbody centre's
    RMS 0.17 m/s2 against 0.24-0.27 at 0.8-2.5 ms: the hunting wheelsets' Jacobian on that run, on their
    way into flange contact, has RK4 limits below 3.33 ms / SAFETY. The check along the run (the
    wheelsets' Jacobian blocks every 0.2 s) sends it back to 1.67 ms, which keeps SAFETY's margin of the
    whole Jacobian along its own run; at 160 km/h the check keeps 3.33 ms."""
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.integrate import SAFETY
    from raildyn_core.simulation.simulate import simulate

    doc = {**_table_run(40.0, speed_kmh=280), "sample_rate_hz": 300}
    m = simulate(Scenario.model_validate(doc)).result.models["nonlinear"]
    assert m.step_s == pytest.approx(1 / 600)
    _, refused = _local_step_limits({**doc, "step_s": 1 / 300}, stride=15)  # every 0.05 s, after 2 s
    assert 1 / 300 > SAFETY * refused.min()
    _, kept = _local_step_limits({**doc, "step_s": 1 / 600}, stride=15)
    assert m.step_s <= SAFETY * kept.min()
    slow = simulate(Scenario.model_validate({**doc, "speed_kmh": 160})).result.models["nonlinear"]
    assert slow.step_s == pytest.approx(1 / 300)


def test_the_check_along_the_run_sees_what_the_whole_jacobian_sees():
    # the check's wheelset blocks (one pair of right-hand sides a column for all four; the bogies' and the
    # carbody's coupling left out) against the whole 38 x 38 Jacobian at the same samples: the smallest
    # RK4 limit of the blocks is 0.95-1.2 of the whole one's (per sample 0.96-1.18 along 40 s; 8 % above it here)
    from raildyn_core.models.nonlinear import wheelset_jacobians_along
    from raildyn_core.models.params import mass_diagonal
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.integrate import stable_step_limit
    from raildyn_core.simulation.rk4_driver import rk4_chunks
    from raildyn_core.simulation.simulate import excitation, initial_state, prepare

    doc = {**_table_run(12.0, speed_kmh=280), "step_s": 0.00125}
    s = prepare(Scenario.model_validate(doc))
    (c,) = rk4_chunks(initial_state(s), 0.00125, 4, s.n_out, s.dt_out, s.P, lambda t: excitation(s, t), chunk=s.n_out,
                      T=s.T)
    k = int(round(2.0 / s.dt_out))  # from 2 s on, every 10th sample, as _local_step_limits
    X = np.ascontiguousarray(c.state[:, k:])
    Z, Zd, Zdd = (np.ascontiguousarray(c.at_samples(a)[:, k:]) for a in (c.Z, c.Zd, c.Zdd))
    B = wheelset_jacobians_along(X, Z, Zd, Zdd, np.ascontiguousarray(c.loads[:, k:]), 10, s.P, s.T,
                                 1.0 / mass_diagonal(s.P))
    blocks = stable_step_limit(np.linalg.eigvals(B.reshape(-1, 5, 5)).ravel())
    _, whole = _local_step_limits(doc, stride=10)
    assert B.shape[0] == whole.size
    assert 0.95 <= blocks / whole.min() < 1.2
