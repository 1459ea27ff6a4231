"""The automatic fidelity rule (``"models": ["auto"]``, raildyn_core/simulation/fidelity.py): calibration and check.

Every case runs both models. The truth is the non-linear run's verdict on the linear model
(``results.validity``: creepage below the limit and no flange contact; a failed non-linear run, wheel
lift or divergence, counts as invalid); the rule sees only the linear run (``fidelity.predict_run``,
what ``auto`` itself calls). The cases are drawn at random over the calibrated region
(``fidelity.random_case``, seed ``--seed``), plus the issue's named cases (mu 0.15 and 0.2, the carbody
sway resonance at 120 m).

The table counts, per track type and per friction band, the cases, those where auto keeps the linear
result (each one a non-linear run saved), those the non-linear run confirms valid, false alarms (auto
runs the non-linear model although the linear result was valid: a cost, not an error) and misses (auto
keeps the linear result and the non-linear run says invalid: must be none, at every creepage limit of
the region). ``--calibrate`` derives the margins from the same cases (see ``calibrate``) and prints them
beside the ones in fidelity.py.

Run: ``.venv/bin/python bench/auto_fidelity_sweep.py --calibrate`` (1016 cases, 3.5-8 min on one
loaded core; ``--cases N`` for fewer; ``--json FILE`` also writes every case, ``--from-json FILE`` tabulates
them again, e.g. after changing a margin).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

#: the sweep's seed; tests/test_fidelity.py draws with another one
SEED = 101
#: creepage limits every case is re-judged at (the region's range, fidelity.CREEPAGE_LIMIT_RANGE)
LIMITS = (0.001, 0.0015, 0.002, 0.003)
#: the issue's measured failures and its friction probe, always in the sweep
NAMED = [
    ("issue: mu 0.2, 45.91 m, 18.6 mm", {"speed_kmh": 200, "vehicle": {"mu": 0.2},
                                         "track": {"type": "harmonic", "amplitude_mm": 18.6, "wavelength_m": 45.91}}),
    ("issue: resonance 120 m, 32 mm", {"speed_kmh": 200, "vehicle": {"mu": 0.36},
                                       "track": {"type": "harmonic", "amplitude_mm": 32.0, "wavelength_m": 120.0}}),
] + [
    (f"mu 0.15 {k} {a:g} mm", {"speed_kmh": v, "vehicle": {"mu": 0.15}, "track": t})
    for v in (100.0, 200.0)
    for k, a, t in [("isolated 40 m", a, {"type": "isolated", "amplitude_mm": a, "length_m": 40.0})
                    for a in (4, 8, 12, 20)]
    + [("harmonic 45.91 m", a, {"type": "harmonic", "amplitude_mm": a, "wavelength_m": 45.91}) for a in (2, 6, 12)]
]


def evaluate(case: dict, name: str = "") -> dict:
    """Both models on one case: the rule's verdict from the linear run, and the truth."""
    from raildyn_core.errors import SimulationError
    from raildyn_core.post.statistics import validity
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.fidelity import predict_run
    from raildyn_core.simulation.simulate import simulate

    sc = Scenario.model_validate({**case, "models": ["linear"]})
    keep, reason, ind = predict_run(sc, simulate(sc))
    t = case["track"]
    row = {"name": name, "type": t["type"], "speed_kmh": case["speed_kmh"], "mu": case["vehicle"]["mu"],
           "track": {k: v for k, v in t.items() if k not in ("x_m", "zeta_mm")}, "keep_linear": keep,
           "in_region": not reason.startswith("outside"), **ind}
    try:
        non = simulate(sc.model_copy(update={"models": ["nonlinear"]})).result.models["nonlinear"]
    except SimulationError as e:  # the non-linear run failed (wheel lift, divergence): linear invalid
        return {**row, "nonlinear_error": str(e)[:80], "nonlinear_creepage": math.inf,
                "nonlinear_displacement_mm": math.inf, "nonlinear_flange": True,
                "valid_at": {str(lim): False for lim in LIMITS}}
    # the project's one verdict (results.validity) at each limit of the region
    return {**row, "valid_at": {str(lim): validity({"nonlinear": non}, lim).linear_model_valid for lim in LIMITS},
            "nonlinear_creepage": non.creepage.max,
            "nonlinear_displacement_mm": max(non.max_lateral_displacement_mm),
            "nonlinear_flange": non.flange_contact}


