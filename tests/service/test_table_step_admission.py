"""Admission's work estimate on a contact table is the run's (issue #23): the automatic RK4 step there is
limited by the model's Jacobian along the table (``simulation.table_step``), and ``app.linear_setup``'s
tabulated step must take the same limit, or a batch on profiles would be admitted at half its work."""

from __future__ import annotations

from app import linear_setup
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import estimate_work, simulate


def _scenario(speed: float, **extra) -> Scenario:
    return Scenario.model_validate({"speed_kmh": speed, "duration_s": 2, "models": ["nonlinear"],
                                    "contact_geometry": {}, **extra,
                                    "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22}})


def test_admission_estimate_and_run_take_the_step_along_the_table():
    # 60 and 180-280 km/h: where the limit along the table makes the step smaller than the linear model's
    for v in (60.0, 150.5, 180.0, 220.25, 280.0):
        sc = _scenario(v)
        work = estimate_work(sc)
        assert linear_setup.admission_work(sc)[0] == work, v
        run = simulate(sc).result.models["nonlinear"]
        # steps per output sample of the run itself
        assert work.steps["nonlinear"] == work.samples * round(1.0 / (sc.sample_rate_hz * run.step_s)), v
    assert estimate_work(_scenario(220.0)).steps["nonlinear"] == 2 * estimate_work(
        _scenario(220.0, step_s=0.005)).steps["nonlinear"]  # 2.5 ms there, where the linear limit gave 5 ms
