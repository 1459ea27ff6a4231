"""What a cache miss of a synchronous analysis costs the API process (issue 22, item 5; service.deferred):
its CPU time (utime + stime of the uvicorn process, all threads, 10 ms ticks) and the wall time of the
request, with one idle worker beside it. Each analysis is asked twice with inputs no cache holds: the
first miss of a fresh API process (it loads the core's kernels, when it computes), then a warm miss.

    .venv/bin/python bench/sync_miss.py                   # this checkout
    .venv/bin/python bench/sync_miss.py --root /tmp/old   # another checkout (git archive of a commit)

Its own redis-server on a free loopback port (tests/redis_server.py), one worker and uvicorn from the
checkout under test; nothing else is touched.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import httpx

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE))

from tests.redis_server import RedisServer, free_port  # noqa: E402

#: (label, method, path, first miss's body, warm miss's body)
CASES = [
    ("modes, paper cone", "/analysis/modes", {"speed_kmh": 151}, {"speed_kmh": 152}),
    ("modes, S1002/60E1", "/analysis/modes",
     {"speed_kmh": 150, "contact_geometry": {"linearisation_amplitude_mm": 2.1}},
     {"speed_kmh": 150, "contact_geometry": {"linearisation_amplitude_mm": 2.2}}),
    ("critical speed, paper", "/analysis/critical-speed", {"vehicle": {"k_yb": 2.11e6}}, {"vehicle": {"k_yb": 2.12e6}}),
    ("critical speed, S1002/60E1", "/analysis/critical-speed", {"contact_geometry": {"rail_inclination": 0.021}},
     {"contact_geometry": {"rail_inclination": 0.022}}),
    ("sensitivity", "/analysis/sensitivity", {"vehicle": {"k_yb": 2.13e6}}, {"vehicle": {"k_yb": 2.14e6}}),
    ("tornado.png", "/analysis/sensitivity/tornado.png", {"vehicle": {"k_yb": 2.15e6}}, {"vehicle": {"k_yb": 2.16e6}}),
    ("stochastic", "/analysis/stochastic", {"speed_kmh": 151, "track": {"type": "random", "quality": "QN1"}},
     {"speed_kmh": 152, "track": {"type": "random", "quality": "QN1"}}),
    ("conicity", "/analysis/conicity", {"rail_inclination": 0.031}, {"rail_inclination": 0.032}),
]


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--root", type=Path, default=HERE, help="checkout to serve (default: this one)")
    args = p.parse_args()
    root = args.root.resolve()
    redis = RedisServer()
    redis.start()
    env = dict(os.environ, PYTHONPATH=str(root), RAILDYN_REDIS_URL=redis.url, RAILDYN_SYNC_WAIT_S="60",
               RAILDYN_BLOB_URL=str(Path(redis.dir) / "blobs"),
               NUMBA_CACHE_DIR=str(HERE / ".numba_cache"))
    port = free_port()
    procs = [subprocess.Popen([sys.executable, "-m", "worker", "--log-level", "WARNING"], cwd=root, env=env),
             subprocess.Popen([sys.executable, "-m", "uvicorn", "app.main:app", "--port", str(port),
                               "--host", "127.0.0.1", "--log-level", "warning"], cwd=root, env=env)]
    api = procs[1].pid
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(300):
            try:
                if httpx.get(url + "/health", timeout=2).status_code == 200:  # 200: the worker is up too
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        time.sleep(2)  # let the worker's warm-up end before timing
        print(f"{root}: API process CPU and wall time of a miss (one idle worker)")
        print(f"{'analysis':28} {'first miss cpu/wall s':>22} {'warm miss cpu/wall s':>22}")
        with httpx.Client(base_url=url, timeout=120) as c:
            for label, path, first, warm in CASES:
                cells = []
                for body in (first, warm):
                    c0, w0 = cpu_s(api), time.perf_counter()
                    r = c.post(path, json=body)
                    wall, cpu = time.perf_counter() - w0, cpu_s(api) - c0
                    cells.append(f"{cpu:9.2f} /{wall:6.2f}" + ("" if r.status_code == 200 else f" {r.status_code}"))
                print(f"{label:28} {cells[0]:>22} {cells[1]:>22}")
    finally:
        for pr in procs:
            pr.terminate()
            pr.wait(20)
        redis.stop()


if __name__ == "__main__":
    main()