def valid(r: dict, limit: float) -> bool:
    """The truth at a creepage limit: results.validity's verdict on the non-linear run, recorded by
    ``evaluate`` at each of LIMITS."""
    return bool(r["valid_at"][str(limit)])


def kept(r: dict, limit: float, margins: tuple[float, float, float] | None = None) -> bool:
    """The rule's verdict at another limit (or with other margins), from the recorded indicators."""
    from raildyn_core.simulation.fidelity import ADHESION_LIMIT, CREEPAGE_MARGIN, DISPLACEMENT_MARGIN

    mc, my, ua = margins or (CREEPAGE_MARGIN, DISPLACEMENT_MARGIN, ADHESION_LIMIT)
    return bool(r["in_region"] and r["adhesion_use"] < ua and mc * r["predicted_creepage"] < limit
                and my * r["displacement_mm"] < r["half_clearance_mm"])


def table(rows: list[dict], limit: float = 0.0015) -> str:
    head = f"{'group':18s} {'cases':>5s} {'kept lin':>8s} {'confirmed valid':>15s} {'kept/valid':>10s} " \
           f"{'false alarm':>11s} {'missed':>6s}"
    lines = [head]

    def line(label: str, rs: list[dict]) -> None:
        k = sum(kept(r, limit) for r in rs)
        ok = sum(valid(r, limit) for r in rs)
        fa = sum((not kept(r, limit)) and valid(r, limit) for r in rs)
        miss = sum(kept(r, limit) and not valid(r, limit) for r in rs)
        frac = f"{k / ok:.2f}" if ok else "-"
        lines.append(f"{label:18s} {len(rs):5d} {k:8d} {ok:15d} {frac:>10s} {fa:11d} {miss:6d}")

    for t in ("harmonic", "isolated", "random", "measured"):
        line(t, [r for r in rows if r["type"] == t])
    for lo, hi in ((0.1, 0.2), (0.2, 0.3), (0.3, 0.4), (0.4, 0.5)):
        line(f"mu {lo:g}-{hi:g}", [r for r in rows if lo <= r["mu"] < hi or (hi == 0.5 and r["mu"] == 0.5)])
    line("named (issue)", [r for r in rows if r["name"]])
    line("all", rows)
    return "\n".join(lines)


def calibrate(rows: list[dict]) -> tuple[float, float, float, str]:
    """Margins from the cases: for each candidate adhesion limit U, the creepage margin is 1.1 x the
    largest ratio non-linear / predicted creepage over the cases with adhesion use below U whose
    non-linear creepage is at least half the smallest limit (below that no verdict turns on it), the
    displacement margin 1.1 x the largest ratio of |y_w - zeta| over those whose non-linear value is at
    least half of sigma / 2; both rounded up to 0.05. Among the U with no miss at any limit, the one
    kept is the smallest that keeps at least 98 % of the most confirmed-valid cases any U keeps: closer
    to saturation R(u) is steep and the sweep thin, and the last few percent are not worth it."""
    half_c = 0.5 * LIMITS[0]
    ok = [r for r in rows if r["in_region"] and "nonlinear_error" not in r]
    found: list[tuple[int, float, float, float]] = []
    notes = []
    for u_lim in np.arange(0.5, 1.001, 0.05):
        sub = [r for r in ok if r["adhesion_use"] < u_lim]
        rc = [r["nonlinear_creepage"] / r["predicted_creepage"] for r in sub
              if r["nonlinear_creepage"] >= half_c and not r["nonlinear_flange"]]
        ry = [r["nonlinear_displacement_mm"] / r["displacement_mm"] for r in sub
              if r["nonlinear_displacement_mm"] >= 0.5 * r["half_clearance_mm"] and r["displacement_mm"] > 0]
        mc = math.ceil(1.1 * max(rc, default=1.0) / 0.05) * 0.05
        my = math.ceil(1.1 * max(ry, default=1.0) / 0.05) * 0.05
        m = (mc, my, float(u_lim))
        misses = sum(kept(r, lim, m) and not valid(r, lim) for r in rows for lim in LIMITS)
        n_kept = sum(kept(r, 0.0015, m) and valid(r, 0.0015) for r in rows)
        notes.append(f"U {u_lim:.2f}: creepage ratio max {max(rc, default=float('nan')):.3f} over {len(rc)} "
                     f"-> {mc:.2f}; |y_w - zeta| ratio max {max(ry, default=float('nan')):.3f} over {len(ry)} "
                     f"-> {my:.2f}; kept valid {n_kept}, misses {misses}")
        if misses == 0:
            found.append((n_kept, mc, my, float(u_lim)))
    if not found:
        raise SystemExit("no adhesion limit gives zero misses")
    most = max(f[0] for f in found)
    _, mc, my, u_lim = next(f for f in found if f[0] >= 0.98 * most)
    return mc, my, u_lim, "\n".join(notes)


