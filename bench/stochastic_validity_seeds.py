"""The stochastic verdict's Rice estimates against seeded time-domain runs (docs/random-tracks.md).

One scenario (default: the issue #20 case, 160 km/h, QN1, ``"scaling": "spectrum"``, 4.5 km), N seeds
of the linear model in the time domain. For each creepage level a it prints the fraction of seeds whose
largest creepage magnitude (any contact) reaches a beside the estimate 1 - exp(-N_c(a)) of
``analysis.stochastic`` (the single-Gaussian Rice estimate of the creepage magnitude), and the
crossings counted per run beside the expected number; then the same for flange contact
(|y_w - zeta| > sigma / 2) and for the whole rule, P(valid) against the fraction of valid seeds.

    PYTHONPATH=$PWD NUMBA_CACHE_DIR=$PWD/.numba_cache .venv/bin/python bench/stochastic_validity_seeds.py \
        [--seeds 16] [--speed-kmh 160] [--length-m 4500]

About 1.3 s per seed on one idle core. The fractions of N seeds carry a binomial standard error
sqrt(p (1 - p) / N) (0.125 at p = 0.5, N = 16).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from raildyn_core.analysis.stochastic import stochastic
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate

LEVELS = (5e-4, 6e-4, 7e-4, 8e-4, 9e-4, 1.0e-3, 1.2e-3, 1.5e-3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--speed-kmh", type=float, default=160.0)
    ap.add_argument("--length-m", type=float, default=4500.0)
    ap.add_argument("--json", action="store_true", help="print the table as JSON")
    a = ap.parse_args()
    base = {"speed_kmh": a.speed_kmh, "models": ["linear"], "sample_rate_hz": 200,
            "track": {"type": "random", "quality": "QN1", "length_m": a.length_m, "scaling": "spectrum",
                      "wavelength_band_m": [3, 150]}}
    half = stochastic(base)["flange"]["clearance_mm"]  # sigma / 2 of the vehicle, mm
    t0 = time.perf_counter()
    runs = []
    for seed in range(a.seeds):
        sim = simulate(Scenario.model_validate({**base, "track": {**base["track"], "seed": seed}}))
        m, ts = sim.result.models["linear"], sim.timeseries["linear"]
        y = np.abs(ts.y_rel_mm)
        runs.append({"max_creepage": float(m.creepage.max), "flange": bool(m.flange_contact), "c": ts.creepage,
                     "flange_crossings": int(np.sum((y[:, 1:] > half) & (y[:, :-1] <= half)))})
    wall = time.perf_counter() - t0
    rows = []
    for level in LEVELS:
        sp = stochastic({**base, "creepage_limit": level})
        v = sp["validity"]
        # the runs' window is the track's run time T = L / V: the estimate as the service gives it
        frac = float(np.mean([r["max_creepage"] >= level for r in runs]))
        counted = float(np.mean([np.sum((r["c"][:, 1:] > level) & (r["c"][:, :-1] <= level)) for r in runs]))
        rows.append({"level": level, "estimate_p_exceed": v["exceedance_probability"], "seed_fraction": frac,
                     "expected_crossings": v["expected_exceedances"], "counted_crossings_mean": counted})
    sp = stochastic(base)
    v = sp["validity"]
    flange_frac = float(np.mean([r["flange"] for r in runs]))
    valid_frac = float(np.mean([(r["max_creepage"] < v["creepage_limit"]) and not r["flange"] for r in runs]))
    out = {"seeds": a.seeds, "scenario": base, "wall_s": wall, "creepage": rows,
           "flange": {"estimate": v["flange_contact_probability"], "seed_fraction": flange_frac,
                      "expected_contacts": v["expected_flange_contacts"],
                      "counted_contacts_mean": float(np.mean([r["flange_crossings"] for r in runs]))},
           "valid": {"estimate_p_valid": v["linear_model_valid_probability"], "seed_fraction": valid_frac,
                     "verdict": v["linear_model_valid"], "confidence": v["confidence"]},
           "seed_max_creepage": [r["max_creepage"] for r in runs]}
    if a.json:
        print(json.dumps(out, indent=1))
        return
    print(f"{a.seeds} seeds, {a.speed_kmh:g} km/h, QN1 spectrum, {a.length_m:g} m ({wall:.0f} s)")
    print(f"{'level':>8} {'P est.':>8} {'seeds':>7} {'N est.':>8} {'N counted':>10} {'ratio':>6}")
    for r in rows:
        ratio = r["expected_crossings"] / r["counted_crossings_mean"] if r["counted_crossings_mean"] else math.inf
        print(f"{r['level']:8.2e} {r['estimate_p_exceed']:8.3f} {r['seed_fraction']:7.3f} "
              f"{r['expected_crossings']:8.3f} {r['counted_crossings_mean']:10.3f} {ratio:6.2f}")
    fl = out["flange"]
    print(f"flange contact: P estimate {fl['estimate']:.3f}, seeds {flange_frac:.3f}; crossings of sigma/2 "
          f"expected {fl['expected_contacts']:.3f}, counted {fl['counted_contacts_mean']:.3f} per run")
    print(f"P(valid): estimate {out['valid']['estimate_p_valid']:.3f}, seeds valid {valid_frac:.3f}; "
          f"verdict {'valid' if v['linear_model_valid'] else 'NOT valid'} at confidence {v['confidence']:g}")


if __name__ == "__main__":
    main()
