"""``GET /metrics`` in the Prometheus text format: the counters the workers keep in Redis
(``service.metrics``), read at each scrape, and the API process's request latency.

Request latency is the API process's own (a histogram in its memory, ``HttpMetrics``). With several
uvicorn processes on one machine set ``PROMETHEUS_MULTIPROC_DIR`` (prometheus_client's multiprocess mode)
and every scrape sums the processes.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING

from prometheus_client import CollectorRegistry, Histogram, generate_latest, multiprocess
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, HistogramMetricFamily, Metric
from prometheus_client.registry import Collector
from redis import Redis
from redis.exceptions import RedisError

from service.metrics import DURATION_BUCKETS, EVENTS, KINDS, RATE_SLOT_S, RATE_SLOTS

if TYPE_CHECKING:
    from starlette.types import ASGIApp, Message, Receive, Scope, Send

log = logging.getLogger(__name__)

class RedisCollector(Collector):
    """What every process shares, read from Redis at each scrape (a few round trips)."""

    def __init__(self, redis: Redis, prefix: str, queues: list[str], live_workers: Callable[[Redis], int]) -> None:
        self.redis, self.prefix, self.queues, self.live_workers = redis, prefix, queues, live_workers

    def collect(self) -> Iterator[Metric]:
        up = GaugeMetricFamily("raildyn_redis_up", "1 when the API reached Redis for this scrape, else 0")
        try:
            families = list(self._from_redis())
        except RedisError as e:
            log.warning("metrics: Redis unreachable: %s", e)
            up.add_metric([], 0)
            yield up
            return
        up.add_metric([], 1)
        yield up
        yield from families

    def _from_redis(self) -> Iterator[Metric]:
        from rq.registry import StartedJobRegistry

        from service.queue import make_queue

        p = self.prefix
        now_slot = int(time.time() // RATE_SLOT_S)
        pipe = self.redis.pipeline(transaction=False)
        pipe.hgetall(f"{p}:metrics:jobs")
        for kind in KINDS:
            pipe.hgetall(f"{p}:metrics:duration:{kind}")
        pipe.get(f"{p}:metrics:blob_bytes")
        pipe.scard(f"{p}:pending")
        for kind in KINDS:  # the last complete slots (the current one is still filling)
            pipe.mget([f"{p}:metrics:done:{kind}:{now_slot - i}" for i in range(1, RATE_SLOTS + 1)])
        jobs, *rest = pipe.execute()
        durations, (blob_bytes, pending), done = rest[:len(KINDS)], rest[len(KINDS):len(KINDS) + 2], rest[-len(KINDS):]

        depth = GaugeMetricFamily("raildyn_queue_depth", "jobs waiting in each RQ queue", labels=["queue"])
        running = GaugeMetricFamily("raildyn_queue_running", "jobs started and not ended, per queue",
                                    labels=["queue"])
        for q in self.queues:
            queue = make_queue(self.redis, q)
            depth.add_metric([q], queue.count)
            # no cleanup: a scrape only reads (the workers clean their registries)
            running.add_metric([q], StartedJobRegistry(q, connection=self.redis).get_job_count(cleanup=False))
        yield depth
        yield running
        yield GaugeMetricFamily("raildyn_tasks_pending", "accepted tasks not yet finished or failed",
                                value=int(pending or 0))
        yield GaugeMetricFamily("raildyn_workers_live", "workers on the service's queues with a recent heartbeat",
                                value=self.live_workers(self.redis))
        counts = {k.decode(): int(v) for k, v in jobs.items()}
        for event in EVENTS:
            c = CounterMetricFamily(f"raildyn_jobs_{event}", f"jobs {event}, by kind (all workers)", labels=["kind"])
            for kind in KINDS:
                c.add_metric([kind], counts.get(f"{event}:{kind}", 0))
            yield c
        h = HistogramMetricFamily("raildyn_job_duration_seconds", "wall time of a job from its start to its end, "
                                  "finished or failed", labels=["kind"])
        for kind, d in zip(KINDS, durations, strict=True):
            d = {k.decode(): v for k, v in d.items()}
            cum, buckets = 0, []
            for i, b in enumerate((*DURATION_BUCKETS, float("inf"))):
                cum += int(d.get(str(i), 0))
                buckets.append(("+Inf" if b == float("inf") else repr(b), cum))
            h.add_metric([kind], buckets, sum_value=float(d.get("sum", 0.0)))
        yield h
        rate = GaugeMetricFamily("raildyn_jobs_per_second", f"jobs finished per second over the last "
                                 f"{RATE_SLOT_S * RATE_SLOTS} s (scenarios: kind=scenario)", labels=["kind"])
        for kind, slots in zip(KINDS, done, strict=True):
            rate.add_metric([kind], sum(int(x) for x in slots if x) / (RATE_SLOT_S * RATE_SLOTS))
        yield rate
        yield CounterMetricFamily("raildyn_blob_bytes_written", "bytes written to the blob store (workers and API)",
                                  value=int(blob_bytes or 0))


def request_histogram() -> Histogram:
    """The API's request latency, by method, route template (never the raw path: ids would make a series
    each) and status class; in no global registry, so every app (and test) has its own."""
    if directory := os.environ.get("PROMETHEUS_MULTIPROC_DIR"):
        os.makedirs(directory, exist_ok=True)  # multiprocess mode writes each process's values there
    return Histogram("raildyn_http_request_duration_seconds", "API request latency, s (to the response's end)",
                     ["method", "route", "status"], registry=None,
                     buckets=(0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0))


class HttpMetrics:
    """Pure ASGI middleware timing every HTTP request into ``histogram``."""

    def __init__(self, app: ASGIApp, histogram: Histogram) -> None:
        self.app, self.histogram = app, histogram

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        t0, status = time.perf_counter(), 500

        async def send_status(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_status)
        finally:
            route = getattr(scope.get("route"), "path", None) or "unmatched"
            self.histogram.labels(scope["method"], route, f"{status // 100}xx").observe(time.perf_counter() - t0)


def exposition(collectors: Iterable[Collector], histogram: Histogram) -> bytes:
    """The text of one scrape: ``collectors`` and the request latency (every process's, in multiprocess mode)."""
    registry = CollectorRegistry(auto_describe=False)
    for c in collectors:
        registry.register(c)
    if os.environ.get("PROMETHEUS_MULTIPROC_DIR"):
        multiprocess.MultiProcessCollector(registry)
    else:
        registry.register(histogram)
    return generate_latest(registry)
