"""``GET /health``: answers within about a second whatever Redis does (down, restarting, hung).

It uses a Redis client of its own with ``health_timeout_s`` connect and socket timeouts and no retries,
and counts only *live* workers: registered on the service's queues and with an RQ heartbeat younger than
``silence_limit_s`` (an idle RQ worker beats every ``worker_ttl - 15`` s, a busy one every monitoring
interval, ``ceil(heartbeat_interval_s)``; 5 s more for a loaded machine), so a killed worker drops out
of the count within 20 s by default instead of RQ's key expiry (minutes).
"""

from __future__ import annotations

import math
import time

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from redis import Redis
from redis.exceptions import RedisError
from rq.utils import utcparse
from rq.worker_registration import WORKERS_BY_QUEUE_KEY

import raildyn_core
from app.api.deps import SettingsDep
from app.models import HealthPublic
from service.config import Settings
from service.queue import make_queue

router = APIRouter(tags=["health"])


def health_client(settings: Settings) -> Redis:
    """The client /health uses: short timeouts, no retries (a hung Redis must not hold the answer)."""
    t = settings.health_timeout_s
    return Redis.from_url(settings.redis_url, socket_connect_timeout=t, socket_timeout=t, retry=None,
                          retry_on_timeout=False)


def silence_limit_s(settings: Settings) -> float:
    """Longest gap between two RQ heartbeats of a live worker, s (plus 5 s of slack)."""
    return max(settings.worker_ttl_s - 15, math.ceil(settings.heartbeat_interval_s)) + 5.0


def live_workers(redis: Redis, queues: list[str], max_silence_s: float) -> int:
    """Workers registered on ``queues`` whose RQ heartbeat is younger than ``max_silence_s``."""
    with redis.pipeline(transaction=False) as pipe:
        for q in queues:
            pipe.smembers(WORKERS_BY_QUEUE_KEY % q)
        keys = sorted({k for members in pipe.execute() for k in members})
    if not keys:
        return 0
    with redis.pipeline(transaction=False) as pipe:
        for k in keys:
            pipe.hget(k, "last_heartbeat")
        beats = pipe.execute()
    now = time.time()
    return sum(1 for b in beats if b and now - utcparse(b.decode()).timestamp() < max_silence_s)


@router.get("/health", response_model=HealthPublic,
            responses={503: {"model": HealthPublic, "description": "Redis unreachable"}})
def health(request: Request, settings: SettingsDep):
    """Liveness of the API and reachability of Redis, with the number of live workers and waiting jobs.
    Never needs an API key; answers within about a second even when Redis hangs."""
    redis: Redis = request.app.state.health_redis
    names = settings.queues
    try:
        redis.ping()
        workers = live_workers(redis, names, silence_limit_s(settings))
        queued = {q: make_queue(redis, q).count for q in names}
    except RedisError as e:
        body = HealthPublic(status="unavailable", redis="unreachable", detail=str(e),
                            version=raildyn_core.__version__)
        return JSONResponse(body.model_dump(), status_code=503)
    return HealthPublic(status="ok", redis="ok", workers=workers, queued_jobs=queued,
                        version=raildyn_core.__version__)
