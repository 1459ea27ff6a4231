"""CPU time of a chunk of sweep scenarios in a work horse, split by what it is spent on (not run by the tests).

    .venv/bin/python bench/profile_chunk.py [--n 40] [--top 25]

Runs ``worker.chunks.run_chunk`` in this process, as a work horse runs it, on ``--n`` scenarios of the
end-to-end sweep of ``bench/bench_service.py`` (random track, QN1, 20 s, both models), against a
redis-server of its own and a temporary blob directory, after one warm-up scenario (the service's
"already warm"). Then the same scenarios with the library alone (``simulate``). The RQ job is a real
``rq.job.Job`` saved in that Redis; only ``get_current_job`` is pointed at it, since no worker forks here.

Prints CPU seconds per scenario (``time.process_time``, the machine is shared) of: the whole chunk, the
library loop, and cProfile's cumulative CPU of the parts (simulate, series encoding, result JSON, PSD
split, staging, commit, Redis scripts), and the wall time the commit's flushes waited.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: (label, owner, attribute) of the parts timed: each wrapped to add its CPU (process time) to its total
PARTS = [
    ("simulate (the library's call)", "raildyn_core.simulation.simulate", "simulate"),
    ("  of which TaskRun.progress", "worker.jobs:TaskRun", "progress"),
    ("Scenario.model_validate_json", "raildyn_core.schema.scenario:Scenario", "model_validate_json"),
    ("TimeSeries.to_npz_bytes", "raildyn_core.post.timeseries:TimeSeries", "to_npz_bytes"),
    ("Result.model_dump_json", "raildyn_core.schema.scenario:Result", "model_dump_json"),
    ("Storage.run_files (PSD split)", "service.storage:Storage", "run_files"),
    ("GroupWriter.stage (write .tmp)", "service.blob_group:GroupWriter", "stage"),
    ("JobMetrics.blob_bytes (Redis)", "service.metrics:JobMetrics", "blob_bytes"),
    ("GroupWriter.commit (CPU)", "service.blob_group:GroupWriter", "commit"),
    ("_Group.wait (for the commit thread)", "worker.chunks:_Group", "wait"),
    ("Storage.claim (Redis)", "service.storage:Storage", "claim"),
    ("Storage.claim_many (Redis)", "service.storage:Storage", "claim_many"),
    ("Storage.mark_finished (Redis)", "service.storage:Storage", "mark_finished"),
    ("Storage.mark_finished_many (Redis)", "service.storage:Storage", "mark_finished_many"),
    ("split_psd_of", "worker.chunks", "split_psd_of"),
]


def instrument(totals: dict[str, list[float]]) -> None:
    """Wrap each part of ``PARTS`` to add its CPU and wall time to ``totals[label]``."""
    import functools
    import importlib
    import inspect

    for label, owner, attr in PARTS:
        mod, _, cls = owner.partition(":")
        target = importlib.import_module(mod)
        if cls:
            target = getattr(target, cls)
        real = inspect.getattr_static(target, attr)
        wrapped_cm = isinstance(real, classmethod | staticmethod)
        fn = real.__func__ if wrapped_cm else real
        acc = totals.setdefault(label, [0.0, 0.0])

        def make(fn=fn, acc=acc):
            @functools.wraps(fn)
            def timed(*a, **kw):
                c, w = time.process_time(), time.perf_counter()
                try:
                    return fn(*a, **kw)
                finally:
                    acc[0] += time.process_time() - c
                    acc[1] += time.perf_counter() - w
            return timed

        new = make()
        setattr(target, attr, type(real)(new) if wrapped_cm else new)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=40, help="scenarios in the chunk")
    p.add_argument("--top", type=int, default=0, help="also print cProfile's top functions by own CPU")
    p.add_argument("--sync-commit", action="store_true",
                   help="commit each group in the run loop, not in the horse's commit thread (for an A/B)")
    args = p.parse_args(argv)

    from redis import Redis
    from rq.job import Job
    from rq.serializers import JSONSerializer

    import worker.chunks as chunks
    from tests.redis_server import RedisServer

    if args.sync_commit:
        chunks._Group.commit_behind = chunks._Group.commit  # type: ignore[method-assign]
    from bench.bench_service import sweep_scenario
    from raildyn_core import warmup
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.memory import keep_freed_memory
    from raildyn_core.simulation.simulate import simulate
    from service.config import Settings, get_settings
    from service.storage import NewTask, Storage

    keep_freed_memory()  # as the worker does before forking its horses
    warmup()
    server = RedisServer()
    server.start()
    blob_dir = tempfile.mkdtemp(prefix="raildyn-profile-blobs-")
    try:
        settings = Settings(redis_url=server.url, blob_url=blob_dir)
        get_settings.cache_clear()  # type: ignore[attr-defined]
        import os

        os.environ["RAILDYN_REDIS_URL"], os.environ["RAILDYN_BLOB_URL"] = server.url, blob_dir
        redis = Redis.from_url(server.url)
        store = Storage(redis, settings.key_prefix)
        scs = [Scenario.model_validate(sweep_scenario(i)) for i in range(args.n + 1)]
        ids = [f"s{i:05d}" for i in range(args.n + 1)]
        job_ids = ["chunk-warm", "chunk-profile"]
        store.create([NewTask("scenario", sid, sc.model_dump_json(), "batch", 600,
                              job_id=job_ids[0] if i == 0 else job_ids[1])
                      for i, (sid, sc) in enumerate(zip(ids, scs, strict=True))])
        jobs = {}
        for jid in job_ids:
            jobs[jid] = Job.create(chunks.run_chunk, connection=redis, id=jid, serializer=JSONSerializer,
                                   timeout=600)
            jobs[jid].save()
        current = {"job": jobs["chunk-warm"]}
        chunks.get_current_job = lambda: current["job"]  # type: ignore[assignment]
        import worker.jobs as jobs_mod

        jobs_mod.get_current_job = lambda: current["job"]  # type: ignore[assignment]
        chunks.run_chunk(ids[:1])  # warm: one scenario of the vehicle, as in the sweep bench

        import service.blob_group as bg

        flush_wall = [0.0]
        real_flush = bg._flush_fs

        def timed_flush(*a):  # the flushes' wall time: a wait for the disk, no CPU
            t = time.perf_counter()
            try:
                return real_flush(*a)
            finally:
                flush_wall[0] += time.perf_counter() - t

        bg._flush_fs = timed_flush  # type: ignore[assignment]
        current["job"] = jobs["chunk-profile"]
        lib_scs = [sc.model_dump(mode="json") for sc in scs[1:]]
        c1 = time.process_time()
        for sc in lib_scs:  # the library first, unwrapped: the bench's loop
            simulate(Scenario.model_validate(sc))
        lib_cpu = time.process_time() - c1

        c0, w0 = time.process_time(), time.perf_counter()
        totals: dict[str, list[float]] = {}
        c0, w0 = time.process_time(), time.perf_counter()
        out = chunks.run_chunk(ids[1:])
        chunk_cpu, chunk_wall = time.process_time() - c0, time.perf_counter() - w0
        assert out["outcomes"] == {"finished": args.n}, out

        # the same chunk again, its parts timed (the wrappers add a little of their own)
        store.create([NewTask("scenario", f"t{i:05d}", sc.model_dump_json(), "batch", 600, job_id="chunk-timed")
                      for i, sc in enumerate(scs[1:])])
        jobs["chunk-timed"] = Job.create(chunks.run_chunk, connection=redis, id="chunk-timed",
                                         serializer=JSONSerializer, timeout=600)
        jobs["chunk-timed"].save()
        current["job"] = jobs["chunk-timed"]
        instrument(totals)
        flush_wall[0] = 0.0
        prof = cProfile.Profile(time.process_time) if args.top else None
        if prof:
            prof.enable()
        out = chunks.run_chunk([f"t{i:05d}" for i in range(args.n)])
        if prof:
            prof.disable()
        assert out["outcomes"] == {"finished": args.n}, out
        n = args.n
        print(f"{n} sweep scenarios in one chunk, this process: CPU {1000 * chunk_cpu / n:.1f} ms/scenario "
              f"(wall {1000 * chunk_wall / n:.1f} ms); the library loop: CPU {1000 * lib_cpu / n:.1f} ms/scenario; "
              f"chunk / library CPU {chunk_cpu / lib_cpu:.3f}")
        print(f"  the commits' flushes waited {1000 * flush_wall[0] / n:.1f} ms/scenario (wall)")
        print("  per scenario, CPU and wall (a second run of the chunk, its parts wrapped):")
        for label, (cpu, wall) in totals.items():
            print(f"    {label:34s} CPU {1000 * cpu / n:7.2f} ms   wall {1000 * wall / n:7.2f} ms")
        if prof:
            pstats.Stats(prof).sort_stats("tottime").print_stats(args.top)
        files = [f for f in Path(blob_dir).rglob("*") if f.is_file() and f.name != "deployment.json"]
        assert not [f for f in files if ".tmp" in f.parts], "staged files left uncommitted"
        size = sum(f.stat().st_size for f in files)
        print(f"  blob store: {size / (2 * n + 1) / 1e6:.2f} MB per scenario")
    finally:
        server.stop()
        shutil.rmtree(blob_dir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
