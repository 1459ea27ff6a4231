"""The applicability domain's wall-time estimate is built on simulate's step-based estimate of its runs."""

from __future__ import annotations

import importlib

import pytest

from raildyn_core.simulation.simulate import estimate_wall_time_s as run_estimate

dom = importlib.import_module("raildyn_core.analysis.domain")  # the package exports the function `domain`
rows = importlib.import_module("raildyn_core.analysis.domain_rows")
ctx = importlib.import_module("raildyn_core.analysis.domain_context")

REQUESTS = [
    {"speeds_kmh": [100.0], "track": {"type": "harmonic", "frequencies_hz": [0.46, 1.21]}, "model": "linear",
     "max_runs": 4},
    {"speeds_kmh": [160.0], "track": {"type": "isolated"}, "model": "linear", "max_runs": 3},
    {"speeds_kmh": [160.0], "track": {"type": "random", "qualities": ["QN1"]}, "duration_s": 2.0},
]


@pytest.mark.parametrize("req", REQUESTS, ids=lambda r: r["track"]["type"])
def test_estimate_covers_every_run_the_analysis_makes(req, monkeypatch):
    ran = []  # every scenario the analysis integrates: the search's runs and the repeats for the states
    real_simulate, real_states = rows.simulate, ctx._states

    def simulate(sc, *a, **k):
        ran.append(sc)
        return real_simulate(sc, *a, **k)

    def states(sc, model):
        ran.append(sc)
        return real_states(sc, model)

    monkeypatch.setattr(rows, "simulate", simulate)
    monkeypatch.setattr(ctx, "_states", states)
    dom.domain(req)
    assert ran
    assert dom.estimate_wall_time_s(req) >= sum(run_estimate(sc) for sc in ran) - 1e-9


def test_estimate_grows_with_the_runs_it_will_do():
    base = {"speeds_kmh": [100.0], "track": {"type": "harmonic", "frequencies_hz": [1.0]}}
    one = dom.estimate_wall_time_s(base)
    assert dom.estimate_wall_time_s({**base, "max_runs": 32}) > one  # more runs per row
    assert dom.estimate_wall_time_s({**base, "speeds_kmh": [100.0, 160.0]}) > one  # more rows
    assert dom.estimate_wall_time_s({**base, "duration_s": 120.0}) > one  # longer runs
    # a linear search costs fewer steps than a non-linear one of the same runs
    assert dom.estimate_wall_time_s({**base, "model": "linear"}) < one


def test_a_vehicle_without_a_meaningful_linear_model_is_estimated_as_a_refused_run(monkeypatch):
    # a vehicle outside its plausible range is refused before any estimate, naming the parameter
    req = {"speeds_kmh": [100.0], "track": {"type": "harmonic", "frequencies_hz": [1.0]}}
    with pytest.raises(ValueError, match=r"vehicle\.b_b = 1e\+300 m is outside the plausible range"):
        dom.planned_work({**req, "vehicle": {"b_b": 1e300}})

    # one whose steps cannot be chosen (the linear model overflows) fails at once: 5 s, like a refused run
    def overflow(scenario):
        raise ArithmeticError("overflow in the eigenvalues")

    monkeypatch.setattr(dom, "estimate_work", overflow)
    with pytest.raises(ArithmeticError):
        dom.planned_work(req)
    assert dom.estimate_wall_time_s(req) == 5.0
