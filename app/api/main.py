from fastapi import APIRouter

from app.api.routes import analysis, batches, health, scenarios, stochastic, vehicle

api_router = APIRouter()
api_router.include_router(health.router)
api_router.include_router(scenarios.router)
api_router.include_router(batches.router)
api_router.include_router(vehicle.router)
api_router.include_router(analysis.router)
api_router.include_router(stochastic.router)
