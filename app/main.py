"""The ASGI app: ``uvicorn app.main:app`` (Swagger UI at /docs). This module only assembles it."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from redis import Redis
from redis.asyncio import Redis as AsyncRedis
from starlette.concurrency import run_in_threadpool

import raildyn_core
from app import docs, openapi, problems
from app.api.main import api_router
from app.api.routes.health import health_client
from app.core.config import Settings, get_settings
from app.limits import BodyLimit
from app.storage import Storage
from app.storage.blobs import open_blob_store
from app.tasks import TaskQueue

log = logging.getLogger(__name__)

DESCRIPTION = """\
Lateral dynamics of a 21-DOF passenger railway vehicle: the linear model (Kalker) against the non-linear
model (Polach, with load transfer and flange contact), as a service.

POST a scenario, poll its status, then read its result, the comparison of the two models, its time series
and figures. POST a batch (a list or a sweep) for many at once and read one table of all results.
Errors are RFC 9457 problem details.
"""

TAGS = [
    {"name": "scenarios", "description": "one simulation: submit, status, result, compare, time series"},
    {"name": "batches", "description": "many scenarios at once and their results table"},
    {"name": "vehicle", "description": "the vehicle parameters and derived quantities"},
    {"name": "analysis", "description": "linear-model analyses: modes, critical speed, applicability domain"},
    {"name": "health", "description": "liveness and Redis reachability"},
]


async def _sweep_forever(tasks: TaskQueue, interval_s: float) -> None:
    """Re-enqueue lost jobs at start-up and every ``interval_s``; a Redis outage only delays it."""
    while True:
        try:
            await run_in_threadpool(tasks.sweep)
        except Exception as e:  # keep sweeping whatever happened this time
            log.warning("sweep for lost jobs failed: %s", e)
        await asyncio.sleep(interval_s)


async def _sweep_blobs_forever(store: Storage, settings: Settings) -> None:
    """Time-series retention and the orphan-blob sweep, every ``blob_sweep_interval_s``."""
    while True:
        await asyncio.sleep(settings.blob_sweep_interval_s)
        try:
            if settings.timeseries_retention_days > 0:
                await run_in_threadpool(store.drop_timeseries, settings.timeseries_retention_days * 86400.0)
            await run_in_threadpool(store.sweep_blobs, settings.orphan_grace_s)
        except Exception as e:  # keep sweeping whatever happened this time
            log.warning("blob sweep failed: %s", e)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        sweeper = asyncio.create_task(_sweep_forever(app.state.tasks, settings.sweep_interval_s))
        blob_sweeper = asyncio.create_task(_sweep_blobs_forever(app.state.tasks.store, settings))
        # the status poll's client, made here to belong to the server's event loop
        store = app.state.tasks.store
        store.attach_async(AsyncRedis.from_url(settings.redis_url, socket_connect_timeout=2,
                                               socket_timeout=getattr(settings, "redis_timeout_s", 30)))
        follower = asyncio.create_task(store.follow_invalidations(settings.redis_url))
        try:
            yield
        finally:
            sweeper.cancel()
            blob_sweeper.cancel()
            follower.cancel()
            await store.detach_async()
            app.state.redis.close()
            app.state.health_redis.close()

    # docs_url/redoc_url None: app.docs serves both pages with local assets (no CDN)
    app = FastAPI(title="raildyn", version=raildyn_core.__version__, description=DESCRIPTION,
                  openapi_tags=TAGS, lifespan=lifespan, docs_url=None, redoc_url=None,
                  generate_unique_id_function=openapi.operation_id)
    # the client connects lazily: the app starts (and answers 503) while Redis is down
    # socket timeout: a hung Redis costs a request redis_timeout_s (then 503), not 30 s
    redis = Redis.from_url(settings.redis_url, socket_connect_timeout=min(2.0, settings.redis_timeout_s),
                           socket_timeout=settings.redis_timeout_s, health_check_interval=30)
    app.state.settings = settings
    app.state.redis = redis
    app.state.health_redis = health_client(settings)
    app.state.tasks = TaskQueue(Storage(redis, settings.key_prefix, open_blob_store(settings.blob_url)), settings)
    problems.install(app)
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes, max_batch_size=settings.max_batch_size)
    openapi.install(app)
    docs.install(app)
    app.include_router(api_router)
    return app


app = create_app()
