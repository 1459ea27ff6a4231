"""Speed of the non-linear model on S1002 / 60E1 beside the paper's cone (issue #23 item 6): a 120 s QN1
run at 160 km/h, by process CPU time (a loaded machine's waiting is not counted), the least of
``REPEAT`` runs with the kernels loaded:

- the integration alone (``run_nonlinear``) and the whole ``raildyn run`` path in process (validate the
  scenario, set-up, track, integration, summaries, comfort, PSD, running safety, the JSON document), each
  with its real-time factor; on the table also the whole run with the table built anew (its caches
  cleared: what a fresh ``raildyn run`` process pays beyond loading the kernels);
- the S1002 / 60E1 run once more at ``"step_s": 0.005``, the step the automatic choice refuses there
  (docs/contact-geometry.md, "Speed": it is 0.65 of the linearisation's RK4 limit, 0.75 of the limit
  along the table and 0.98 of the smallest limit of the model's own Jacobian along this run), for the
  figure it would give;
- per speed on S1002 / 60E1: RK4's limit of the linear model, the limit along the table
  (``simulation.integrate.table_step_limit``), the automatic step and the CPU time of the limit along the table;
- the contact table's build: rebuilt, and the first in a process (which also imports scipy.signal and
  scipy.interpolate and loads the compiled search);
- the automatic step's check along the run on the table (``rk4_driver.checked_chunks``): its own CPU time
  over the run's chunks, beside the unchecked integration's.

    PYTHONPATH=. python bench/nonlinear_on_table.py
"""

from __future__ import annotations

import json
import os
import time

from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import prepare, run_nonlinear, simulate

BASE = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1", "seed": 1}, "models": ["nonlinear"],
        "duration_s": 120.0}
TABLE = {"contact_geometry": {}}
REPEAT = 5


def least_cpu(f, n: int = REPEAT) -> float:
    best = float("inf")
    for _ in range(n):
        t0 = time.process_time()
        f()
        best = min(best, time.process_time() - t0)
    return best


def whole_run(doc: dict) -> str:
    """What ``raildyn run`` does after reading the file (bench/bench_core.py's ``raildyn_run``)."""
    return json.dumps(simulate(Scenario.model_validate(doc)).result.model_dump(mode="json"))


def clear_table_caches() -> None:
    from raildyn_core.contact import contact_table, table_kernel
    from raildyn_core.models import table_vehicle
    from raildyn_core.simulation import simulate as sim

    contact_table._CACHE.clear()
    table_kernel._CACHE.clear()
    table_vehicle._linearise.cache_clear()
    sim._vehicle_on_geometry.cache_clear()
    sim._linear_system.cache_clear()


def table_build() -> tuple[float, float]:
    """(first build in this process, least of REPEAT rebuilds), CPU s: the rigid table and the one with roll."""
    from raildyn_core.contact import contact_table
    from raildyn_core.schema.contact_geometry import ContactGeometry

    g = ContactGeometry()

    def build() -> None:
        contact_table._CACHE.clear()
        g.table(roll=False)
        g.table(roll=True)
    first = least_cpu(build, 1)
    return first, least_cpu(build)


def step_per_speed() -> None:
    import math

    import numpy as np

    from raildyn_core.simulation.integrate import _table_limit, choose_step, stable_step_limit, table_step_limit

    for v in (60, 120, 160, 174, 180, 220, 260, 280):
        s = prepare(Scenario.model_validate({**BASE, **TABLE, "speed_kmh": v, "duration_s": 1.0}))
        flange = math.sqrt(s.P.k_yr / s.P.m_w)
        linear = stable_step_limit(np.linalg.eigvals(s.A), (flange,))
        _table_limit.cache_clear()
        t0 = time.process_time()
        along = table_step_limit(s.P, s.T, flange)
        cpu = time.process_time() - t0
        h = choose_step(s.A, s.P, s.dt_out, None, T=s.T)[0]
        print(f"{v:4d} km/h  RK4 limit linear {linear * 1e3:.2f} ms, along the table {along * 1e3:.2f} ms "
              f"({along / linear:.2f}; {cpu * 1e3:.0f} ms CPU)  automatic step {h * 1e3:.2f} ms")


def check_cost() -> None:
    """CPU of the checks along the run alone (the wheelsets' Jacobian blocks every CHECK_EVERY_S and the
    stability test) over the table run's chunks, against the chunks' integration without them."""
    import math

    from raildyn_core.simulation.integrate import SAFETY, choose_step, stable_at
    from raildyn_core.simulation.rk4_driver import CHECK_EVERY_S, along_run_eigenvalues, rk4_chunks
    from raildyn_core.simulation.simulate import excitation, initial_state

    s = prepare(Scenario.model_validate({**BASE, **TABLE}))
    h, n_sub = choose_step(s.A, s.P, s.dt_out, None, T=s.T)
    flange = (math.sqrt(s.P.k_yr / s.P.m_w),)
    best_run = best_check = float("inf")
    for _ in range(REPEAT):
        t0 = time.process_time()
        chunks = list(rk4_chunks(initial_state(s), h, n_sub, s.n_out, s.dt_out, s.P, lambda t: excitation(s, t), T=s.T))
        t1 = time.process_time()
        for c in chunks:
            stable_at(h / SAFETY, along_run_eigenvalues(c, s.P, s.T, s.dt_out), flange)
        t2 = time.process_time()
        best_run, best_check = min(best_run, t1 - t0), min(best_check, t2 - t1)
    print(f"checks along the run every {CHECK_EVERY_S:g} s: {best_check:.3f} s CPU against the unchecked "
          f"integration's {best_run:.3f} s ({best_check / best_run * 100:.0f} %)")


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    step_per_speed()
    first, rebuilt = table_build()
    print(f"S1002/60E1 table build (rigid + with roll): {rebuilt:.3f} s CPU, the first in a process "
          f"{first:.3f} s (with scipy.signal's import, which the run's EN 14363 filters make anyway, and "
          "the compiled search's loading)")
    span = BASE["duration_s"]
    for name, extra in (("paper cone", {}), ("S1002/60E1 1:40 G 1435", TABLE),
                        ("S1002/60E1, step_s 5 ms", {**TABLE, "step_s": 0.005})):
        doc = {**BASE, **extra}
        setup = prepare(Scenario.model_validate(doc))
        _, h = run_nonlinear(setup)  # loads the kernels
        integration = least_cpu(lambda setup=setup: run_nonlinear(setup))
        whole_run(doc)
        whole = least_cpu(lambda doc=doc: whole_run(doc))
        line = (f"{name:24s} step {h * 1e3:.2f} ms  integration {integration:.3f} s CPU {span / integration:5.0f}x"
                f"  whole run {whole:.3f} s {span / whole:5.0f}x")
        if extra == TABLE:
            def cold(doc=doc) -> None:
                clear_table_caches()
                whole_run(doc)
            built = least_cpu(cold)
            line += f"  (table built anew {built:.3f} s {span / built:4.0f}x)"
        print(line)
    check_cost()
    print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
