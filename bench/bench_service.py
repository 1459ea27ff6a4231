"""Benchmark of the service on this machine, loopback only (not run by the tests).

    .venv/bin/python bench/bench_service.py [--only accept,throughput,poll,sweep,batch] [--api-workers 2]

Starts a redis-server of its own (a free port, a temporary directory; or ``--redis-url`` to a DB it may
flush), a blob directory of its own, uvicorn and ``python -m worker`` processes, and prints:

1. accept: the time to accept a batch of 1000 and of 10000 scenarios, each at its own speed (POST /batches
   until the 202, no worker), on a service that has seen the vehicle (not the speeds), the speeds close
   together and spread over 60-240 km/h;
2. throughput: short scenarios (2 s of both models) with 1 and then 2 workers, and their ratio;
3. poll: GET /scenarios/{id} of a finished scenario beside a trivial endpoint of the same app (a route
   added by this script that touches neither Redis nor the disk), in the same run: p50/p99 at 10
   keep-alive clients and requests/s at 100;
4. sweep: a batch of ``--sweep`` (400) random-track scenarios of 20 s, both models, end to end (submit,
   two workers already warm: they have run one scenario of the vehicle; all finished; results CSV), and
   the same scenarios in this process with the library one after another (half before the service's
   sweep, half after): both rates and the service / library ratio from the one run, the CPU time per
   scenario of the workers (their work horses included), Redis, the API and this client beside the
   library's, Redis memory and blob-store bytes per scenario;
5. batch: GET /batches/{id} of a 2000-scenario batch (``--batch``) at 100 keep-alive clients, requests/s
   and p50/p99, each of the default page (counts and the first 100 rows), ``include_results=false`` and
   the trivial endpoint beside them (the machine's yardstick):
   first while every scenario is queued (no worker), then once all have finished (two workers). Not in
   the default ``--only``: running the batch takes minutes.

Counts and time are bounded by the options; every process it starts is stopped at the end.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx
from redis import Redis

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.proc_cpu import redis_cpu_s, tree_cpu_s  # noqa: E402
from service.config import Settings  # noqa: E402
from service.deployment import DeploymentBlobs  # noqa: E402
from tests.service.utils import LiveServer, Workers, wait_until  # noqa: E402

TRIVIAL = "/bench/trivial"


class PatientServer(LiveServer):
    """``LiveServer`` that waits up to 3 minutes for uvicorn (a loaded machine spawns its processes slowly),
    and stops it when it never answers."""

    def __init__(self, *args, **kw) -> None:
        try:
            super().__init__(*args, **kw)
        except AssertionError:
            try:
                wait_until(self._up, 150, what="uvicorn to answer")
            except BaseException:
                self.stop()
                raise


def trivial_app():
    """``uvicorn --factory bench.bench_service:trivial_app``: the service's app plus one route that
    touches neither Redis nor the disk, the yardstick of the polling figures."""
    from fastapi import Response

    from app.main import create_app

    app = create_app()

    @app.get(TRIVIAL, include_in_schema=False)
    async def trivial() -> Response:
        return Response(b'{"status":"ok"}', media_type="application/json")

    return app


def scenario(i: int, duration_s: float = 2.0) -> dict:
    """Distinct short harmonic scenarios (each speed its own, 100-130 km/h for i < 30 000: all below
    the critical speed, so every one runs both models)."""
    return {"speed_kmh": 100 + 0.001 * i,
            "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22},
            "duration_s": duration_s, "sample_rate_hz": 100}


def batch_state(http: httpx.Client, batch_id: str) -> dict:
    return http.get(f"/batches/{batch_id}", params={"include_results": "false"}).json()


def bench_accept(base_url: str, n: int, offset: int, wide: bool = False) -> float:
    """Seconds to accept n scenarios at n new speeds on a service that has seen the vehicle: each API process
    has accepted one scenario of it first (at another speed). ``wide``: the speeds spread over 60-240 km/h,
    so the admission's table of the vehicle gets a grid point per km/h on the way (``app.linear_setup``)."""
    for _ in range(8):  # new connections: each uvicorn worker process gets one, most likely
        with httpx.Client(base_url=base_url, timeout=120) as fresh:
            fresh.post("/scenarios", json=scenario(99_999)).raise_for_status()
    scs = [scenario(offset + i) for i in range(n)]
    if wide:
        for i, sc in enumerate(scs):
            sc["speed_kmh"] = 60.0 + 180.0 * (i + 0.5) / n
    with httpx.Client(base_url=base_url, timeout=120) as http:
        t0 = time.perf_counter()
        r = http.post("/batches", json={"title": "accept", "scenarios": scs})
        dt = time.perf_counter() - t0
    r.raise_for_status()
    assert r.json()["new"] == n, r.json()
    return dt


