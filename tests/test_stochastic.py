"""Exact stationary response to the random track (analysis.stochastic) and ensemble statistics.

The reference is the time domain: realisations of the same track generator with ``"scaling":
"spectrum"`` are samples of the PSD the spectral method integrates, so the mean of their RMS values must
approach the spectral RMS (the issue's check: five linear runs at 160 km/h on QN1 over 4500 m within 10 %).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from raildyn_core.analysis import ensemble
from raildyn_core.analysis.frequency_response import steady_state, steady_states
from raildyn_core.analysis.modes import linear_system
from raildyn_core.analysis.stochastic import stochastic
from raildyn_core.errors import SimulationError
from raildyn_core.models.phasor import shifted_solve
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate
from raildyn_core.track import random as rt
from raildyn_core.track import spectrum

POINTS = ("centre", "front", "rear")
BASE = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1", "length_m": 4500, "scaling": "spectrum"},
        "models": ["linear"], "sample_rate_hz": 200}


def _with(base: dict, **track) -> dict:
    return {**base, "track": {**base["track"], **track}}


def _comfort(model_result, point: str, key: str):
    c = model_result.comfort[point]
    return c[key] if isinstance(c, dict) else getattr(c, key)


@pytest.fixture(scope="module")
def five_runs():
    """Five linear runs, seeds 0-4, of the issue's case; what each reports and its time series."""
    out = []
    for seed in range(5):
        sim = simulate(Scenario.model_validate(_with(BASE, seed=seed)))
        out.append((sim.result.models["linear"], sim.timeseries["linear"]))
    return out


def test_spectral_rms_matches_the_mean_of_five_time_domain_runs(five_runs):
    sp = stochastic(BASE)
    for p in POINTS:
        mean = np.mean([m.acceleration[p].rms for m, _ in five_runs])
        assert abs(sp["acceleration_rms"][p] / mean - 1) < 0.10, (p, sp["acceleration_rms"][p], mean)
    # creepage magnitude RMS per contact: sqrt(E[nu_x^2] + E[nu_y^2]) against the series' RMS
    creep = np.mean([np.sqrt(np.mean(ts.creepage ** 2, axis=1)) for _, ts in five_runs], axis=0)
    np.testing.assert_allclose(sp["creepage_rms"], creep, rtol=0.10)
    disp = np.mean([np.sqrt(np.mean(ts.y_rel_mm ** 2, axis=1)) for _, ts in five_runs], axis=0)
    np.testing.assert_allclose(sp["displacement_rms_mm"], disp, rtol=0.10)
    # Sperling's "energy" rule is a mean square, so its expectation is the spectral one; so is the mean
    # square of the EN 12299 5 s values (the digital Wd filter is within 1 % of the analog one below 10 Hz)
    for p in POINTS:
        wz = np.mean([_comfort(m, p, "sperling_wz") for m, _ in five_runs])
        assert abs(sp["comfort"][p]["sperling_wz"] / wz - 1) < 0.05
        cc = np.concatenate([_comfort(m, p, "en12299_cc_y_ms2") for m, _ in five_runs])
        assert abs(sp["comfort"][p]["en12299_weighted_rms_ms2"] / math.sqrt(np.mean(cc ** 2)) - 1) < 0.10


def test_rice_estimate_is_conservative_against_counted_crossings(five_runs):
    # a level the runs cross often enough to count: about 2.5 creepage RMS of the outer contacts
    level = 7e-4
    sp = stochastic({**BASE, "creepage_limit": level})
    predicted = np.array(sp["validity"]["per_contact_expected_exceedances"])
    counted = np.mean([np.sum((ts.creepage[:, 1:] > level) & (ts.creepage[:, :-1] <= level), axis=1)
                       for _, ts in five_runs], axis=0)
    assert np.all(counted > 0)
    # a Gaussian of the magnitude's whole mean square over-predicts the magnitude's crossings, within x3
    assert np.all(predicted >= counted) and np.all(predicted <= 3 * counted)
    p = sp["validity"]["exceedance_probability"]
    assert math.isclose(p, 1 - math.exp(-predicted.sum()), rel_tol=1e-12)
    # the probability falls with the limit and vanishes far out in the tail
    probs = [stochastic({**BASE, "creepage_limit": a})["validity"]["exceedance_probability"]
             for a in (5e-4, 1e-3, 2e-3)]
    assert probs[0] >= probs[1] >= probs[2] and probs[2] < 1e-6


