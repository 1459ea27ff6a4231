"""``python -m worker [--burst]``: one RQ worker on the service's queues, core warmed up before forking.

The worker outlives Redis: started before Redis, it waits for it; when Redis goes away or hangs under it
(RQ's work loop then quits), it reconnects with exponential back-off and serves again as a new RQ worker.
A job cut short by the outage is retried by RQ or, once silent for ``lost_after_s``, re-enqueued by the
API's sweep.

Liveness is RQ's own: the worker process beats every ``job_monitoring_interval`` while its work horse
runs (the job's ``last_heartbeat``) and every ``worker_ttl - 15`` s while idle.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import math
import random
import signal
import sys
import time
from urllib.parse import urlparse

from redis import Redis
from redis.backoff import ExponentialBackoff
from redis.exceptions import ConnectionError as RedisConnectionError
from redis.exceptions import RedisError
from redis.exceptions import TimeoutError as RedisTimeoutError
from redis.retry import Retry
from rq import Worker
from rq.serializers import JSONSerializer

from service.config import Settings, get_settings
from service.deployment import DeploymentConflict, open_deployment_store
from service.logging_json import configure_logging
from service.queue import make_queue
from service.redis_url import config_error, redact

log = logging.getLogger("worker")


def warm_up() -> None:
    """Load and compile the core once in this parent process; every forked work horse inherits it."""
    t0 = time.perf_counter()
    import raildyn_core
    import raildyn_core.simulation.simulate  # noqa: F401  (loaded here so no job pays the import)

    warmup = getattr(raildyn_core, "warmup", None)
    if warmup is None:  # an older core: jobs load the compiled kernels themselves
        log.warning("raildyn_core.warmup() not found: each job loads the compiled kernels itself")
        return
    warmup()
    log.info("core warmed up in %.1f s", time.perf_counter() - t0)


def preload_blob_store(url: str) -> None:
    """Import the fsspec protocol package of an object-store URL before forking: each work horse would
    import s3fs and aiobotocore again (about a second a job here); no connection is opened."""
    scheme = urlparse(url).scheme
    if scheme and scheme != "file":
        import fsspec

        fsspec.get_filesystem_class(scheme)


def connect(url: str, settings: Settings) -> Redis:
    """A connection that fails fast (RQ raises its socket timeout above its blocking dequeue)."""
    # one quick retry only: redis-py's default (3, up to 10 s apart) would keep a worker on a hung Redis
    # for minutes before RQ's loop sees the error and this module reconnects
    return Redis.from_url(url, socket_connect_timeout=5, socket_keepalive=True, health_check_interval=10,
                          retry=Retry(ExponentialBackoff(cap=2.0, base=0.2), 1))


def monitoring_interval_s(settings: Settings) -> int:
    """RQ's job monitoring interval: whole seconds (RQ arms it with signal.alarm), at least 1."""
    return max(1, math.ceil(settings.heartbeat_interval_s))


class Backoff:
    """Exponential back-off with jitter, 0.5 s doubling up to ``cap_s``; ``reset`` after a success."""

    def __init__(self, cap_s: float) -> None:
        self.cap_s, self.delay = cap_s, 0.5

    def next_delay(self) -> float:
        d = min(self.cap_s, self.delay) * random.uniform(0.8, 1.2)
        self.delay = min(self.cap_s, self.delay * 2)
        return d

    def reset(self) -> None:
        self.delay = 0.5


class _Stop(Exception):
    pass


def main(argv: list[str] | None = None) -> int:
    settings = get_settings()
    p = argparse.ArgumentParser(prog="python -m worker", description=__doc__.split("\n\n")[0])
    p.add_argument("--burst", action="store_true", help="exit when the queues are empty")
    p.add_argument("--url", default=settings.redis_url, help="Redis URL (default: RAILDYN_REDIS_URL)")
    p.add_argument("--queues", nargs="+", default=settings.queues,
                   help="queues to serve, in priority order")
    p.add_argument("--name", default=None, help="worker name (default: RQ's random one)")
    p.add_argument("--log-level", default="INFO")
    p.add_argument("--no-warmup", action="store_true", help="skip compiling the core before forking")
    args = p.parse_args(argv)

    logging.basicConfig(level=args.log_level, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    configure_logging(settings.log_format)
    where = redact(args.url)  # the URL as logs may show it: no password
    from raildyn_core.simulation.memory import keep_freed_memory

    keep_freed_memory()  # before forking: every work horse inherits it (raildyn_core/simulation/memory.py)
    for module in ("worker.jobs", "worker.chunks"):  # RQ imports a job's function in each horse: 4 ms a job
        importlib.import_module(module)
    if not args.no_warmup:
        warm_up()
        from worker.analyses import warm_up as warm_up_analyses

        warm_up_analyses()
    preload_blob_store(settings.blob_url)

    # SIGTERM/SIGINT while waiting for Redis end the process; inside work() RQ installs its own handlers
    def _stop(signum, frame):
        raise _Stop()

    backoff = Backoff(settings.worker_reconnect_max_s)
    try:
        while True:
            signal.signal(signal.SIGTERM, _stop)
            signal.signal(signal.SIGINT, _stop)
            conn = connect(args.url, settings)
            try:
                conn.ping()
            except RedisError as e:
                conn.close()
                fatal = config_error(args.url, e)
                if fatal is not None:  # waiting cannot fix credentials or a TLS set-up
                    log.error("%s", fatal)
                    return 2
                delay = backoff.next_delay()
                log.warning("Redis at %s unreachable (%s); retrying in %.1f s", where, e, delay)
                time.sleep(delay)
                continue
            backoff.reset()
            try:  # refuse to serve on a blob store another deployment claims (service.deployment)
                open_deployment_store(conn, settings.key_prefix, settings.blob_url)
            except DeploymentConflict as e:
                log.error("%s", e)
                conn.close()
                return 2
            worker = Worker([make_queue(conn, q) for q in args.queues], connection=conn,
                            name=args.name, serializer=JSONSerializer, worker_ttl=settings.worker_ttl_s,
                            job_monitoring_interval=monitoring_interval_s(settings))
            try:
                worker.work(burst=args.burst, logging_level=args.log_level)
            except (RedisConnectionError, RedisTimeoutError) as e:  # at registration or teardown
                log.warning("worker %s lost Redis: %s", worker.name, e)
            except ValueError as e:  # RQ: "There exists an active worker named ..." (a fixed --name)
                log.warning("worker %s cannot register yet: %s", worker.name, e)
            finally:
                conn.close()
            # SIGTERM/SIGINT: RQ finished (or abandoned) the job and quit; an idle worker's warm shutdown
            # only sets the date (RQ raises StopRequested without _stop_requested)
            if worker._stop_requested or worker._shutdown_requested_date is not None:
                return 0
            if args.burst and _reachable(args.url, settings):
                return 0  # the queues are empty
            # RQ's loop quit on an error (Redis gone or hung): start over as a new worker
            delay = backoff.next_delay()
            log.warning("worker %s stopped serving; reconnecting in %.1f s", worker.name, delay)
            time.sleep(delay)
    except (_Stop, KeyboardInterrupt):
        return 0


def _reachable(url: str, settings: Settings) -> bool:
    conn = connect(url, settings)
    try:
        return bool(conn.ping())
    except RedisError:
        return False
    finally:
        conn.close()


if __name__ == "__main__":
    sys.exit(main())
