"""Random tracks as engineers treat them: the linear model's exact stationary response (answered from a
cache a queued job fills, ``service.deferred``) and the statistics of a batch's ensembles of seeds."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body

from app import deferred
from app.api.deps import SettingsDep, StoreDep, TasksDep
from app.deferred import deferred_responses
from app.problems import responses
from raildyn_core.analysis.results import StochasticResult
from raildyn_core.analysis.stochastic import StochasticRequest
from raildyn_core.schema.scenario import fingerprint

router = APIRouter(tags=["random tracks"])

_EXAMPLE = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1", "length_m": 4500,
                                        "scaling": "spectrum", "wavelength_band_m": [3, 150]},
            "confidence": 0.95}


class StochasticPublic(StochasticResult):
    """Expected (ensemble) values of the linear model's stationary response (raildyn_core.analysis.results)."""


_EXAMPLES = {"QN1 at 160 km/h": {"value": _EXAMPLE}}


@router.post("/analysis/stochastic", response_model=StochasticPublic, responses=deferred_responses(413, 422))
async def stochastic(body: Annotated[StochasticRequest, Body(openapi_examples=_EXAMPLES)],
                     store: StoreDep, settings: SettingsDep) -> dict[str, Any]:
    """Exact stationary response of the linear model to a random-track scenario, from the ORE B176 PSD over
    the track's wavelength band: RMS accelerations, creepages and displacements, acceleration PSDs, ride
    comfort, and the verdict: the linear model is valid when P(no creepage exceedance and no flange contact)
    >= `confidence` (default 0.95). Cached per request; a miss is computed by a queued job (about 0.06 s of
    CPU, 0.2-0.3 s on a loaded machine) and waits up to RAILDYN_SYNC_WAIT_S, then answers 503 with
    Retry-After. `wall_time_s` is the job's."""
    key = fingerprint(body.model_dump(mode="json"))
    return await deferred.answer(store, settings, deferred.STOCHASTIC, key, body.model_dump_json())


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
