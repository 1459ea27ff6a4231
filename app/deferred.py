"""The synchronous analyses on a cache miss, the API's side (issue 22, item 5; docs/service.md, "Synchronous
analyses"): a queued job computes (``service.deferred``), the request only waits.

The request polls the cache with short ``asyncio.sleep``s for up to ``RAILDYN_SYNC_WAIT_S``: no thread of
the API's pool is held while waiting and none computes. Filled in time: the route's answer (200, the same
document the direct call gives). Not in time: a 503 with ``Retry-After``, and the next identical request
finds the answer cached.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

from starlette.concurrency import run_in_threadpool

from app.problems import responses
from service.config import Settings
from service.deferred import (
    CONICITY,
    CRITICAL_SPEED,
    MODES,
    SENSITIVITY,
    STOCHASTIC,
    TORNADO,
    Deferred,
    enqueue_once,
    entry_keys,
    parse_entry,
    read,
)
from service.problems import ProblemError
from service.storage import Storage

# the routes reach the specs through this module (``deferred.MODES``)
__all__ = ["CONICITY", "CRITICAL_SPEED", "MODES", "SENSITIVITY", "STOCHASTIC", "TORNADO", "Deferred", "answer",
           "deferred_responses", "read_async"]

#: the cache is polled every 10 ms at first, doubling up to every 100 ms
POLL_FIRST_S, POLL_MAX_S = 0.01, 0.1


def deferred_responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """The OpenAPI responses of a deferred operation: ``codes`` and the 503 with its Retry-After."""
    out = responses(*codes)
    out[503] = {"description": "Service Unavailable: the answer is being computed by a queued job and was not "
                               "ready within RAILDYN_SYNC_WAIT_S (the same request answers 200 once it is), or "
                               "the job store (Redis) is unreachable",
                "headers": {"Retry-After": {"schema": {"type": "integer"}, "description": "seconds"}}}
    return out


async def read_async(store: Storage, name: str, key: str) -> dict[str, Any] | None:
    """``read`` on the API's asyncio client (no thread hop), when the app was started by a server."""
    if store.aredis is None:
        return await run_in_threadpool(read, store, name, key)
    return parse_entry(*await store.aredis.mget(entry_keys(store, name, key)[:2]))


async def answer(store: Storage, settings: Settings, spec: Deferred, key: str, request: str) -> dict[str, Any]:
    """The cached answer of ``spec`` for ``key``, queuing its computation on a miss and waiting for it up
    to ``settings.sync_wait_s``; a 503 with Retry-After past that."""
    found = await read_async(store, spec.name, key)
    if found is not None:
        return found
    await run_in_threadpool(enqueue_once, store, settings, spec.name, key, request)
    deadline = time.monotonic() + settings.sync_wait_s
    pause = POLL_FIRST_S
    while (left := deadline - time.monotonic()) > 0:
        await asyncio.sleep(min(pause, left))
        pause = min(2 * pause, POLL_MAX_S)
        found = await read_async(store, spec.name, key)
        if found is not None:
            return found
    raise ProblemError(503, f"the answer is being computed by a queued job ({spec.name}, not ready within "
                            f"{settings.sync_wait_s:g} s): send the same request again after Retry-After",
                       headers={"Retry-After": str(spec.retry_after_s)})