def test_psd_integrates_to_the_variance_and_marks_the_carbody_modes():
    sp = stochastic(BASE)
    f = np.array(sp["psd"]["frequency_hz"])
    for p in POINTS:
        var = np.trapezoid(sp["psd"]["psd"][p], f)
        assert abs(math.sqrt(var) / sp["acceleration_rms"][p] - 1) < 0.01
    freqs = [m["frequency_hz"] for m in sp["modes"]]
    # the paper's carbody modes at 0.46, 0.78 and 1.21 Hz lie in the 3-150 m band at 160 km/h
    for published in (0.46, 0.78, 1.21):
        assert min(abs(x - published) for x in freqs) < 0.03


def test_response_scales_with_the_spectrum_level_and_the_paper_factor():
    low, high = stochastic(BASE), stochastic(_with(BASE, quality="QN2"))
    ratio = math.sqrt(spectrum.ORE_B176_ALIGNMENT["A_high"] / spectrum.ORE_B176_ALIGNMENT["A_low"])
    for p in POINTS:
        assert math.isclose(high["acceleration_rms"][p] / low["acceleration_rms"][p], ratio, rel_tol=1e-9)
    paper = stochastic(_with(BASE, scaling="paper"))
    k = paper["track"]["K"]
    assert math.isclose(paper["acceleration_rms"]["front"], k * low["acceleration_rms"]["front"], rel_tol=1e-9)
    # Monte Carlo of eq. (61) and the Gaussian extreme-value estimate agree
    assert abs(paper["track"]["K_gaussian_extreme"] / k - 1) < 0.05
    # the uic518 table doubles zeta_adm at 160 km/h (6 mm against 4), and so K
    uic = stochastic(_with(BASE, scaling="paper", amplitude_table="uic518"))
    assert math.isclose(uic["track"]["K"] / k, 1.5, rel_tol=1e-9)


def test_paper_scaling_k_against_the_mean_square_of_seeded_runs(five_runs):
    # with "paper" scaling each run is rescaled by its own K; the spectral value uses sqrt(E[K^2])
    sp = stochastic(_with(BASE, scaling="paper"))
    ks = [rt.from_spec(Scenario.model_validate(_with(BASE, scaling="paper", seed=s)).track, 160 / 3.6, 4500).K
          for s in range(5)]
    assert abs(math.sqrt(np.mean(np.square(ks))) / sp["track"]["K"] - 1) < 0.10


def test_wider_band_adds_variance():
    narrow = stochastic(BASE)
    wide = stochastic(_with(BASE, wavelength_band_m=[2, 300]))
    assert wide["track"]["zeta_rms_mm"] > narrow["track"]["zeta_rms_mm"]
    for p in POINTS:
        assert wide["acceleration_rms"][p] > narrow["acceleration_rms"][p]


def test_vectorised_steady_states_equal_the_one_frequency_solve():
    P, A, B = linear_system(160.0)
    w = 2 * np.pi * np.array([0.3, 0.46, 1.0, 5.0, 14.0])
    x, u = steady_states(P, A, B, w, amplitude_m=1e-3)
    for k, wk in enumerate(w):
        x1, u1 = steady_state(P, A, B, wk)
        np.testing.assert_allclose(x[:, k], x1, rtol=1e-9, atol=1e-12 * np.abs(x1).max())
        np.testing.assert_allclose(u[:, k], u1, rtol=1e-12)


def test_shifted_solve_equals_a_solve_per_frequency_without_the_eigenvectors():
    # the paper's vehicle: the Schur route agrees with one LU solve per frequency
    P, A, B = linear_system(160.0)
    w = 2 * np.pi * np.geomspace(0.1, 30.0, 40)
    rhs = B @ np.random.default_rng(3).standard_normal((8, w.size))
    x = shifted_solve(A, rhs.astype(complex), w)
    for k, wk in enumerate(w):
        x1 = np.linalg.solve(1j * wk * np.eye(A.shape[0]) - A, rhs[:, k])
        np.testing.assert_allclose(x[:, k], x1, rtol=0, atol=1e-11 * np.abs(x1).max())
    # a nearly defective matrix (a Jordan block split by 1e-13): the eigenvectors' condition number is
    # ~1e13, so x = V (V^-1 b) / (i w - lambda) keeps few digits; the Schur form does not use them
    n = 6
    J = (-1.0 + 2.0j) * np.eye(n) + np.eye(n, k=1) + np.diag(1e-13 * np.arange(n))
    b = np.ones((n, 3), complex)
    om = np.array([0.5, 2.0, 7.0])
    lam, V = np.linalg.eig(J)
    assert np.linalg.cond(V) > 1e10
    x = shifted_solve(J, b, om)
    for k, wk in enumerate(om):
        np.testing.assert_allclose(x[:, k], np.linalg.solve(1j * wk * np.eye(n) - J, b[:, k]), rtol=1e-10)


