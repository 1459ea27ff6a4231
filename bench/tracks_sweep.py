"""Closing-note numbers of issue 26: a recording-style file of a few km through a 20-speed sweep by id
(not run by the tests).

    .venv/bin/python bench/tracks_sweep.py [--km 3] [--speeds 20] [--run]

Starts a redis-server of its own (free port, temporary directory) and the app in-process, uploads a
recording (chainage in km, two rails in mm with the gauge offset, a gauge column; 0.25 m steps; the
alignment a sum of sines of 3-150 m), submits a sweep of linear runs by ``track_id`` and prints: the
CSV bytes, the time to accept the upload and the batch, Redis bytes (MEMORY USAGE) of the track and of
the scenario records (each keeps the track's id, not its samples); with ``--run`` also one worker's wall
time for the batch, the blob-store bytes and the results' Redis bytes.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fastapi.testclient import TestClient  # noqa: E402
from redis import Redis  # noqa: E402

from app.main import create_app  # noqa: E402
from service.config import Settings  # noqa: E402
from tests.redis_server import RedisServer  # noqa: E402


def recording(km: float, step_m: float = 0.25, seed: int = 1) -> str:
    rng = np.random.default_rng(seed)
    x = np.arange(0.0, km * 1000 + 1e-9, step_m)
    lam = rng.uniform(3.0, 150.0, 40)
    z = sum(rng.uniform(0.05, 0.6) * np.sin(2 * np.pi * x / L + rng.uniform(0, 6.3)) for L in lam)
    g = 1435.0 + 0.5 * np.sin(2 * np.pi * x / 37.0)
    rows = [f"{a / 1000:.5f};{b + gg / 2:.2f};{b - gg / 2:.2f};{gg:.2f}" for a, b, gg in zip(x, z, g, strict=True)]
    return "km;left_mm;right_mm;gauge_mm\n" + "\n".join(rows) + "\n"


def memory(r: Redis, pattern: str) -> tuple[int, int]:
    """(keys, bytes) of the keys matching the pattern (MEMORY USAGE, every field counted)."""
    keys = list(r.scan_iter(match=pattern, count=1000))
    return len(keys), sum(int(r.memory_usage(k, samples=0) or 0) for k in keys)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--km", type=float, default=3.0)
    ap.add_argument("--speeds", type=int, default=20)
    ap.add_argument("--run", action="store_true", help="also run the batch with one worker")
    a = ap.parse_args()
    server = RedisServer()
    server.start()
    blobs = Path(tempfile.mkdtemp(prefix="raildyn-tracks-blobs-"))
    workers = None
    try:
        settings = Settings(redis_url=server.url, blob_url=str(blobs), max_batch_size=1000)
        r = Redis.from_url(server.url)
        text = recording(a.km)
        body = {"name": "bench", "csv": text, "delimiter": ";", "chainage_column": "km", "chainage_unit": "km",
                "alignment_columns": ["left_mm", "right_mm"], "alignment_unit": "mm", "gauge_column": "gauge_mm"}
        with TestClient(create_app(settings)) as c:
            t0 = time.perf_counter()
            up = c.post("/tracks", json=body)
            t_up = time.perf_counter() - t0
            assert up.status_code == 201, up.text
            tid = up.json()["id"]
            speeds = np.linspace(60, 250, a.speeds).round(1).tolist()
            sweep = {"sweep": {"base": {"speed_kmh": 60, "models": ["linear"],
                                        "track": {"type": "measured", "track_id": tid}},
                               "speeds_kmh": speeds}}
            t0 = time.perf_counter()
            b = c.post("/batches", json=sweep)
            t_b = time.perf_counter() - t0
            assert b.status_code == 202, b.text
            print(f"recording: {a.km:g} km, {up.json()['samples']} samples, CSV {len(text.encode())} bytes")
            print(f"POST /tracks accepted in {t_up * 1e3:.0f} ms; POST /batches ({a.speeds} speeds by id) "
                  f"in {t_b * 1e3:.0f} ms")
            records = [k for k in r.scan_iter(match="*:scenario:*", count=1000) if k.count(b":") == 2]
            rec_bytes = sum(int(r.memory_usage(k, samples=0) or 0) for k in records)
            print(f"Redis (keys, bytes): track {memory(r, '*:track:*')}, scenario records "
                  f"({len(records)}, {rec_bytes}) (each keeps the track_id, not the samples)")
            big = max(records, key=lambda k: r.memory_usage(k, samples=0) or 0)
            print(f"largest scenario record {big.decode()}: {r.memory_usage(big, samples=0)} bytes, "
                  f"request field {len(r.hget(big, 'request') or b'')} bytes")
            if a.run:
                from tests.service.utils import Workers, poll_status

                workers = Workers(settings)
                t0 = time.perf_counter()
                workers.start(1)
                st = poll_status(c, f"/batches/{b.json()['id']}", timeout_s=1800)
                print(f"one worker: batch {st['status']} in {time.perf_counter() - t0:.1f} s")
                size = sum(f.stat().st_size for f in blobs.rglob("*") if f.is_file())
                results = [k for k in r.scan_iter(match="*:scenario:*:result", count=1000)]
                res_bytes = sum(int(r.memory_usage(k, samples=0) or 0) for k in results)
                print(f"blob store: {size} bytes; Redis: scenario records and results {memory(r, '*:scenario:*')}, "
                      f"of which results ({len(results)}, {res_bytes}); used_memory {r.info('memory')['used_memory']}")
                one = c.get(f"/scenarios/{b.json()['scenario_ids'][0]}").json()["result"]
                print(f"a result's track: {one['track']}; its class at {speeds[0]} km/h: "
                      f"{one['track_quality']['quality']} (per section {one['track_quality']['per_section']})")
    finally:
        if workers is not None:
            workers.stop_all()
        server.stop()
        shutil.rmtree(blobs, ignore_errors=True)


if __name__ == "__main__":
    main()
