"""Random tracks as engineers treat them: the linear model's exact stationary response (synchronous, a
fraction of a second) and the statistics of a batch's ensembles of seeds."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body

from app.api.deps import StoreDep, TasksDep
from app.problems import FieldError, ProblemError, numerical_failure, responses
from raildyn_core.analysis.results import StochasticResult
from raildyn_core.analysis.stochastic import StochasticRequest
from raildyn_core.errors import SimulationError

router = APIRouter(tags=["random tracks"])

_EXAMPLE = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1", "length_m": 4500,
                                        "scaling": "spectrum", "wavelength_band_m": [3, 150]},
            "confidence": 0.95}


class StochasticPublic(StochasticResult):
    """Expected (ensemble) values of the linear model's stationary response (raildyn_core.analysis.results)."""


@router.post("/analysis/stochastic", response_model=StochasticPublic, responses=responses(413, 422))
def stochastic(body: Annotated[StochasticRequest, Body(openapi_examples={"QN1 at 160 km/h": {"value": _EXAMPLE}})]
               ) -> dict[str, Any]:
    """Exact stationary response of the linear model to a random-track scenario, from the ORE B176 PSD over
    the track's wavelength band: RMS accelerations, creepages and displacements, acceleration PSDs, ride
    comfort, and the verdict: the linear model is valid when P(no creepage exceedance and no flange contact)
    >= `confidence` (default 0.95). Answers at once (no job)."""
    from raildyn_core.analysis.stochastic import stochastic as spectral

    try:
        return spectral(body)
    except (ValueError, SimulationError) as e:
        if isinstance(e, SimulationError) and numerical_failure(e):
            raise  # a 500 (problems.simulation_problem): the inputs were valid
        field = "track.type" if "random track" in str(e) else "speed_kmh"
        raise ProblemError(422, f"{field}: {e}", [FieldError(field=field, message=str(e),
                                                             type="value_error")]) from None


@router.get("/batches/{batch_id}/ensemble", responses=responses(404, 503))
def batch_ensemble(batch_id: str, store: StoreDep, tasks: TasksDep) -> dict[str, Any]:
    """Statistics of the batch's ensembles: scenarios that differ only in the random-track seed (as an
    ``ensemble`` batch makes them), per model and for the model difference, as mean, standard deviation,
    t-based 95 % interval of the mean and 2.5-97.5 percentiles of the realisations, with the linear
    model's exact spectral expectation beside them. Unfinished scenarios are left out and counted."""
    from app.api.routes.batches import _load, _state
    from raildyn_core.analysis.ensemble import ensembles

    batch = _load(store, batch_id)
    entries = _state(store, tasks, batch, True)[1]
    groups = ensembles([(e.scenario, e.result) for e in entries])
    return {"id": batch.id, "title": batch.title, "ensembles": groups}
