"""The fast paths give the numbers of the reference paths they replace.

Linear model: the modal march against the original-coordinate march of the same exact discretisation
(same numbers up to rounding: 1e-6 relative is asserted, 1e-9 is typical), the harmonic closed form
against a fine-step march (the closed form has no first-order hold of the input; 1e-4 relative).
"""

import numpy as np
import pytest

from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation import linear_response as lr
from raildyn_core.simulation.simulate import (
    excitation,
    harmonic_steady_state,
    initial_state,
    linear_inputs,
    prepare,
    simulate,
)


def _measured():
    rng = np.random.default_rng(3)
    x = np.arange(0.0, 600.0, 0.5)
    zeta = np.convolve(rng.normal(size=x.size), np.ones(30) / 30, mode="same") * 6.0
    return {"type": "measured", "x_m": x.tolist(), "zeta_mm": zeta.tolist()}


def _setup(track, speed=160, duration=20, rate=200.0):
    return prepare(Scenario(speed_kmh=speed, track=track, models=["linear"], duration_s=duration,
                            sample_rate_hz=rate))


def _assert_rows_agree(Y, Y_ref, rtol):
    """Every row's maximum |y| and RMS within rtol; and the whole series within rtol of the row's peak."""
    peak = np.abs(Y_ref).max(axis=1)
    live = peak > 1e-12 * peak.max()
    for f in (lambda a: np.abs(a).max(axis=1), lambda a: np.sqrt(np.mean(a ** 2, axis=1))):
        a, b = f(Y)[live], f(Y_ref)[live]
        np.testing.assert_allclose(a, b, rtol=rtol, atol=0)
    assert np.all(np.abs(Y - Y_ref)[live] <= rtol * peak[live, None])


@pytest.mark.parametrize("track", [{"type": "random", "quality": "QN1", "seed": 2},
                                   {"type": "isolated", "amplitude_mm": 4.0}, _measured()],
                         ids=["random", "isolated", "measured"])
@pytest.mark.parametrize("rate", [200.0, 90.0])  # one and three steps per sample
def test_modal_march_equals_the_original_coordinate_march(track, rate):
    s = _setup(track, rate=rate)
    lin = lr.linear_system(s.P, s.dt_out)
    assert lin.modal

    def exc(t):
        return excitation(s, t)

    Y, U = lr.march(lin, exc, initial_state(s), s.n_out, s.dt_out)
    Y_ref, U_ref = lr.reference_march(lin, exc, initial_state(s), s.n_out, s.dt_out)
    np.testing.assert_array_equal(U, U_ref)
    _assert_rows_agree(Y, Y_ref, 1e-6)
    # the input rows written by the track itself (run_linear's route, compiled for the random track) are
    # the excitation's own numbers: the same operations in the same order
    Y_in, U_in = lr.march(lin, exc, initial_state(s), s.n_out, s.dt_out, inputs=linear_inputs(s))
    np.testing.assert_array_equal(U_in, U)
    np.testing.assert_array_equal(Y_in, Y)


def test_right_wheel_forces_from_the_left_ones_equal_their_own_rows():
    # Y_2 - Y_1 and Q_1 + Q_2 are constants of the linear model: the march computes the right wheels'
    # force rows as +-left + constant; with the shortcut switched off every row is its own product
    import dataclasses

    s = _setup({"type": "random", "quality": "QN2", "seed": 4}, duration=12)
    lin = lr.linear_system(s.P, s.dt_out)
    assert lin.pairs is not None
    first, sign, _ = lin.pairs
    assert lin.slices["wheel_force"] == slice(first, first + 16)
    np.testing.assert_array_equal(sign, [1.0] * 4 + [-1.0] * 4)  # Y rows follow the left wheel, Q rows mirror it

    def exc(t):
        return excitation(s, t)

    Y, _ = lr.march(lin, exc, initial_state(s), s.n_out, s.dt_out)
    Y_full, _ = lr.march(dataclasses.replace(lin, pairs=None), exc, initial_state(s), s.n_out, s.dt_out)
    _assert_rows_agree(Y, Y_full, 1e-12)  # BLAS may sum a row in another order in a product of other shape


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_march_in_original_coordinates_when_the_eigenbasis_is_refused(monkeypatch):
    s = _setup({"type": "random", "quality": "QN2", "seed": 5}, duration=10)

    def exc(t):
        return excitation(s, t)

    modal = lr.linear_system(s.P, s.dt_out)
    monkeypatch.setattr(lr, "MAX_CONDITION", 0.0)
    lr._system.cache_clear()
    try:
        dense = lr.linear_system(s.P, s.dt_out)
        assert not dense.modal
        Y_d, _ = lr.march(dense, exc, initial_state(s), s.n_out, s.dt_out)
    finally:
        lr._system.cache_clear()
    Y_m, _ = lr.march(modal, exc, initial_state(s), s.n_out, s.dt_out)
    _assert_rows_agree(Y_m, Y_d, 1e-6)


