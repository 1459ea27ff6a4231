"""CPU time of the service's processes, for the benchmarks (``bench_service.py``): from /proc and Redis' INFO."""

from __future__ import annotations

import os
from pathlib import Path

from redis import Redis


def tree_cpu_s(pid: int) -> float:
    """CPU seconds (user + system) of a process, of its children it has waited for and of its live
    descendants, from /proc (0 for a process that is gone)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    total += sum(int(x) for x in fields[11:15]) / tick  # utime, stime, cutime, cstime
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            if ppid == pid:
                total += tree_cpu_s(int(d.name))
    return total


def redis_cpu_s(redis: Redis) -> float:
    info = redis.info("cpu")
    return float(info["used_cpu_sys"]) + float(info["used_cpu_user"])