def run_batch(settings: Settings, http: httpx.Client, n_workers: int, scenarios: list[dict],
              timeout_s: float) -> tuple[str, float]:
    """Submit ``scenarios`` as one batch, run it on ``n_workers`` workers; (batch id, wall time to all
    finished). Refuses to report a time when any scenario failed."""
    workers = Workers(settings)
    workers.start(n_workers)
    try:
        t0 = time.perf_counter()
        batch = http.post("/batches", json={"scenarios": scenarios})
        batch.raise_for_status()
        batch_id = batch.json()["id"]
        wait_until(lambda: batch_state(http, batch_id)["status"] == "finished", timeout_s, 0.2, what="the batch")
        dt = time.perf_counter() - t0
    finally:
        workers.stop_all()
    state = batch_state(http, batch_id)
    if state["failed"]:
        raise RuntimeError(f"{state['failed']} of {len(scenarios)} scenarios failed: the figures would be "
                           "meaningless")
    return batch_id, dt


async def bench_latency(port: int, path: str, clients: int, per_client: int) -> tuple[list[float], float]:
    """Latencies of ``clients`` keep-alive connections each sending ``per_client`` GETs one after the
    other, and the wall time of them all, s.

    A bare HTTP/1.1 client on asyncio streams: on a 2-CPU machine httpx's connection pool spends more CPU
    per request than the server does, so it would measure itself.
    """
    request = f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n".encode()

    async def one_client() -> list[float]:
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        out = []
        for _ in range(per_client):
            t0 = time.perf_counter()
            writer.write(request)
            head = await reader.readuntil(b"\r\n\r\n")
            status = int(head.split(b" ", 2)[1])
            length = next(int(line.split(b":")[1]) for line in head.split(b"\r\n")
                          if line.lower().startswith(b"content-length:"))
            await reader.readexactly(length)
            out.append(time.perf_counter() - t0)
            if status != 200:
                raise RuntimeError(f"GET {path}: HTTP {status}")
        writer.close()
        return out

    t0 = time.perf_counter()
    runs = await asyncio.gather(*(one_client() for _ in range(clients)))
    return [x for run in runs for x in run], time.perf_counter() - t0


def percentile(xs: list[float], q: int) -> float:
    return statistics.quantiles(xs, n=100, method="inclusive")[q - 1] if len(xs) > 1 else xs[0]