@pytest.mark.parametrize("speed,freq", [(100, 0.46), (200, 1.21), (160, 4.0)])
def test_harmonic_closed_form_equals_a_fine_step_march(speed, freq):
    s = _setup({"type": "harmonic", "amplitude_mm": 1.0, "frequency_hz": freq}, speed=speed, duration=12)
    lin = lr.linear_system(s.P, s.dt_out)

    def exc(t):
        return excitation(s, t)

    omega, x_hat = harmonic_steady_state(s)
    Y, U = lr.harmonic(lin, exc, omega, x_hat, s.n_out, s.dt_out)
    # 0.25 ms steps: the first-order hold's own error, (omega h)^2 / 12, is below 1e-6 at 4 Hz
    Y_ref, U_ref = lr.reference_march(lin, exc, initial_state(s), s.n_out, s.dt_out, h_max=2.5e-4)
    np.testing.assert_allclose(U, U_ref, rtol=0, atol=1e-15)
    _assert_rows_agree(Y, Y_ref, 1e-4)


def test_simulate_uses_the_fast_paths_and_reports_the_reference_numbers():
    """A whole linear run: maxima and RMS of the result document against the reference march."""
    sc = Scenario(speed_kmh=160, track={"type": "random", "quality": "QN1", "seed": 1}, models=["linear"],
                  duration_s=20)
    res = simulate(sc).result.models["linear"]
    s = prepare(sc)
    lin = lr.linear_system(s.P, s.dt_out)
    Y_ref, _ = lr.reference_march(lin, lambda t: excitation(s, t), initial_state(s), s.n_out, s.dt_out)
    acc = Y_ref[lin.slices["acc"]]
    for i, p in enumerate(("centre", "front", "rear")):
        assert res.acceleration[p].max == pytest.approx(np.abs(acc[i]).max(), rel=1e-6)
        assert res.acceleration[p].rms == pytest.approx(np.sqrt(np.mean(acc[i] ** 2)), rel=1e-6)
    nu = Y_ref[lin.slices["creepage"]]
    creep = max(np.hypot(nu[3 * j + k], nu[3 * j + 2]).max() for j in range(4) for k in (0, 1))
    assert res.creepage.max == pytest.approx(creep, rel=1e-6)


def test_contact_creepages_are_the_norm_of_each_contacts_components():
    nu = np.random.default_rng(5).normal(size=(12, 1001)) * 1e-3
    out = np.empty((8, 1001))
    lr.contact_creepages_into(nu, out)
    for j in range(4):
        for k in (0, 1):  # contact 2j + k: wheelset j's wheel k, with the wheelset's nu_y
            np.testing.assert_allclose(out[2 * j + k], np.hypot(nu[3 * j + k], nu[3 * j + 2]), rtol=4e-16, atol=0)


def test_linear_system_is_built_once_per_vehicle_speed_and_step():
    a = _setup({"type": "isolated", "amplitude_mm": 1.0}, speed=120)
    b = _setup({"type": "random", "quality": "QN2"}, speed=120)
    c = _setup({"type": "isolated", "amplitude_mm": 1.0}, speed=121)
    assert lr.linear_system(a.P, a.dt_out) is lr.linear_system(b.P, b.dt_out)
    assert lr.linear_system(a.P, a.dt_out) is not lr.linear_system(c.P, c.dt_out)
    assert lr.linear_system(a.P, a.dt_out) is not lr.linear_system(a.P, a.dt_out / 2)
    with pytest.raises(ValueError):  # the cached arrays are shared: they refuse writes
        lr.linear_system(a.P, a.dt_out).A[0, 0] = 1.0


def test_output_rows_are_the_functions_they_stand_for():
    """The creepage rows reproduce linear_creepages at a random state and input."""
    from raildyn_core.models import linear
    from raildyn_core.models.params import N_Q

    s = _setup({"type": "isolated", "amplitude_mm": 1.0})
    rng = np.random.default_rng(0)
    x, u = rng.normal(size=38) * 1e-3, rng.normal(size=8) * 1e-3
    C, D = linear.creepage_rows(s.P)
    y = C @ x + D @ u
    for j in range(4):
        w = 9 + 2 * j
        ref = linear.linear_creepages(x[w] - u[j], x[N_Q + w], x[w + 1], x[N_Q + w + 1], x[2 * N_Q + j], u[4 + j],
                                      s.P)
        np.testing.assert_allclose(y[3 * j:3 * j + 3], ref, rtol=1e-12, atol=1e-18)


