"""``"models": ["auto"]``: the rule never keeps a linear result the non-linear run calls invalid.

The full sweep is bench/auto_fidelity_sweep.py; these are a few of its cases, chosen on both sides of
the thresholds (the closest invalid cases of the sweep are isolated and harmonic ones at 60-100 km/h).
"""

import pytest
from pydantic import ValidationError

from raildyn_core.fidelity import CREEPAGE_MARGIN, DISPLACEMENT_MARGIN
from raildyn_core.scenario import Scenario
from raildyn_core.simulate import estimate_wall_time_s, simulate

CASES = [
    (160.0, {"type": "harmonic", "amplitude_mm": 0.5, "frequency_hz": 0.78}),  # far inside: linear
    (100.0, {"type": "isolated", "amplitude_mm": 4.0}),  # valid, near the limits
    (100.0, {"type": "isolated", "amplitude_mm": 6.0}),  # invalid: flange contact, close call
    (60.0, {"type": "harmonic", "amplitude_mm": 3.0, "frequency_hz": 1.21}),  # invalid, close call
    (140.0, {"type": "random", "quality": "QN1", "seed": 3, "amplitude_limit_mm": 4.0}),
]


@pytest.mark.parametrize("speed,track", CASES)
def test_auto_keeps_the_linear_result_only_where_the_nonlinear_run_calls_it_valid(speed, track):
    base = {"speed_kmh": speed, "track": track, "duration_s": 20.0}
    auto = simulate(Scenario(models=["auto"], **base)).result
    truth = simulate(Scenario(models=["linear", "nonlinear"], **base)).result.validity.linear_model_valid
    f = auto.fidelity
    assert f is not None and f.requested == "auto"
    if f.used == "linear":
        assert truth, f"auto kept the linear result but the non-linear run says invalid: {f.reason}"
        assert list(auto.models) == ["linear"]
        assert f.predicted["creepage_ratio"] < 1 and f.predicted["displacement_ratio"] < 1
    else:
        assert set(auto.models) == {"linear", "nonlinear"} and auto.compare is not None
        assert max(f.predicted["creepage_ratio"], f.predicted["displacement_ratio"]) >= 1
        assert auto.validity.linear_model_valid == truth  # judged on the non-linear run, as without auto


def test_the_two_extremes_choose_as_expected():
    small = simulate(Scenario(speed_kmh=160, track=CASES[0][1], models=["auto"], duration_s=10)).result
    assert small.fidelity.used == "linear" and "valid with margin" in small.fidelity.reason
    big = simulate(Scenario(speed_kmh=100, track={"type": "isolated", "amplitude_mm": 10.0},
                            models=["auto"])).result
    assert big.fidelity.used == "nonlinear" and "half the clearance" in big.fidelity.reason
    assert not big.validity.linear_model_valid


def test_margins_are_calibrated_above_one():
    # the non-linear indicators exceed the linear ones near the limits (saturation, load transfer)
    assert CREEPAGE_MARGIN > 1.0 and DISPLACEMENT_MARGIN > 1.0


def test_auto_must_stand_alone_and_is_budgeted_as_both_models():
    with pytest.raises(ValidationError, match='"auto" chooses the models itself'):
        Scenario(speed_kmh=100, track=CASES[0][1], models=["auto", "linear"])
    kw = {"speed_kmh": 100, "track": CASES[0][1], "duration_s": 20}
    assert estimate_wall_time_s(Scenario(models=["auto"], **kw)) >= \
        estimate_wall_time_s(Scenario(models=["linear", "nonlinear"], **kw))


def test_above_the_linear_critical_speed_auto_runs_the_nonlinear_model():
    r = simulate(Scenario(speed_kmh=265, track={"type": "isolated", "amplitude_mm": 1.0}, models=["auto"],
                          duration_s=6)).result
    assert r.fidelity.used == "nonlinear" and "unstable" in r.fidelity.reason
    assert list(r.models) == ["nonlinear"]
