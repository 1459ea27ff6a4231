"""Start-up of the core, the command line and the service against importing numpy and scipy.linalg.

Issue #22 asks for a start-up under 2 s through lazy imports. Each command runs in a fresh interpreter
(this one's ``sys.executable``, this checkout first on the path), ``--repeat`` times in turn; the medians
of wall time and of CPU time (user + sys of the child) are printed, with each one's excess over the
baseline ``import numpy, scipy.linalg`` (what any process of ours pays before a line of our code).
``raildyn --help`` is run as the console script runs it (``raildyn_core.cli.main:main``), so that it
times this checkout and not the installed copy.

Run: ``.venv/bin/python bench/startup.py [--repeat 5]`` (about 20 s). On a loaded machine compare the CPU
column and the excesses of one run; wall time includes the wait for a core.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the issue's target for a fresh process, s
TARGET_S = 2.0
COMMANDS = {
    "import numpy, scipy.linalg (baseline)": "import numpy, scipy.linalg",
    "import raildyn_core": "import raildyn_core",
    "raildyn --help": "import sys; sys.argv = ['raildyn', '--help']; from raildyn_core.cli.main import main; main()",
    "import app.main": "import app.main",
}


def run_once(code: str) -> tuple[float, float]:
    """(wall, CPU) seconds of one fresh interpreter running ``code``."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise SystemExit(f"{code!r} failed ({out.returncode}):\n{out.stderr}")
    return wall, r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    samples: dict[str, list[tuple[float, float]]] = {name: [] for name in COMMANDS}
    load0 = os.getloadavg()
    run_once("pass")  # the interpreter and the page cache warm for every command alike
    for _ in range(args.repeat):  # in turn, so a slow phase of the machine touches every command
        for name, code in COMMANDS.items():
            samples[name].append(run_once(code))
    load1 = os.getloadavg()
    print(f"{os.cpu_count()} cores, load average {load0[0]:.2f} at the start, {load1[0]:.2f} at the end; "
          f"median of {args.repeat} fresh interpreters each")
    med = {name: (statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs))
           for name, runs in samples.items()}
    base_w, base_c = med[next(iter(COMMANDS))]
    print(f"{'command':<40} {'wall s':>7} {'CPU s':>7} {'wall - base':>12} {'CPU - base':>11}")
    worst = 0.0
    for name, (w, c) in med.items():
        print(f"{name:<40} {w:7.2f} {c:7.2f} {w - base_w:12.2f} {c - base_c:11.2f}")
        worst = max(worst, c)
    verdict = "within" if worst < TARGET_S else "above"
    print(f"slowest by CPU time {worst:.2f} s: {verdict} the {TARGET_S:g} s target")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
