from fastapi import APIRouter

from app.api.deps import PROTECTED  # API key, then ids in the path: every router but health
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

api_router = APIRouter()
api_router.include_router(health.router)  # public: no API key
api_router.include_router(metrics.router)  # its own check: API keys or the metrics key
api_router.include_router(exports_router, dependencies=PROTECTED)  # before scenarios: figures/compare.{fmt}
api_router.include_router(scenarios.router, dependencies=PROTECTED)
api_router.include_router(batches.router, dependencies=PROTECTED)
api_router.include_router(batch_figures.router, dependencies=PROTECTED)
api_router.include_router(vehicle.router, dependencies=PROTECTED)
api_router.include_router(analysis.router, dependencies=PROTECTED)
api_router.include_router(stochastic.router, dependencies=PROTECTED)
api_router.include_router(sensitivity.router, dependencies=PROTECTED)
api_router.include_router(domain_figure.router, dependencies=PROTECTED)
api_router.include_router(conicity.router, dependencies=PROTECTED)
api_router.include_router(tracks.router, dependencies=PROTECTED)
api_router.include_router(tracks.file_router, dependencies=PROTECTED)