def bench_poll(settings: Settings, http: httpx.Client, port: int, api_workers: int, requests: int) -> None:
    sid = http.post("/scenarios", json=scenario(0)).json()["id"]
    workers = Workers(settings)
    workers.start(1)
    try:
        wait_until(lambda: http.get(f"/scenarios/{sid}").json()["status"] == "finished", 60)
    finally:
        workers.stop_all()
    size = len(http.get(f"/scenarios/{sid}").content)
    print(f"poll: GET /scenarios/{{id}} of a finished scenario ({size} bytes) beside GET {TRIVIAL}, "
          f"{api_workers} uvicorn process(es)")
    paths = {"status": f"/scenarios/{sid}", "trivial": TRIVIAL}
    asyncio.run(bench_latency(port, paths["status"], 10, 50))  # warm every process and connection
    for clients in (10, 100):
        per_client = max(requests // clients, 20)
        rates = {}
        for name, path in paths.items():
            lat, wall = asyncio.run(bench_latency(port, path, clients, per_client))
            rates[name] = len(lat) / wall
            print(f"  {clients:3d} clients, {name:7s}: {len(lat)} requests, p50 {1000 * percentile(lat, 50):.1f} ms, "
                  f"p99 {1000 * percentile(lat, 99):.1f} ms, {rates[name]:.0f} req/s")
        print(f"  {clients:3d} clients: status / trivial throughput {rates['status'] / rates['trivial']:.2f}")


def sweep_scenario(i: int) -> dict:
    """A random-track scenario of 20 s, both models, its own seed (the sweep of issue 24)."""
    return {"speed_kmh": 160.0, "track": {"type": "random", "quality": "QN1", "seed": 1000 + i},
            "duration_s": 20, "models": ["linear", "nonlinear"]}


def bench_sweep(settings: Settings, http: httpx.Client, redis: Redis, n: int, timeout_s: float,
                api_pid: int | None = None) -> None:
    """n random-track scenarios through the service on two warm workers, then the same n in this process
    with the library, one after another; both rates and their ratio from this one run."""
    from raildyn_core import warmup
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import simulate

    scenarios = [sweep_scenario(i) for i in range(n)]

    def library(scs: list[dict]) -> tuple[float, float]:
        """Wall and CPU seconds of the library's runs of ``scs`` in this process, one after another."""
        t1, c1 = time.perf_counter(), time.process_time()
        for sc in scs:
            simulate(Scenario.model_validate(sc))
        return time.perf_counter() - t1, time.process_time() - c1

    # the library's half before the service and half after: a machine whose load drifts (other sessions'
    # test suites) then weighs on both alike, not on whichever ran in its busier minutes
    warmup()
    simulate(Scenario.model_validate(sweep_scenario(n + 1)))  # the library warm too: one run of the vehicle
    half = n // 2
    lib_wall0, lib_cpu0 = library(scenarios[:half])
    redis.flushdb()
    blobs = DeploymentBlobs(redis, settings.key_prefix, settings.blob_url)  # the service's namespace
    workers = Workers(settings)
    workers.start(2)
    try:  # warm: the service has run one scenario of the vehicle (each worker warms its core at start)
        warm = http.post("/scenarios", json=sweep_scenario(n + 1))
        warm.raise_for_status()
        wait_until(lambda: http.get(f"/scenarios/{warm.json()['id']}").json()["status"] == "finished", timeout_s,
                   0.2, what="the warm-up scenario")
        mem0, blob0 = redis.info("memory")["used_memory"], blobs.size()
        cpu0 = {"workers": sum(tree_cpu_s(p.pid) for p in workers.procs), "redis": redis_cpu_s(redis),
                "api": tree_cpu_s(api_pid) if api_pid else 0.0, "bench client": time.process_time()}
        t0 = time.perf_counter()
        batch = http.post("/batches", json={"scenarios": scenarios})
        batch.raise_for_status()
        accepted = time.perf_counter() - t0
        batch_id = batch.json()["id"]
        wait_until(lambda: batch_state(http, batch_id)["status"] in ("finished", "failed"), timeout_s, 0.2,
                   what="the batch")
        with http.stream("GET", f"/batches/{batch_id}/results", params={"format": "csv"}) as r:
            r.raise_for_status()
            lines = sum(chunk.count("\n") for chunk in r.iter_text())
        wall = time.perf_counter() - t0
        cpu = {"workers": sum(tree_cpu_s(p.pid) for p in workers.procs), "redis": redis_cpu_s(redis),
               "api": tree_cpu_s(api_pid) if api_pid else 0.0, "bench client": time.process_time()}
    finally:
        workers.stop_all()
    state = batch_state(http, batch_id)
    if state["failed"] or lines != n + 1:
        raise RuntimeError(f"{state['failed']} failed, {lines} CSV lines for {n} scenarios: no figures to report")
    jobs = sum(1 for k in redis.scan_iter("rq:job:*") if k.count(b":") == 2) - 1  # less the warm-up's
    time.sleep(1.0)
    mem = redis.info("memory")["used_memory"] - mem0
    blob = blobs.size() - blob0

    inproc, lib_cpu = library(scenarios[half:])  # the second half after the service, the first before it
    inproc, lib_cpu = inproc + lib_wall0, lib_cpu + lib_cpu0
    service_rate, library_rate = n / wall, n / inproc
    print(f"sweep: {n} random-track scenarios (QN1, 20 s, both models) through the service, 2 warm workers, in "
          f"{jobs} RQ jobs (accepted in {accepted:.2f} s), results CSV read: {wall:.1f} s, {service_rate:.2f} "
          "scenarios/s")
    print("  the library in this process, one after another (half before the service, half after): "
          f"{inproc:.1f} s, {library_rate:.2f} scenarios/s")
    print(f"  service / library: {service_rate / library_rate:.2f} (2 workers on {os.cpu_count()} CPUs, load "
          f"average {os.getloadavg()[0]:.1f})")
    used = {k: cpu[k] - cpu0[k] for k in cpu}
    print("  CPU per scenario: " + ", ".join(f"{k} {1000 * v / n:.1f} ms" for k, v in used.items())
          + f"; the library {1000 * lib_cpu / n:.1f} ms; service total / library "
          f"{sum(used.values()) / lib_cpu:.2f}")
    print(f"  Redis used_memory +{mem / n / 1000:.1f} kB per scenario (RQ's finished jobs included), "
          f"blob store +{blob / n / 1000:.1f} kB per scenario")


def bench_batch_status(settings: Settings, http: httpx.Client, port: int, n: int, requests: int,
                       timeout_s: float) -> None:
    """GET /batches/{id} of an n-scenario batch at 100 clients, queued and then finished."""
    r = http.post("/batches", json={"title": "status", "scenarios": [scenario(50_000 + i, 0.5) for i in range(n)]})
    r.raise_for_status()
    batch_id = r.json()["id"]
    time.sleep(settings.enqueue_grace_s + 1)  # past the grace: every read reconciles unfinished records

    def measure(state: str) -> None:
        for query in ("", "?include_results=false", None):
            path = f"/batches/{batch_id}{query}" if query is not None else TRIVIAL  # the yardstick
            try:
                asyncio.run(bench_latency(port, path, 10, 5))  # warm every process and connection
                lat, wall = asyncio.run(bench_latency(port, path, 100, max(requests // 100, 5)))
            except RuntimeError as e:  # a 503 (Redis timed out under the load): no rate to report
                print(f"  {state:8s} GET {path}: failed, {e}")
                continue
            name = "trivial" if query is None else path.split("/")[-1][32:] or "(default page)"
            print(f"  {state:8s} GET {name}: {len(lat)} requests at 100 "
                  f"clients, p50 {1000 * percentile(lat, 50):.1f} ms, p99 {1000 * percentile(lat, 99):.1f} ms, "
                  f"{len(lat) / wall:.0f} req/s")

    size = len(http.get(f"/batches/{batch_id}").content)
    print(f"batch status: GET /batches/{{id}} of a {n}-scenario batch (default page {size} bytes)")
    measure("queued")
    workers = Workers(settings)
    workers.start(2)
    try:
        wait_until(lambda: batch_state(http, batch_id)["status"] == "finished", timeout_s, 1.0, what="the batch")
    finally:
        workers.stop_all()
    measure("finished")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--redis-url", default=None, help="a DB the bench may flush (default: a redis-server of its own)")
    p.add_argument("--only", default="accept,throughput,poll,sweep", help="comma-separated parts to run")
    p.add_argument("--accept", default="1000,10000", help="comma-separated sizes of the accepted batches")
    p.add_argument("--scenarios", type=int, default=200, help="scenarios per throughput run")
    p.add_argument("--sweep", type=int, default=400, help="scenarios of the end-to-end sweep")
    p.add_argument("--requests", type=int, default=4000, help="GET requests per polling measurement")
    p.add_argument("--batch", type=int, default=2000, help="scenarios of the batch whose status is polled")
    p.add_argument("--timeout", type=float, default=900, help="limit of each batch run, s")
    p.add_argument("--chunk-target", type=float, default=Settings().chunk_target_s,
                   help="RAILDYN_CHUNK_TARGET_S of the service (0: one RQ job per scenario, as before chunks)")
    p.add_argument("--api-workers", type=int, default=2, help="uvicorn worker processes")
    args = p.parse_args(argv)
    parts = set(args.only.split(","))

    server = None
    if args.redis_url is None:
        from tests.redis_server import RedisServer

        server = RedisServer()
        server.start()
        args.redis_url = server.url
    blob_dir = tempfile.mkdtemp(prefix="raildyn-bench-blobs-")
    settings = Settings(redis_url=args.redis_url, blob_url=blob_dir, max_batch_size=max(10_000, args.sweep),
                        max_queued_per_key=1_000_000, chunk_target_s=args.chunk_target)
    redis = Redis.from_url(args.redis_url)
    redis.flushdb()
    try:
        service = PatientServer(settings, "--factory", "--workers", str(args.api_workers),
                                app="bench.bench_service:trivial_app")
    except BaseException:  # not up in time (a loaded machine): leave no Redis behind
        if server is not None:
            server.stop()
        raise
    try:
        with httpx.Client(base_url=service.url, timeout=120) as http:
            if "accept" in parts:
                for k, n in enumerate(int(x) for x in args.accept.split(",")):
                    for wide in (False, True):
                        dt = bench_accept(service.url, n, 12_000 + 3_000 * k, wide)  # new speeds each time
                        span = "60-240" if wide else f"{112 + 3 * k:g}-{112 + 3 * k + 0.001 * n:g}"
                        print(f"accept a batch of {n} at {n} new speeds ({span} km/h), vehicle seen: {dt:.2f} s "
                              f"({n / dt:.0f} scenarios/s)")
                        redis.flushdb()
            if "throughput" in parts:
                rates = {}
                for i, n_workers in enumerate((1, 2)):
                    sc = [scenario(10_000 * (i + 1) + j) for j in range(args.scenarios)]
                    rates[n_workers] = args.scenarios / run_batch(settings, http, n_workers, sc, args.timeout)[1]
                    print(f"throughput, {n_workers} worker(s): {rates[n_workers]:.1f} scenarios/s "
                          f"({args.scenarios} scenarios of 2 s, both models)")
                print(f"scaling 2 workers / 1 worker: {rates[2] / rates[1]:.2f} (on {os.cpu_count()} CPUs)")
            if "poll" in parts:
                bench_poll(settings, http, service.port, args.api_workers, args.requests)
            if "sweep" in parts:
                bench_sweep(settings, http, redis, args.sweep, args.timeout, service.proc.pid)
            if "batch" in parts:
                bench_batch_status(settings, http, service.port, args.batch, args.requests, args.timeout)
    finally:
        service.stop()
        redis.flushdb()
        if server is not None:
            server.stop()
        shutil.rmtree(blob_dir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
