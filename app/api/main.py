from fastapi import APIRouter, FastAPI

from app.api.deps import PROTECTED, DependsParam  # API key, then ids in the path: every router but health
from app.api.routes import (
    analysis,
    batch_figures,
    batches,
    conicity,
    domain_figure,
    health,
    metrics,
    scenarios,
    sensitivity,
    stochastic,
    tracks,
    vehicle,
)
from app.api.routes.exports import router as exports_router

#: (router, router dependencies) in matching order, each included into the app itself (``include_all``): an
#: APIRouter holding them would be one more level of FastAPI's nested matching on every request, which was
#: a fifth of the status poll's CPU (bench/bench_service.py --only poll)
ROUTERS: list[tuple[APIRouter, list[DependsParam]]] = [
    (health.router, []),  # public: no API key
    (metrics.router, []),  # its own check: API keys or the metrics key
    (exports_router, PROTECTED),  # before scenarios: figures/compare.{fmt}
    (scenarios.router, PROTECTED),
    (batches.router, PROTECTED),
    (batch_figures.router, PROTECTED),
    (vehicle.router, PROTECTED),
    (analysis.router, PROTECTED),
    (stochastic.router, PROTECTED),
    (sensitivity.router, PROTECTED),
    (domain_figure.router, PROTECTED),
    (conicity.router, PROTECTED),
    (tracks.router, PROTECTED),
    (tracks.file_router, PROTECTED),
]


def include_all(app: FastAPI) -> None:
    """Include every router of the API into ``app``, in matching order."""
    for router, dependencies in ROUTERS:
        app.include_router(router, dependencies=dependencies)
