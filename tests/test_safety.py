"""Wheel-rail forces Y, Q of both models and the EN 14363 summary: physics that must hold."""

import io
import math

import numpy as np
import pytest

from raildyn_core.contact.geometry import creepages
from raildyn_core.contact.polach import creep_forces
from raildyn_core.models.linear import kalker_constants
from raildyn_core.models.params import (
    A0,
    B0,
    C11,
    C22,
    C23,
    E_W,
    G_MOD,
    GAMMA_E,
    GAMMA_W,
    LAM,
    MU,
    Q_W,
    R_W,
    SPEED,
    pack,
)
from raildyn_core.post.safety import (
    Y_Q_LIMIT,
    safety_summary,
    sliding_mean,
    sum_y_limit_kn,
    wheel_label,
    window_samples,
)
from raildyn_core.post.timeseries import TimeSeries
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate
from raildyn_core.vehicle import DEFAULT_VEHICLE, contact_constants

MODELS = ["linear", "nonlinear"]


def _run(model, track, speed_kmh=150.0, duration_s=4.0):
    sc = Scenario(speed_kmh=speed_kmh, track=track, models=[model], duration_s=duration_s)
    sim = simulate(sc)
    return sim.timeseries[model], sim.result.models[model]


def _measured(sign):
    rng = np.random.default_rng(3)
    x = np.arange(0.0, 300.0, 0.5)
    zeta = sign * np.convolve(rng.normal(size=x.size), np.ones(30) / 30, mode="same") * 6.0
    return {"type": "measured", "x_m": x.tolist(), "zeta_mm": zeta.tolist()}


def _static_quotient(model):
    """Y / Q of the right wheel at rest, computed here from the contact laws, not by the run.

    The rail's force on a centred conical wheel is its normal force, whose lateral component gives
    Y / Q = -tan(gamma) on the right wheel, plus the creep force of the static spin creepage
    (40) -gamma / r_w of a conical tread, which pushes the other way: Kalker's chi_s = 0.79 here, so the
    spin force takes 79 % of the normal-force part off in the linear model, Polach's law a similar share.
    """
    v = DEFAULT_VEHICLE
    P = pack(v, 150 / 3.6, contact_constants(v))
    g = P[GAMMA_W]
    if model == "linear":  # small angles, T_y = -Q_w chi_s nu_s (39), nu_s = -gamma_w (40)
        return -g * (1.0 - kalker_constants(P)[2])
    nx1, _, ny, ns1, _ = creepages(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, g, g, P[SPEED], P[R_W], P[E_W], P[GAMMA_E], P[LAM])
    # the normal load N solves the vertical balance (11): T sin(gamma) + N cos(gamma) = Q_w; the
    # contact ellipse of load N has the semi-axes of Q_w times (N / Q_w)^(1/3) (Hertz)
    N = P[Q_W]
    for _ in range(50):
        f = (N / P[Q_W]) ** (1.0 / 3.0)
        _, T = creep_forces(N, P[A0] * f, P[B0] * f, nx1, ny, ns1, P[MU], P[G_MOD], P[C11], P[C22], P[C23])
        N = (P[Q_W] - T * math.sin(g)) / math.cos(g)
    Y = T * math.cos(g) - N * math.sin(g)  # (14), wheel 1
    return Y / P[Q_W]


@pytest.mark.parametrize("model", MODELS)
def test_at_rest_each_wheel_carries_its_static_load_and_the_forces_cancel(model):
    ts, res = _run(model, {"type": "harmonic", "amplitude_mm": 0.0, "wavelength_m": 50.0}, duration_s=2.0)
    q0 = contact_constants(DEFAULT_VEHICLE).Q_w
    np.testing.assert_allclose(ts.wheel_q_n, q0, rtol=1e-6)
    right, left = ts.wheel_y_n[0::2], ts.wheel_y_n[1::2]
    np.testing.assert_allclose(right / ts.wheel_q_n[0::2], _static_quotient(model), rtol=1e-6)
    np.testing.assert_allclose(left, -right, atol=1e-9 * q0)  # opposite on the two wheels
    assert np.all(right < 0)  # the rail pushes each wheel toward the track centre (y > 0 to the right)
    assert res.safety.sum_y_kn.max < 1e-9 * q0
    assert res.safety.q_kn.min == pytest.approx(q0 / 1e3, rel=1e-6)
    assert res.safety.within_limits


