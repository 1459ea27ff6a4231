"""The tabulated linear set-up of admission (``app.linear_setup``) gives the core's own answers: the same
work estimate and the same instability verdict as ``estimate_work`` and ``linear_unstable``, so the same
refusals, at speeds across the range and crowded around the critical speed."""

from __future__ import annotations

import random

import pytest

from app import linear_setup
from app.admission import critical_speed_kmh
from raildyn_core.errors import SimulationError
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import estimate_work, linear_unstable


def _scenario(speed: float, rate: float = 100, **extra) -> Scenario:
    return Scenario.model_validate({"speed_kmh": speed, "duration_s": 2, "sample_rate_hz": rate, **extra,
                                    "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22}})


def _same(sc: Scenario) -> None:
    work, unstable = linear_setup.admission_work(sc)
    assert work == estimate_work(sc), sc.speed_kmh
    assert unstable == ("linear" in sc.models and linear_unstable(sc)), sc.speed_kmh


def test_table_matches_the_exact_set_up_across_speeds_and_at_the_critical_speed():
    vcr = critical_speed_kmh(())
    assert vcr is not None
    rng = random.Random(24)
    speeds = [rng.uniform(5, 400) for _ in range(60)] + [vcr + d for d in (-0.5, -0.05, -0.001, 0.001, 0.05, 0.5)]
    for v in speeds:
        for rate in (50, 100, 400):
            _same(_scenario(v, rate))
    # both sides of the critical speed are decided, each the core's way
    assert linear_setup.admission_work(_scenario(vcr - 0.05))[1] is False
    assert linear_setup.admission_work(_scenario(vcr + 0.05))[1] is True


def test_other_vehicles_models_and_user_steps_take_the_same_answers():
    stiff = {"k_xb": 20.0e6}  # a softer longitudinal primary suspension: another critical speed
    for v in (60.0, 150.5, 230.25):
        _same(_scenario(v, vehicle=stiff))
        _same(_scenario(v, models=["nonlinear"]))
        _same(_scenario(v, models=["auto"]))
        _same(_scenario(v, models=["nonlinear"], step_s=1e-4))
    with pytest.raises(SimulationError):  # a step beyond the stability limit is refused by the exact check
        linear_setup.admission_work(_scenario(150.0, models=["nonlinear"], step_s=0.0099))  # h_max is about 8 ms there


def test_a_linear_run_above_the_profiles_critical_speed_is_refused_quoting_that_speed():
    # S1002/60E1 at 1:40 hunts below the paper cone (about 208 against 254 km/h): between the two, the refusal
    # must give the critical speed of the geometry the scenario runs on
    from app.admission import check_scenario
    from raildyn_core.analysis import critical_speed
    from raildyn_core.schema.contact_geometry import ContactGeometry
    from service.config import Settings
    from service.problems import ProblemError

    profile = critical_speed(None, contact_geometry=ContactGeometry())["critical_speed_kmh"]
    paper = critical_speed(None)["critical_speed_kmh"]
    assert profile < paper - 10
    speed = (profile + paper) / 2
    with pytest.raises(ProblemError) as e:
        check_scenario(_scenario(speed, contact_geometry={}, models=["linear"]), Settings())
    assert e.value.errors[0].field == "models" and e.value.errors[0].type == "above_critical_speed"
    assert f"above its critical speed of {profile:.1f} km/h" in e.value.detail, e.value.detail
    # on the paper cone the same speed is below the critical speed: accepted
    check_scenario(_scenario(speed, models=["linear"]), Settings())
