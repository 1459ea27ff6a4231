"""Wall time of ``raildyn sensitivity`` and accuracy of its critical-speed elasticities.

Times ``analysis.sensitivity.sensitivity`` (paper vehicle, comfort at 200 km/h) a few times after a warm-up,
then compares the analytic critical-speed elasticities of the largest parameters with central differences
(+-1 %) of the critical-speed search, and prints both. The target is interactive use: a few seconds per
call (the HTTP endpoint answers synchronously).

Run: ``.venv/bin/python bench/bench_sensitivity.py [--repeat 3] [--top 8]`` (about 15 s).
"""

from __future__ import annotations

import argparse
import statistics
import time

#: a synchronous endpoint should answer within this on one core, s
TARGET_S = 5.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--top", type=int, default=8)
    args = ap.parse_args()

    from raildyn_core.analysis import critical_speed
    from raildyn_core.analysis.sensitivity import sensitivity

    sens = sensitivity()  # warm-up: compiled kernels, caches
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        sensitivity()
        times.append(time.perf_counter() - t0)
    print(f"sensitivity(): median {statistics.median(times):.2f} s over {args.repeat} calls "
          f"(min {min(times):.2f}, max {max(times):.2f}; target {TARGET_S:g} s)")
    v0 = sens["critical_speed_kmh"]
    print(f"V_cr = {v0:.3f} km/h\n{'parameter':>10} {'analytic':>10} {'central 1%':>11} {'diff %':>8}")
    worst = 0.0
    for row in sens["rows"][:args.top]:
        name, p = row["parameter"], row["value"]
        vp = critical_speed({name: p * 1.01})["critical_speed_kmh"]
        vm = critical_speed({name: p * 0.99})["critical_speed_kmh"]
        fd = (vp - vm) / (0.02 * v0)
        diff = (row["critical_speed_elasticity"] - fd) / fd * 100
        worst = max(worst, abs(diff))
        print(f"{name:>10} {row['critical_speed_elasticity']:10.5f} {fd:11.5f} {diff:8.3f}")
    print(f"largest difference {worst:.3f} %")
    return 0 if statistics.median(times) <= TARGET_S else 1


if __name__ == "__main__":
    raise SystemExit(main())
