"""``GET /metrics``: Prometheus text format (``service.metrics``), for an operator's scraper.

Protected like the API once keys are set: any key of ``RAILDYN_API_KEYS`` or the scraper's own
``RAILDYN_METRICS_KEY`` (so the scraper carries no user's key, whose quota and data it would share).
Left out of the OpenAPI document: it is the operator's, not the API users'.
"""

from __future__ import annotations

import hmac

from fastapi import APIRouter, Request
from fastapi.responses import Response
from prometheus_client import CONTENT_TYPE_LATEST

from app.api.routes.health import live_workers, silence_limit_s
from app.metrics import RedisCollector, exposition
from service.config import Settings
from service.problems import ProblemError

router = APIRouter(tags=["health"])


def check_metrics_key(request: Request, settings: Settings) -> None:
    keys = [*settings.api_key_list, *([settings.metrics_key] if settings.metrics_key else [])]
    if not keys:
        return
    scheme, _, given = request.headers.get("authorization", "").partition(" ")
    ok = False
    for k in keys:  # every key compared, in constant time each
        ok |= hmac.compare_digest(given.strip().encode(), k.encode())
    if scheme.lower() != "bearer" or not ok:
        detail = ("an API key or the metrics key is required: send 'Authorization: Bearer <key>'"
                  if not given else "the key is not valid for /metrics")
        raise ProblemError(401, detail, headers={"WWW-Authenticate": 'Bearer realm="raildyn"'})


@router.get("/metrics", include_in_schema=False)
def metrics(request: Request) -> Response:
    """Queue depths, job counters and durations, throughput, blob bytes, live workers, request latency."""
    settings: Settings = request.app.state.settings
    check_metrics_key(request, settings)
    limit = silence_limit_s(settings)
    queues = settings.queues
    collector = RedisCollector(request.app.state.health_redis, settings.key_prefix, queues,
                               lambda r: live_workers(r, queues, limit))
    return Response(exposition([collector], request.app.state.http_metrics), media_type=CONTENT_TYPE_LATEST)