def test_static_quotients_of_the_two_models_agree():
    # Kalker's linear spin force against Polach's at the same static spin: the linearisation drops
    # Polach's reduction of the creep slope (models/linear.py), a few percent at rest
    assert _static_quotient("linear") == pytest.approx(_static_quotient("nonlinear"), rel=0.05)


@pytest.mark.parametrize("model", MODELS)
def test_mirrored_track_mirrors_right_and_left(model):
    a, ra = _run(model, _measured(+1.0), speed_kmh=120.0, duration_s=5.0)
    b, rb = _run(model, _measured(-1.0), speed_kmh=120.0, duration_s=5.0)
    q0 = contact_constants(DEFAULT_VEHICLE).Q_w
    assert np.ptp(a.wheel_q_n) > 1e-3 * q0  # the track does move the loads
    np.testing.assert_allclose(b.wheel_y_n[0::2], -a.wheel_y_n[1::2], atol=1e-7 * q0)
    np.testing.assert_allclose(b.wheel_y_n[1::2], -a.wheel_y_n[0::2], atol=1e-7 * q0)
    np.testing.assert_allclose(b.wheel_q_n[0::2], a.wheel_q_n[1::2], atol=1e-7 * q0)
    assert rb.safety.y_q.max == pytest.approx(ra.safety.y_q.max, rel=1e-6)
    side = {"right": "left", "left": "right"}
    w, s = ra.safety.y_q.wheel.rsplit(" ", 1)
    assert rb.safety.y_q.wheel == f"{w} {side[s]}"


def test_models_forces_agree_at_a_tenth_of_a_millimetre():
    """At 0.1 mm both models respond linearly; what still separates their forces is what the
    linearisation leaves out (models/linear.py): Polach's spin force at rest against Kalker's (3.4 % of
    the static Y, test above), and in the load transfer Q - Q0 the wheelset roll inertia J_xw phi_w'',
    which grows with the frequency squared (4.6 % at this 0.78 Hz, 12 % at 1.85 Hz, measured). Tolerances:
    5 % on Y and sum Y, 6 % on Q - Q0, each of the largest non-linear value."""
    track = {"type": "harmonic", "amplitude_mm": 0.1, "wavelength_m": 71.22}
    sc = Scenario(speed_kmh=200.0, track=track, duration_s=10.0)
    runs = {m: simulate(sc.model_copy(update={"models": [m]})).timeseries[m] for m in MODELS}
    lin, non = runs["linear"], runs["nonlinear"]
    w = lin.t_s >= 5.0
    q0 = contact_constants(DEFAULT_VEHICLE).Q_w
    for j in range(8):
        yl, yn = lin.wheel_y_n[j, w], non.wheel_y_n[j, w]
        assert np.abs(yl - yn).max() < 0.05 * np.abs(yn).max()
        dql, dqn = lin.wheel_q_n[j, w] - q0, non.wheel_q_n[j, w] - q0
        assert np.abs(dqn).max() > 5.0  # N: a real load transfer, not rounding
        assert np.abs(dql - dqn).max() < 0.06 * np.abs(dqn).max()
    sl = lin.wheel_y_n[0::2, w] + lin.wheel_y_n[1::2, w]
    sn = non.wheel_y_n[0::2, w] + non.wheel_y_n[1::2, w]
    assert np.abs(sn).max() > 10.0
    assert np.abs(sl - sn).max() < 0.05 * np.abs(sn).max()


