"""A linear run above the linear critical speed is refused as the unstable-model kind, naming the mode."""

from __future__ import annotations

import pytest

from raildyn_core.errors import InputError, UnstableModelError
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate
from raildyn_core.status import Status

TRACK = {"type": "harmonic", "amplitude_mm": 0.5, "frequency_hz": 1.0}


def test_a_linear_run_above_the_critical_speed_is_an_unstable_model_error():
    # the paper's vehicle hunts on its bogies from about 254 km/h on the linear model
    with pytest.raises(UnstableModelError) as e:
        simulate(Scenario(speed_kmh=300, models=["linear"], duration_s=1, track=TRACK))
    assert isinstance(e.value, InputError)  # the caller can change it: a lower speed or the non-linear model
    assert e.value.status == Status.UNSTABLE
    assert "bogie hunting mode" in str(e.value) and "grows without bound" in str(e.value)
    # below the critical speed the same run goes through
    assert simulate(Scenario(speed_kmh=200, models=["linear"], duration_s=1, track=TRACK)).result.models["linear"]
