"""A batch through the deployment of several machines, on loopback (not run by the tests):

    .venv/bin/python bench/deploy_s3.py [--scenarios 200] [--workers 2] [--duration 2]

Starts its own redis-server with a password (``requirepass``), moto's standalone S3 server with a
bucket (``moto[server]``), one uvicorn process and ``--workers`` ``python -m worker`` processes, all with
``RAILDYN_REDIS_URL=redis://:<password>@...`` and ``RAILDYN_BLOB_URL=s3://bucket/prefix`` and the
standard ``AWS_*`` variables; submits one batch of distinct short scenarios (both models) and prints:
the time from POST to the last scenario finished, scenarios/s, the objects and bytes in the bucket,
and the ``/metrics`` lines an operator graphs (no buckets). Every process it starts is stopped.
"""

from __future__ import annotations

import argparse
import os
import secrets
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.redis_server import RedisServer, free_port  # noqa: E402  (the tests' own server helpers)
from tests.s3_server import S3Server  # noqa: E402


def scenario(i: int, duration_s: float) -> dict:
    """Distinct short harmonic scenarios (each its own speed, all below the linear critical speed)."""
    return {"speed_kmh": 100 + 0.01 * i, "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22},
            "duration_s": duration_s, "sample_rate_hz": 100}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenarios", type=int, default=200)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--duration", type=float, default=2.0, help="simulated seconds of each scenario")
    p.add_argument("--timeout", type=float, default=1800.0)
    args = p.parse_args()

    password = secrets.token_hex(16)
    redis = RedisServer(password=password)
    s3 = S3Server(bucket="raildyn-bench")
    procs: list[subprocess.Popen] = []
    logs = Path(tempfile.mkdtemp(prefix="raildyn-deploy-bench-"))
    try:
        redis.start()
        s3.start()
        prefix = "bench"
        env = {**os.environ, **s3.env, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(ROOT / ".numba_cache"),
               "RAILDYN_REDIS_URL": f"redis://:{password}@127.0.0.1:{redis.port}/0",
               "RAILDYN_BLOB_URL": f"s3://{s3.bucket}/{prefix}", "RAILDYN_MAX_BATCH_SIZE": "5000"}
        port = free_port()
        base = f"http://127.0.0.1:{port}"
        with (logs / "api.log").open("w") as out:
            procs.append(subprocess.Popen([sys.executable, "-m", "uvicorn", "app.main:app", "--host", "127.0.0.1",
                                           "--port", str(port), "--log-level", "warning"], cwd=ROOT, env=env,
                                          stdout=out, stderr=subprocess.STDOUT))
        for i in range(args.workers):
            with (logs / f"worker-{i}.log").open("w") as out:
                procs.append(subprocess.Popen([sys.executable, "-m", "worker", "--log-level", "WARNING"], cwd=ROOT,
                                              env=env, stdout=out, stderr=subprocess.STDOUT))
        http = httpx.Client(base_url=base, timeout=60)
        deadline = time.monotonic() + 120
        while True:
            try:
                if http.get("/health").json().get("workers") == args.workers:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"API or workers did not come up (logs in {logs})")
            time.sleep(0.2)

        body = {"title": "deploy bench", "scenarios": [scenario(i, args.duration) for i in range(args.scenarios)]}
        t0 = time.perf_counter()
        r = http.post("/batches", json=body)
        r.raise_for_status()
        batch = r.json()
        accepted_s = time.perf_counter() - t0
        while True:
            state = http.get(f"/batches/{batch['id']}", params={"include_results": "false"}).json()
            if state["finished"] + state["failed"] == args.scenarios:
                break
            if time.perf_counter() - t0 > args.timeout:
                raise RuntimeError(f"batch not done after {args.timeout} s: {state}")
            time.sleep(0.25)
        wall = time.perf_counter() - t0
        objects = s3.objects(prefix + "/")
        metrics = http.get("/metrics").text
        print(f"batch of {args.scenarios} scenarios ({args.duration:g} s of both models each), {args.workers} workers, "
              f"Redis with a password, blobs on S3 (moto server on loopback)")
        print(f"  accepted in {accepted_s:.2f} s; all ended in {wall:.1f} s: {state['finished']} finished, "
              f"{state['failed']} failed; {args.scenarios / wall:.2f} scenarios/s")
        stored = sum(objects.values())
        print(f"  bucket: {len(objects)} objects, {stored} bytes ({stored / 1e6:.1f} MB, "
              f"{stored / args.scenarios / 1e3:.0f} kB per scenario)")
        print("  /metrics (without histogram buckets):")
        for line in metrics.splitlines():
            if line.startswith("raildyn_") and "_bucket{" not in line:
                print("    " + line)
        subprocess.run(["uptime"], check=False)
        return 0 if state["failed"] == 0 else 1
    finally:
        for proc in procs:
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
        s3.stop()
        redis.stop()


if __name__ == "__main__":
    sys.exit(main())