def main(argv: list[str] | None = None) -> int:
    from raildyn_core.simulation import fidelity
    from raildyn_core.simulation.fidelity import random_case

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=1000, help="random cases drawn over the region")
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--calibrate", action="store_true", help="derive the margins from these cases")
    ap.add_argument("--json", help="write every case to this file")
    ap.add_argument("--from-json", help="tabulate the cases of a --json file again instead of running them")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    if args.from_json:
        with open(args.from_json) as f:
            rows = json.load(f)
        for r in rows:  # the rule's indicators were recorded; its verdict follows the current constants
            r["keep_linear"] = kept(r, 0.0015)
    else:
        rows = [evaluate(c, n) for n, c in NAMED] + [evaluate(random_case(rng)) for _ in range(args.cases)]
    wall = time.perf_counter() - t0
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    if args.calibrate:
        mc, my, ua, notes = calibrate(rows)
        print(notes)
        print(f"calibrated: CREEPAGE_MARGIN {mc:.2f}, DISPLACEMENT_MARGIN {my:.2f}, ADHESION_LIMIT {ua:.2f} "
              f"(fidelity.py: {fidelity.CREEPAGE_MARGIN}, {fidelity.DISPLACEMENT_MARGIN}, "
              f"{fidelity.ADHESION_LIMIT})")
    print(f"creepage limit 0.0015; margins {fidelity.CREEPAGE_MARGIN} (creepage), {fidelity.DISPLACEMENT_MARGIN} "
          f"(|y_w - zeta|), adhesion use below {fidelity.ADHESION_LIMIT}")
    print(table(rows))
    for r in rows:
        if r["name"]:
            print(f"  {r['name']:34s} {r['speed_kmh']:5.0f} km/h: linear creepage {r['creepage']:.5f}, adhesion "
                  f"use {r['adhesion_use']:.2f}; non-linear {r['nonlinear_creepage']:.5f}, flange "
                  f"{r['nonlinear_flange']}: {'kept linear' if kept(r, 0.0015) else 'non-linear run'}, "
                  f"{'valid' if valid(r, 0.0015) else 'invalid'}")
    old = [r for r in rows if 1.35 * r["creepage"] < 0.0015 and 1.2 * r["displacement_mm"] < r["half_clearance_mm"]]
    print(f"the previous rule (1.35 x linear creepage, 1.2 x |y_w - zeta|, calibrated at mu 0.36) on these cases: "
          f"kept {len(old)}, missed {sum(not valid(r, 0.0015) for r in old)}")
    missed = [(r, lim) for r in rows for lim in LIMITS if kept(r, lim) and not valid(r, lim)]
    for r, lim in missed:
        print(f"MISSED at limit {lim:g}:", r["type"], r["speed_kmh"], r["mu"], r["track"])
    for lim in LIMITS:
        k = sum(kept(r, lim) for r in rows)
        ok = sum(valid(r, lim) for r in rows)
        print(f"limit {lim:g}: kept {k} of {ok} confirmed valid ({k / max(ok, 1):.2f}), "
              f"misses {sum(kept(r, lim) and not valid(r, lim) for r in rows)}")
    print(f"{len(rows)} cases ({sum(not r['in_region'] for r in rows)} outside the region), both models each, "
          f"{wall:.0f} s")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