def test_sliding_mean_of_a_hand_made_signal():
    assert window_samples(20.0, 100.0) == 10  # 2 m at 20 m/s is 0.1 s: 10 samples at 100 Hz
    x = np.zeros(40)
    x[10:15] = 1.0  # a 5-sample pulse: half of any 10-sample window at most
    m = sliding_mean(x, 10)
    assert m.shape == (31,)
    assert m.max() == pytest.approx(0.5)
    # window k covers samples k..k+9: it meets the pulse from k = 1 and holds all of it for k = 5..10
    np.testing.assert_allclose(m[[0, 1, 5, 10, 11, 15]], [0.0, 0.1, 0.5, 0.5, 0.4, 0.0], atol=1e-12)
    ramp = np.arange(20.0)
    np.testing.assert_allclose(sliding_mean(ramp, 4), np.arange(17) + 1.5)  # mean of 4 consecutive
    assert sliding_mean(np.ones(3), 10).tolist() == [1.0]  # shorter than the window: its mean


def test_summary_of_hand_made_forces_against_the_en14363_limits():
    q0 = 57_633.75
    assert sum_y_limit_kn(q0) == pytest.approx(10.0 + 2 * 57.63375 / 3.0)  # 48.4 kN
    n, V, fs = 200, 20.0, 100.0  # window 10 samples
    Y = np.zeros((8, n))
    Q = np.full((8, n), q0)
    Y[5, 50:55] = 0.9 * q0  # wheelset 3 left: Y/Q 0.9 over half a window
    s = safety_summary(Y, Q, V, fs, q0)
    assert s["y_q"]["max"] == pytest.approx(0.9) and s["y_q"]["wheel"] == "wheelset 3 left"
    assert s["y_q"]["max_sliding_mean"] == pytest.approx(0.45)
    assert s["sum_y_kn"]["wheelset"] == 3 and s["sum_y_kn"]["max"] == pytest.approx(0.9 * q0 / 1e3)
    # raw Y/Q over 0.8 and sum Y 51.9 kN over 48.4 kN; the 2 m means (0.45, 25.9 kN) are not
    assert s["within_limits"] and not s["within_limits_raw"]
    Y[5, 50:70] = 0.9 * q0  # now longer than 2 m
    s = safety_summary(Y, Q, V, fs, q0)
    assert s["y_q"]["max_sliding_mean"] == pytest.approx(0.9)
    assert 0.9 > Y_Q_LIMIT and not s["within_limits"]
    assert wheel_label(0) == "wheelset 1 right" and wheel_label(7) == "wheelset 4 left"


@pytest.mark.parametrize("n", [5, 1000])  # shorter than the 10-sample window, and many windows
def test_compiled_summary_equals_its_numpy_form(n):
    # the one-pass kernel against the definitions written out with sliding_mean (the former code path)
    rng = np.random.default_rng(7)
    q0 = 57_633.75
    Y = rng.normal(0.0, 2e4, (8, n))
    Q = q0 + rng.normal(0.0, 2e4, (8, n))
    Q[3, n // 2] = -5.0  # an unloaded wheel: Q taken as 1 N
    s = safety_summary(Y, Q, 20.0, 100.0, q0)
    quotient = Y / np.maximum(Q, 1.0)
    sum_y = (Y[0::2] + Y[1::2]) / 1e3
    q_m = sliding_mean(Q / 1e3, 10)
    np.testing.assert_allclose(s["y_q"]["per_wheel_max"], np.abs(quotient).max(axis=1), rtol=1e-12)
    assert s["y_q"]["max_sliding_mean"] == pytest.approx(np.abs(sliding_mean(quotient, 10)).max(), rel=1e-9)
    np.testing.assert_allclose(s["sum_y_kn"]["per_wheelset_max"], np.abs(sum_y).max(axis=1), rtol=1e-12)
    assert s["sum_y_kn"]["max_sliding_mean"] == pytest.approx(np.abs(sliding_mean(sum_y, 10)).max(), rel=1e-9)
    assert s["q_kn"]["min"] == pytest.approx(Q.min() / 1e3, rel=1e-12)
    assert s["q_kn"]["max"] == pytest.approx(Q.max() / 1e3, rel=1e-12)
    assert s["q_kn"]["min_sliding_mean"] == pytest.approx(q_m.min(), rel=1e-9)
    assert s["q_kn"]["max_sliding_mean"] == pytest.approx(q_m.max(), rel=1e-9)


def test_forces_survive_the_npz_round_trip_and_old_series_still_load():
    ts, _ = _run("linear", {"type": "isolated", "amplitude_mm": 2.0}, duration_s=2.0)
    back = TimeSeries.from_npz_bytes(ts.to_npz_bytes())
    np.testing.assert_array_equal(back.wheel_y_n, ts.wheel_y_n)
    assert "y_w1_right_kn" in back.columns() and "q_w4_left_kn" in back.columns()
    old = TimeSeries(ts.t_s, ts.acc, ts.creepage, ts.zeta_mm, ts.y_rel_mm, ts.flange_force_n)
    assert TimeSeries.from_npz_bytes(old.to_npz_bytes()).wheel_y_n is None
    # series stored compressed by 0.2.0's first builds (numpy.savez_compressed) load the same
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: getattr(ts, k) for k in ts.__dataclass_fields__ if getattr(ts, k) is not None})
    compressed = TimeSeries.from_npz_bytes(buf.getvalue())
    for k in ts.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(compressed, k), getattr(ts, k))


