"""The ASGI app: ``uvicorn app.main:app`` (Swagger UI at /docs). This module only assembles it."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from redis import Redis
from redis.asyncio import Redis as AsyncRedis
from redis.exceptions import RedisError
from starlette.concurrency import run_in_threadpool

import raildyn_core
from app import docs, openapi, pages, problems
from app.api.main import include_all
from app.api.routes.health import health_client
from app.limits import BodyLimit
from app.metrics import HttpMetrics, request_histogram
from app.tasks import TaskQueue
from service.config import Settings, get_settings
from service.deployment import DeploymentBlobs
from service.logging_json import configure_logging
from service.metrics import JobMetrics, MeteredBlobStore
from service.redis_url import check_redis
from service.storage import Storage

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
        # refused credentials or TLS fail the start-up, naming the URL without its secret; a Redis
        # that is only away does not (the API answers 503 until it is back)
        await run_in_threadpool(check_redis, settings.redis_url)
        # a store another deployment claims stops the start-up here (DeploymentConflict says why);
        # with Redis down the identity is read on first use instead
        resolve = getattr(app.state.tasks.store.blobs, "resolve", None)
        try:
            if resolve is not None:
                await run_in_threadpool(resolve)
        except RedisError as e:
            log.warning("Redis unreachable at start-up (%s): the blob store's namespace is resolved later", e)
        sweeper = asyncio.create_task(_sweep_forever(app.state.tasks, settings.sweep_interval_s))
        blob_sweeper = asyncio.create_task(_sweep_blobs_forever(app.state.tasks.store, settings))
        # the status poll's client, made here to belong to the server's event loop
        store = app.state.tasks.store
        # the same time-outs as the synchronous client below (a 30 s fallback here once outlived the 3 s default)
        store.attach_async(AsyncRedis.from_url(settings.redis_url,
                                               socket_connect_timeout=min(2.0, settings.redis_timeout_s),
                                               socket_timeout=settings.redis_timeout_s))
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
    configure_logging(settings.log_format)
    redis = Redis.from_url(settings.redis_url, socket_connect_timeout=min(2.0, settings.redis_timeout_s),
                           socket_timeout=settings.redis_timeout_s, health_check_interval=30)
    app.state.settings = settings
    app.state.redis = redis
    app.state.health_redis = health_client(settings)
    job_metrics = JobMetrics(redis, settings.key_prefix)  # the API writes figures and reports
    blobs = MeteredBlobStore(DeploymentBlobs(redis, settings.key_prefix, settings.blob_url), job_metrics.blob_bytes)
    app.state.tasks = TaskQueue(Storage(redis, settings.key_prefix, blobs), settings)
    app.state.http_metrics = request_histogram()
    problems.install(app)
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes, max_batch_size=settings.max_batch_size)
    app.add_middleware(HttpMetrics, histogram=app.state.http_metrics)  # outermost: 413s are timed too
    openapi.install(app)
    docs.install(app)
    pages.install(app)  # the results page at /
    include_all(app)
    return app


app = create_app()
