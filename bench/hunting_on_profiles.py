"""Hunting of the default vehicle on S1002 / 60E1 beside the paper's cone (issue #23 item 5): the linear
critical speed (at the table's equivalent conicity, 3 mm), the speed where hunting stops on a ramp down
from a limit cycle, and the speed where a small disturbance starts it (the hysteresis between them).

    PYTHONPATH=. python bench/hunting_on_profiles.py [--quick]

``--quick``: 10 km/h steps and a 2 km/h onset bracket (about a third of the time).
"""

from __future__ import annotations

import sys
import time

from raildyn_core.analysis.critical_speed import critical_speed, nonlinear_critical_speed
from raildyn_core.analysis.modes import vehicle_on

GEOMETRIES = {
    "paper cone (Table 2)": "paper",
    "S1002/60E1 1:40 G 1435": {},
    "S1002/60E1 1:40 G 1432": {"track_gauge_mm": 1432.0},
}


def main() -> None:
    quick = "--quick" in sys.argv
    step, tol = (10.0, 2.0) if quick else (5.0, 1.0)
    print(f"{'geometry':26s} {'tan_ge':>7s} {'V_lin':>7s} {'stops':>14s} {'starts':>14s}  hysteresis  wall")
    for name, g in GEOMETRIES.items():
        t0 = time.perf_counter()
        lin = critical_speed(contact_geometry=g)
        v = vehicle_on(None, g)
        nl = nonlinear_critical_speed(v, step_kmh=step, onset_tol_kmh=tol)
        ge = (lin.get("linearisation") or {}).get("equivalent_conicity", v.gamma_e)
        stop, start = nl["bracket_kmh"], nl.get("onset_bracket_kmh")
        hyst = (0.5 * sum(start) - 0.5 * sum(stop)) if stop and start else None
        print(f"{name:26s} {ge:7.4f} {lin['critical_speed_kmh'] or float('nan'):7.1f} "
              f"{str([round(x, 1) for x in stop]) if stop else 'none':>14s} "
              f"{str([round(x, 1) for x in start]) if start else 'none':>14s}  "
              f"{'n/a' if hyst is None else f'{hyst:6.1f} km/h'}  {time.perf_counter() - t0:5.0f} s")
        print(f"    {nl['note']}; {nl.get('onset_note', '')}")
        hunting = [r for r in nl["sweep"] if r["state"] == "hunting"]
        if hunting:
            print("    limit cycle |y_w| max: " + ", ".join(
                f"{r['speed_kmh']:.0f} km/h {r['amplitude_mm']:.2f} mm" for r in (hunting[0], hunting[-1])))


if __name__ == "__main__":
    main()