def test_safety_reaches_the_batch_table_and_the_report():
    from app.table import row
    from raildyn_core.report.batch import batch_report_html

    sc = Scenario(speed_kmh=100.0, track={"type": "isolated", "amplitude_mm": 6.0}, models=["nonlinear"])
    res = simulate(sc).result
    s = res.models["nonlinear"].safety
    r = row(0, "0" * 32, "finished", sc.model_dump(mode="json"), res.model_dump(mode="json"))
    assert r["nonlinear_y_q_max"] == s.y_q.max and r["nonlinear_y_q_max_2m"] == s.y_q.max_sliding_mean
    assert r["nonlinear_sum_y_limit_kn"] == pytest.approx(48.42, abs=0.01) and r["linear_y_q_max"] is None
    assert s.y_q.max > s.y_q.max_sliding_mean  # the flange contact is a spike shorter than 2 m
    for doc in ({"scenario": sc, "result": res}, r):  # nested result and flat table row
        page = batch_report_html([doc], "safety")
        assert "Running safety (EN 14363)" in page and f"{s.y_q.max:.3f}" in page


@pytest.mark.parametrize("track", [_measured(+1.0), {"type": "isolated", "amplitude_mm": 8.0}],
                         ids=["measured", "flange"])
def test_wheel_forces_of_the_run_equal_their_rebuild_from_state_and_loads(track):
    """The non-linear run takes Y and Q from the normal-load iteration itself: the last iteration's creep
    forces at the final loads, which differ from the loads those forces were computed at by less than
    TOL Q_w. A creep force (at most mu N) changes by at most about its own size times the relative load
    change, so the rebuild (creep forces recomputed at the final loads, safety.nonlinear_wheel_forces)
    agrees to mu TOL Q_w; the normal-force parts are the same numbers."""
    from raildyn_core.contact.normal_load import TOL
    from raildyn_core.post.safety import nonlinear_wheel_forces
    from raildyn_core.simulation.integrate import choose_step
    from raildyn_core.simulation.rk4_driver import rk4_chunks
    from raildyn_core.simulation.simulate import excitation, initial_state, prepare

    s = prepare(Scenario(speed_kmh=100.0, track=track, models=["nonlinear"], duration_s=4.0))
    h, n_sub = choose_step(s.A, s.P, s.dt_out, None)
    q0 = contact_constants(DEFAULT_VEHICLE).Q_w
    flange = 0.0
    for c in rk4_chunks(initial_state(s), h, n_sub, s.n_out, s.dt_out, s.P, lambda t: excitation(s, t)):
        assert c.status == 0
        Y, Q = nonlinear_wheel_forces(c.state, c.at_samples(c.Z), c.at_samples(c.Zd), c.loads, s.P)
        assert np.abs(Y).max() > 1e-3 * q0  # real lateral forces, not zeros
        atol = s.P.mu * TOL * q0
        np.testing.assert_allclose(c.wheel_y, Y, rtol=0, atol=atol)
        np.testing.assert_allclose(c.wheel_q, Q, rtol=0, atol=atol)
        flange = max(flange, float(np.abs(c.yflange).max()))
    if track["type"] == "isolated":
        assert flange > 0.0  # this case runs into the flange, whose force goes to one wheel