def test_numerically_singular_frequency_response_is_refused_not_returned():
    # gravity 6e16 m/s^2 (schemathesis found it): LU per frequency and the eigenvector form disagree in
    # the leading digit, as the condition estimate predicts, so shifted_solve refuses it
    from dataclasses import replace

    from raildyn_core.analysis.modes import resolve_vehicle
    from raildyn_core.analysis.sensitivity import _wavenumbers
    from raildyn_core.models.linear import state_space
    from raildyn_core.models.params import pack

    V = 200 / 3.6
    A, B = state_space(pack(replace(resolve_vehicle(None), g=6.25e16), V))  # beyond RANGES: a library Vehicle
    w = V * _wavenumbers()[::40]
    rhs = (B @ np.ones((8, w.size))).astype(complex)
    lu = np.stack([np.linalg.solve(1j * wk * np.eye(A.shape[0]) - A, rhs[:, k]) for k, wk in enumerate(w)], axis=1)
    with pytest.raises(ValueError, match="numerically singular"):
        shifted_solve(A, rhs, w)
    lam, Z = np.linalg.eig(A)
    modal = Z @ (np.linalg.solve(Z, rhs) / (1j * w[None, :] - lam[:, None]))
    assert np.abs(modal - lu).max() > 1e-2 * np.abs(lu).max()


def test_refusals_name_the_reason():
    with pytest.raises(ValueError, match="random track"):
        stochastic({"speed_kmh": 100, "track": {"type": "harmonic", "amplitude_mm": 1, "wavelength_m": 30}})
    with pytest.raises(SimulationError, match="unstable"):
        stochastic({**BASE, "speed_kmh": 300})


def test_summary_intervals():
    v = [1.0, 2.0, 3.0, 4.0, 5.0]
    s = ensemble.summary(v)
    assert s["n"] == 5 and s["mean"] == 3.0 and math.isclose(s["sd"], math.sqrt(2.5))
    half = 2.7764451051977987 * math.sqrt(2.5) / math.sqrt(5)  # t_{0.975, 4}
    np.testing.assert_allclose(s["ci95_mean"], [3 - half, 3 + half], rtol=1e-12)
    np.testing.assert_allclose(s["p2_5_p97_5"], [1.1, 4.9], rtol=1e-12)
    assert ensemble.summary([]) == {"n": 0, "mean": None, "sd": None, "ci95_mean": None, "p2_5_p97_5": None}
    # the t-interval covers the mean about 95 % of the time (normal samples of 20)
    rng = np.random.default_rng(1)
    hits = 0
    for _ in range(400):
        lo, hi = ensemble.summary(rng.normal(1.0, 0.3, 20))["ci95_mean"]
        hits += lo <= 1.0 <= hi
    assert abs(hits / 400 - 0.95) < 3 * math.sqrt(0.95 * 0.05 / 400)
    assert sps.t.ppf(0.975, 4) == pytest.approx(2.7764451051977987)


def test_ensemble_groups_only_seeds_of_one_scenario():
    a = {"speed_kmh": 100, "track": {"type": "random", "quality": "QN1", "seed": 1}}
    b = {"speed_kmh": 100, "track": {"type": "random", "quality": "QN1", "seed": 2}}
    c = {"speed_kmh": 120, "track": {"type": "random", "quality": "QN1", "seed": 1}}
    res = {"models": {"linear": {"acceleration": {"front": {"rms": 1.0}}}}}
    res2 = {"models": {"linear": {"acceleration": {"front": {"rms": 3.0}}}}}
    groups = ensemble.ensembles([(a, res), (c, res), (b, res2), (None, None)], spectral=False)
    assert len(groups) == 1 and groups[0]["seeds"] == [1, 2]
    assert groups[0]["models"]["linear"]["acceleration_rms.front"]["mean"] == 2.0


def test_ensemble_spec_expands_seeds_and_refuses_bad_requests():
    spec = ensemble.EnsembleSpec.model_validate({"scenario": {**BASE}, "n_seeds": 3, "first_seed": 7})
    assert [s.track.seed for s in spec.scenarios()] == [7, 8, 9]
    spec = ensemble.EnsembleSpec.model_validate({"scenario": {**BASE}, "seeds": [4, 2]})
    assert [s.track.seed for s in spec.scenarios()] == [4, 2]
    for bad, msg in (({"n_seeds": 3, "seeds": [1, 2]}, "exactly one"), ({"seeds": [1, 1]}, "once"),
                     ({"n_seeds": 1}, "greater than or equal")):
        with pytest.raises(ValueError, match=msg):
            ensemble.EnsembleSpec.model_validate({"scenario": {**BASE}, **bad})
    with pytest.raises(ValueError, match="random track"):
        ensemble.EnsembleSpec.model_validate({"scenario": {"speed_kmh": 100, "track": {
            "type": "isolated", "amplitude_mm": 1}}, "n_seeds": 3})


