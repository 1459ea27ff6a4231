"""The automatic fidelity rule (``"models": ["auto"]``, raildyn_core/fidelity.py) against the truth on a sweep.

Every case runs both models. The truth is the non-linear run's verdict on the linear model
(``validity.linear_model_valid``: creepage below the limit and no flange contact); the rule sees only the
linear run. The table counts, per track type, the cases, those where auto keeps the linear result, the
non-linear runs that saves, false alarms (auto runs the non-linear model although the linear result was
valid: a cost, not an error) and misses (auto keeps the linear result and the non-linear run says
invalid: must be none). It also prints the largest ratios non-linear / linear of the two indicators
among the cases near the thresholds, which is what the margins in fidelity.py were calibrated on.

Run: ``.venv/bin/python bench/auto_fidelity_sweep.py`` (about 2 min on one core; ``--quick`` for a
subset; ``--holdout`` for 57 cases outside the calibration sweep; ``--json FILE`` also writes every case).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

SPEEDS_KMH = (60.0, 100.0, 140.0, 180.0, 220.0, 240.0)  # the linear critical speed is 254 km/h
HARMONIC_FREQUENCIES_HZ = (0.46, 0.78, 1.21)  # the paper's three carbody modes
HARMONIC_AMPLITUDES_MM = (0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0)
ISOLATED_AMPLITUDES_MM = (1.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0)
RANDOM_LIMITS_MM = (2.0, 4.0, 6.0, 8.0, 10.0)  # zeta_adm of eq. (61): max |zeta| of the QN1 sample
MEASURED_PEAKS_MM = (1.0, 2.0, 4.0, 6.0, 8.0)
SIGMA_M = 0.012  # flange clearance of the default vehicle (paper Table 2); the sweep uses no overrides


def measured_track(peak_mm: float) -> dict:
    """A stand-in for a measured record: smoothed white noise over 800 m, scaled to the given peak."""
    rng = np.random.default_rng(11)
    x = np.arange(0.0, 800.0, 0.5)
    z = np.convolve(rng.normal(size=x.size), np.ones(24) / 24, mode="same")
    z *= peak_mm / np.abs(z).max()
    return {"type": "measured", "x_m": x.tolist(), "zeta_mm": z.tolist()}


def cases(quick: bool = False) -> list[dict]:
    speeds = SPEEDS_KMH[::2] if quick else SPEEDS_KMH
    pick = (lambda a: a[::2]) if quick else (lambda a: a)
    out = []
    for v in speeds:
        for f in HARMONIC_FREQUENCIES_HZ[:1] if quick else HARMONIC_FREQUENCIES_HZ:
            for a in pick(HARMONIC_AMPLITUDES_MM):
                out.append({"speed_kmh": v, "track": {"type": "harmonic", "amplitude_mm": a, "frequency_hz": f}})
        for a in pick(ISOLATED_AMPLITUDES_MM):
            out.append({"speed_kmh": v, "track": {"type": "isolated", "amplitude_mm": a}})
        for a in pick(RANDOM_LIMITS_MM):
            out.append({"speed_kmh": v, "duration_s": 30.0,
                        "track": {"type": "random", "quality": "QN1", "seed": 3, "amplitude_limit_mm": a}})
        for a in pick(MEASURED_PEAKS_MM):
            out.append({"speed_kmh": v, "track": measured_track(a)})
    return out


def holdout_cases() -> list[dict]:
    """57 cases the margins were not calibrated on: other speeds, frequencies, defect length, seed, QN2."""
    out = []
    for v in (80.0, 160.0, 200.0):
        for f in (0.6, 2.0):
            for a in (1.5, 2.5, 3.5, 5.0, 7.0):
                out.append({"speed_kmh": v, "track": {"type": "harmonic", "amplitude_mm": a, "frequency_hz": f}})
        for a in (3.0, 5.0, 7.0):
            out.append({"speed_kmh": v, "track": {"type": "isolated", "amplitude_mm": a, "length_m": 20.0}})
        for q, lim in (("QN2", 5.0), ("QN2", 7.0), ("QN1", 5.0)):
            out.append({"speed_kmh": v, "duration_s": 30.0,
                        "track": {"type": "random", "quality": q, "seed": 9, "amplitude_limit_mm": lim}})
        for a in (3.0, 5.0, 7.0):
            out.append({"speed_kmh": v, "track": measured_track(a)})
    return out


def label(case: dict) -> str:
    t = case["track"]
    amp = t.get("amplitude_mm", t.get("amplitude_limit_mm"))
    if t["type"] == "measured":
        amp = max(abs(z) for z in t["zeta_mm"])
    extra = f" {t['frequency_hz']} Hz" if "frequency_hz" in t else ""
    return f"{t['type']:9s} {case['speed_kmh']:5.0f} km/h {amp:5.1f} mm{extra}"


def evaluate(case: dict) -> dict:
    """Both models on one case: the linear run's indicators, the rule's verdict and the truth."""
    from raildyn_core.errors import SimulationError
    from raildyn_core.fidelity import predict
    from raildyn_core.scenario import Scenario
    from raildyn_core.simulate import simulate

    sc = Scenario.model_validate({**case, "models": ["linear", "nonlinear"]})
    row = {"case": label(case), "type": case["track"]["type"]}
    try:
        r = simulate(sc).result
    except SimulationError as e:  # the non-linear run failed (wheel lift, divergence): linear invalid
        r_lin = simulate(sc.model_copy(update={"models": ["linear"]})).result
        lin = r_lin.models["linear"]
        keep, _, ind = predict(lin, sc.creepage_limit, SIGMA_M)
        return {**row, **ind, "keep_linear": keep, "truth_valid": False, "nonlinear_error": str(e)[:80]}
    lin, non = r.models["linear"], r.models["nonlinear"]
    keep, _, ind = predict(lin, sc.creepage_limit, SIGMA_M)
    return {**row, **ind, "keep_linear": keep, "truth_valid": r.validity.linear_model_valid,
            "nonlinear_creepage": non.creepage.max,
            "nonlinear_displacement_mm": max(non.max_lateral_displacement_mm),
            "nonlinear_flange": non.flange_contact}


def table(rows: list[dict]) -> str:
    lines = [f"{'track':10s} {'cases':>5s} {'kept lin':>8s} {'nl saved':>8s} {'nl needed':>9s} "
             f"{'false alarm':>11s} {'missed':>6s}"]
    tot = np.zeros(6, dtype=int)
    for t in ("harmonic", "isolated", "random", "measured"):
        rs = [r for r in rows if r["type"] == t]
        if not rs:
            continue
        kept = sum(r["keep_linear"] for r in rs)
        needed = sum(not r["truth_valid"] for r in rs)
        false_alarm = sum((not r["keep_linear"]) and r["truth_valid"] for r in rs)
        missed = sum(r["keep_linear"] and not r["truth_valid"] for r in rs)
        v = np.array([len(rs), kept, kept, needed, false_alarm, missed])
        tot += v
        lines.append(f"{t:10s} {v[0]:5d} {v[1]:8d} {v[2]:8d} {v[3]:9d} {v[4]:11d} {v[5]:6d}")
    lines.append(f"{'all':10s} {tot[0]:5d} {tot[1]:8d} {tot[2]:8d} {tot[3]:9d} {tot[4]:11d} {tot[5]:6d}")
    return "\n".join(lines)


def calibration(rows: list[dict]) -> str:
    """The largest ratio non-linear / linear of each indicator over the runs without flange contact (what
    the margins are calibrated on), and how close the invalid cases came to being kept."""
    from raildyn_core.fidelity import CREEPAGE_MARGIN, DISPLACEMENT_MARGIN

    ok = [r for r in rows if "nonlinear_creepage" in r and not r["nonlinear_flange"]]
    c = [r["nonlinear_creepage"] / r["creepage"] for r in ok if r["creepage"] > 0]
    y = [r["nonlinear_displacement_mm"] / r["displacement_mm"] for r in ok if r["displacement_mm"] > 0]
    score = [max(r["creepage_ratio"], r["displacement_ratio"]) for r in rows if not r["truth_valid"]]
    return (f"creepage: max non-linear / linear = {max(c, default=float('nan')):.3f} over {len(c)} runs without "
            f"flange contact; margin {CREEPAGE_MARGIN}\n"
            f"|y_w - zeta|: max non-linear / linear = {max(y, default=float('nan')):.3f} over the same runs; "
            f"margin {DISPLACEMENT_MARGIN}\n"
            f"invalid cases: smallest rule score {min(score, default=float('nan')):.2f} (>= 1 means not kept)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="every other speed and amplitude, one frequency")
    ap.add_argument("--holdout", action="store_true", help="the 57 cases outside the calibration sweep instead")
    ap.add_argument("--json", help="write every case to this file")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = [evaluate(c) for c in (holdout_cases() if args.holdout else cases(args.quick))]
    wall = time.perf_counter() - t0
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    print(table(rows))
    print(calibration(rows))
    missed = [r["case"] for r in rows if r["keep_linear"] and not r["truth_valid"]]
    for m in missed:
        print("MISSED:", m)
    print(f"{len(rows)} cases, both models each, {wall:.0f} s")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
