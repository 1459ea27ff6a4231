"""The job counters the workers keep in Redis for ``GET /metrics`` (served by ``app.metrics``).

Workers run on other machines and every job in a forked work horse that exits after it, so a worker's
counters cannot live in its memory, nor in a Prometheus multiprocess directory (one machine's disk).
They live in Redis, which every process reaches already: each job adds its start, its end (finished or
failed, its duration and the blob bytes it wrote) in one pipelined round trip (``JobMetrics``). Any API
process reads them on a scrape (``app.metrics.RedisCollector``), with the queue depths and live workers, so
whichever process a scrape reaches answers the same numbers.

Redis keys (``P`` the key prefix)::

    P:metrics:jobs              hash    "{event}:{kind}" -> count (event started|finished|failed|retried)
    P:metrics:duration:{kind}   hash    bucket index -> count, "sum" (s, float), "count"
    P:metrics:blob_bytes        string  bytes written to the blob store
    P:metrics:done:{kind}:{t}   string  jobs finished in the 10 s slot t (expires): the recent rate
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import IO

from redis import Redis
from redis.exceptions import RedisError

from service.storage.blobs import BlobStore

log = logging.getLogger(__name__)

#: Upper bounds of the job-duration buckets, s: a 2 s test run to the 6 h job time-out.
DURATION_BUCKETS = (0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 900.0, 3600.0, 21600.0)
#: Width of the slots the recent rate is counted in, and how many complete slots it spans (60 s).
RATE_SLOT_S, RATE_SLOTS = 10, 6
EVENTS = ("started", "finished", "failed", "retried")
KINDS = ("scenario", "domain")


def _bucket(duration_s: float) -> int:
    return next((i for i, b in enumerate(DURATION_BUCKETS) if duration_s <= b), len(DURATION_BUCKETS))


class JobMetrics:
    """The counters a worker adds to, one pipelined round trip per event; never raises (a metric lost
    to a Redis fault is better than a job failed by it)."""

    def __init__(self, redis: Redis, prefix: str) -> None:
        self.redis, self.prefix = redis, prefix

    def _send(self, fill: Callable) -> None:
        try:
            pipe = self.redis.pipeline(transaction=False)
            fill(pipe)
            pipe.execute()
        except RedisError as e:
            log.debug("metrics not recorded: %s", e)

    def started(self, kind: str) -> None:
        self._send(lambda p: p.hincrby(f"{self.prefix}:metrics:jobs", f"started:{kind}", 1))

    def retried(self, kind: str) -> None:
        self._send(lambda p: p.hincrby(f"{self.prefix}:metrics:jobs", f"retried:{kind}", 1))

    def ended(self, kind: str, outcome: str, duration_s: float, blob_bytes: int = 0,
              now: float | None = None) -> None:
        """A job's end: ``outcome`` finished or failed, its duration from its start, the blob bytes."""
        slot = int((time.time() if now is None else now) // RATE_SLOT_S)

        def fill(p) -> None:
            p.hincrby(f"{self.prefix}:metrics:jobs", f"{outcome}:{kind}", 1)
            dkey = f"{self.prefix}:metrics:duration:{kind}"
            p.hincrby(dkey, str(_bucket(duration_s)), 1)
            p.hincrbyfloat(dkey, "sum", duration_s)
            p.hincrby(dkey, "count", 1)
            if blob_bytes:
                p.incrby(f"{self.prefix}:metrics:blob_bytes", blob_bytes)
            if outcome == "finished":
                rkey = f"{self.prefix}:metrics:done:{kind}:{slot}"
                p.incr(rkey)
                p.expire(rkey, RATE_SLOT_S * (RATE_SLOTS + 2))

        self._send(fill)

    def fill_counts(self, pipe, kind: str, started: int, blob_bytes: int) -> None:
        """Add ``started`` jobs and ``blob_bytes`` to ``pipe``: a chunk counts its runs in the round trip that
        finishes them (``worker.chunks``)."""
        if started:
            pipe.hincrby(f"{self.prefix}:metrics:jobs", f"started:{kind}", started)
        if blob_bytes:
            pipe.incrby(f"{self.prefix}:metrics:blob_bytes", blob_bytes)

    def counts(self, kind: str, started: int, blob_bytes: int) -> None:
        """``fill_counts`` in a round trip of its own."""
        if started or blob_bytes:
            self._send(lambda p: self.fill_counts(p, kind, started, blob_bytes))

    def blob_bytes(self, n: int) -> None:
        if n:
            self._send(lambda p: p.incrby(f"{self.prefix}:metrics:blob_bytes", n))


class MeteredBlobStore:
    """A blob store that reports the bytes of every completed ``put`` to ``on_put``."""

    def __init__(self, inner: BlobStore, on_put: Callable[[int], None]) -> None:
        self.inner, self.on_put = inner, on_put

    @property
    def url(self) -> str:  # read when asked: a deployment's store resolves its namespace on first use
        return self.inner.url

    def __getattr__(self, name: str):  # what else the inner store offers (a deployment's ``resolve``)
        return getattr(self.inner, name)

    def put(self, key: str, data: bytes) -> None:
        self.inner.put(key, data)
        self.on_put(len(data))

    def get(self, key: str) -> bytes | None:
        return self.inner.get(key)

    def open(self, key: str) -> IO[bytes] | None:
        return self.inner.open(key)

    def local_path(self, key: str) -> str | None:
        return self.inner.local_path(key)

    def delete(self, prefix: str) -> None:
        self.inner.delete(prefix)

    def children(self, prefix: str) -> list[str]:
        return self.inner.children(prefix)

    def prune(self, prefix: str) -> None:
        self.inner.prune(prefix)

    def size(self, prefix: str = "") -> int:
        return self.inner.size(prefix)

    def sweep_tmp(self, older_than_s: float) -> int:
        return self.inner.sweep_tmp(older_than_s)