@pytest.mark.slow  # about 2 s
def test_cli_stochastic_and_ensemble_report(tmp_path, capsys):
    import json

    from raildyn_core.cli.main import main

    path = tmp_path / "random.json"
    path.write_text(json.dumps(BASE))
    assert main(["stochastic", str(path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["acceleration_rms"]) == set(POINTS) and len(doc["creepage_rms"]) == 8
    path.write_text(json.dumps({"speed_kmh": 100, "track": {"type": "harmonic", "amplitude_mm": 1,
                                                           "wavelength_m": 30}}))
    assert main(["stochastic", str(path)]) == 2
    assert "random track" in capsys.readouterr().err
    # raildyn report takes an ensemble and shows its statistics beside the spectral RMS
    short = {**BASE, "track": {**BASE["track"], "length_m": 500}, "sample_rate_hz": 100}
    path.write_text(json.dumps({"ensemble": {"scenario": short, "n_seeds": 3}}))
    assert main(["report", str(path), "--out", str(tmp_path / "rep")]) == 0
    html = (tmp_path / "rep" / "index.html").read_text()
    spectral = stochastic(short)["acceleration_rms"]["front"]
    assert "Ensemble 1" in html and "3 seeds" in html and f"{spectral:.4f}" in html


def test_the_spectral_answer_takes_no_part_of_the_time_domain_window():
    # nothing is sampled in the exact stationary response: a window with too few samples for a run (refused as a
    # Scenario) is no reason to refuse the analysis, and the sampling fields change no number
    from raildyn_core.analysis.stochastic import StochasticRequest, stochastic
    from raildyn_core.schema.scenario import Scenario

    base = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1", "length_m": 300}}
    late = {**base, "evaluation_start_s": 6.74, "sample_rate_hz": 10}  # the run is 6.75 s: no sample after 6.74 s
    with pytest.raises(ValueError, match="too_few_samples|fewer than"):
        Scenario.model_validate(late)
    a, b = (stochastic(StochasticRequest.model_validate(r)) for r in (base, late))
    for d in (a, b):
        d.pop("wall_time_s", None)
    assert a == b


def test_a_track_inside_its_fade_in_or_a_band_too_narrow_to_generate_is_refused_by_field():
    from pydantic import ValidationError

    from raildyn_core.analysis.stochastic import StochasticRequest

    base = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1"}}
    # a 20 m track in a 100 m fade-in: eq. (61) would scale the faded realisation up (K = 4040 at seed 0,
    # 30 times the 2 km track's) and the stationary answer would be that of the unfaded process at that K
    inside = {**base, "track": {**base["track"], "length_m": 20.0, "fade_in_m": 100.0}}
    with pytest.raises(ValueError, match=r"^track\.fade_in_m: .*no stationary stretch"):
        stochastic(Scenario.model_validate(inside))  # a plain scenario, as the library takes one
    with pytest.raises(ValidationError) as request_error:  # the request refuses it (the service's 422)
        StochasticRequest.model_validate(inside)
    assert [err["ctx"]["field"] for err in request_error.value.errors()] == ["track.fade_in_m"]
    assert stochastic({**base, "track": {**base["track"], "length_m": 200.0, "fade_in_m": 100.0}})["track"]["K"] > 0
    # a 999-1000 m band: its 500 components repeat after 5e8 m, a 15 M-node grid (0.7 GB a seed): refused
    # by the track's schema (any scenario, any analysis) and by the generator before it allocates anything
    narrow = {**base, "track": {**base["track"], "length_m": 5.0, "fade_in_m": 0.0, "wavelength_band_m": [999, 1000]}}
    with pytest.raises(ValidationError) as v:
        Scenario.model_validate(narrow)
    assert [err["loc"][-1] for err in v.value.errors()] == ["wavelength_band_m"]
    assert "too narrow" in str(v.value)
    with pytest.raises(ValueError, match=r"^track\.wavelength_band_m: .*too narrow"):
        rt.RandomIrregularity(1.0, 5.0, fade_in_m=0.0, wavelength_band_m=(999.0, 1000.0))
    # the bound is the band's alone at the fewest components: 1 - 15000 / 2^23 of shortest / longest
    assert rt.too_narrow(998.0, 1000.0) is None and rt.too_narrow(998.4, 1000.0) is not None
    Scenario.model_validate({**base, "track": {**base["track"], "wavelength_band_m": [100, 101]}})