def test_numba_cache_directory_follows_every_kernel_source(tmp_path, monkeypatch):
    """An edit of any kernel file (not only the calling function's own) must start a fresh cache; a
    process started from this one must land in the same directory, not one nested below it."""
    import os

    import numba.core.config

    from raildyn_core import _kernel_cache as kc

    monkeypatch.setattr(numba.core.config, "CACHE_DIR", numba.core.config.CACHE_DIR)  # restored after
    src = tmp_path / "kernel.py"
    src.write_text("x = 1\n")
    monkeypatch.setattr(kc, "KERNEL_SOURCES", kc.KERNEL_SOURCES + (str(src),))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv(kc._BASE_ENV, raising=False)
    first = kc.configure()
    assert kc.configure() == first == os.environ["NUMBA_CACHE_DIR"]  # a child process sees the same
    assert os.path.dirname(first) == str(tmp_path / "cache")
    src.write_text("x = 2\n")
    assert kc.configure() != first


def test_every_module_with_a_compiled_kernel_keys_the_cache():
    # a kernel file missing from KERNEL_SOURCES would load stale machine code after an edit of it
    import re
    from pathlib import Path

    import raildyn_core
    from raildyn_core import _kernel_cache as kc

    root = Path(raildyn_core.__file__).parent
    decorator = re.compile(r"^@(njit|register_jitable)\b", re.MULTILINE)
    with_kernels = {f.relative_to(root).as_posix() for f in root.rglob("*.py") if decorator.search(f.read_text())}
    assert "track/hermite.py" in with_kernels  # the scan finds kernels
    assert with_kernels <= set(kc.KERNEL_SOURCES), sorted(with_kernels - set(kc.KERNEL_SOURCES))


@pytest.mark.parametrize("track,speed", [({"type": "random", "quality": "QN2", "seed": 4}, 200),
                                         ({"type": "isolated", "amplitude_mm": 6.0}, 200),
                                         ({"type": "random", "quality": "QN1", "seed": 1}, 60)],
                         ids=["random-200", "isolated-flange", "random-60-substeps"])
@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_load_prediction_between_rk4_stages_leaves_the_run_unchanged(track, speed):
    """The k2/k4 stages start the normal-load iteration from extrapolated loads: the iteration ends at
    the same loads to its tolerance TOL (relative), so every output agrees with the run started from the
    last stage's to about TOL relative (0.25 TOL measured), except the wheelsets' sliding speeds: small
    states driven by the longitudinal creep forces alone, which feel the loads' tolerance most (9 TOL)."""
    from raildyn_core.contact.normal_load import TOL
    from raildyn_core.models.params import N_Q, N_STATE, mass_diagonal
    from raildyn_core.simulation.integrate import choose_step, rk4_run

    s = prepare(Scenario(speed_kmh=speed, track=track, models=["nonlinear"], duration_s=8))
    h, n_sub = choose_step(s.A, s.P, s.dt_out, None)
    n = s.n_out
    t = np.arange(2 * n * n_sub + 1) / (2 * n_sub) * s.dt_out
    Z, Zd, Zdd = (np.ascontiguousarray(a) for a in excitation(s, t))
    runs = []
    for predict in (True, False):
        outs = [np.empty((k, n)) for k in (3, 8, 4, 4, N_STATE, 8, 8, 8)]
        st, _ = rk4_run(np.zeros(N_STATE), h, n_sub, n, Z, Zd, Zdd, s.P, 1.0 / mass_diagonal(s.P), *outs,
                        predict=predict)
        assert st == 0
        runs.append(outs)
    for fast, ref in zip(*runs, strict=True):
        peak = np.abs(ref).max(axis=1, keepdims=True)
        bound = np.full_like(peak, TOL)
        if ref.shape[0] == N_STATE:
            bound[2 * N_Q:] = 10 * TOL  # the sliding speeds
        assert np.all(np.abs(fast - ref) <= bound * peak + 1e-300)


@pytest.mark.parametrize("onset", [12.0, 10.24, 19.995], ids=["mid-chunk", "chunk-start", "last-sample"])
def test_a_non_finite_input_fails_the_linear_march_with_its_kind_and_time(onset):
    from raildyn_core.errors import NonFiniteError

    s = _setup({"type": "random", "quality": "QN1", "seed": 2}, duration=20)
    lin = lr.linear_system(s.P, s.dt_out)
    assert lr._chunk(lin.n_sub) * s.dt_out == pytest.approx(10.24)  # 10.24 s is where a chunk starts

    def poisoned(t):  # the track input turns infinite from the onset on
        z, zd, zdd = excitation(s, t)
        z[:, t >= onset - 1e-9] = np.inf
        return z, zd, zdd

    with pytest.raises(NonFiniteError) as e, np.errstate(invalid="ignore"):  # inf x 0 in the products
        lr.march(lin, poisoned, initial_state(s), s.n_out, s.dt_out)
    # the first state that is not finite is the one after the onset sample's step
    assert e.value.t_s == pytest.approx(onset + s.dt_out, abs=1e-9)
    assert f"{onset + s.dt_out:.3f}" in str(e.value)
