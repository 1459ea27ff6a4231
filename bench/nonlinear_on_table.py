"""Speed of the non-linear model on S1002 / 60E1 beside the paper's cone (issue #23 item 6): a 120 s QN1
run at 160 km/h, the integration's CPU time (process time, so that a loaded machine's waiting is not
counted; the second of two runs, numba kernels loaded) and the real-time factor it gives.

    PYTHONPATH=. python bench/nonlinear_on_table.py
"""

from __future__ import annotations

import time

from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import prepare, run_nonlinear

BASE = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1", "seed": 1}, "models": ["nonlinear"],
        "duration_s": 120.0}


def main() -> None:
    for name, extra in (("paper cone", {}), ("S1002/60E1 1:40 G 1435", {"contact_geometry": {}})):
        s = Scenario.model_validate({**BASE, **extra})
        setup = prepare(s)
        run_nonlinear(setup)  # loads the kernels
        t0 = time.process_time()
        _, h = run_nonlinear(setup)
        cpu = time.process_time() - t0
        print(f"{name:24s} step {h * 1e3:.2f} ms  integration {cpu:.3f} s CPU  "
              f"{BASE['duration_s'] / cpu:6.0f}x real time")


if __name__ == "__main__":
    main()
