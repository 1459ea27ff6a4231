"""Ensemble statistics of random-track runs, and the spectral method against the time domain.

    NUMBA_CACHE_DIR=.numba_cache .venv/bin/python bench/ensemble_stats.py [--seeds 20] [--scaling paper]

1. The issue's check: the linear model's exact spectral RMS against the mean of five time-domain linear
   runs with ``"scaling": "spectrum"`` (160 km/h, QN1, 4500 m), with both wall times.
2. 20 seeds of QN1 at 100 and 200 km/h, both models (in-process, the same code a batch's workers run):
   mean, sd, t-based 95 % interval of the mean and 2.5-97.5 % of the runs, per model and for the
   per-seed difference (linear - nonlinear) / nonlinear x 100, beside the spectral expectation.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from raildyn_core.analysis.ensemble import EnsembleSpec, statistics
from raildyn_core.analysis.stochastic import stochastic
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate

POINTS = ("centre", "front", "rear")


def spectral_check() -> None:
    base = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1", "length_m": 4500, "scaling": "spectrum"},
            "models": ["linear"]}
    stochastic(base)  # first call loads and compiles; time the second
    t0 = time.perf_counter()
    sp = stochastic(base)
    t_sp = time.perf_counter() - t0
    t0 = time.perf_counter()
    runs = [simulate(Scenario.model_validate({**base, "track": {**base["track"], "seed": s}})) for s in range(5)]
    t_td = time.perf_counter() - t0
    print("1. spectral vs five time-domain linear runs (160 km/h, QN1, 4500 m, scaling spectrum, band 3-150 m)")
    print(f"   spectral call {t_sp * 1e3:.0f} ms; five runs {t_td:.2f} s")
    print(f"   {'point':8s} {'spectral':>10s} {'mean of 5':>10s} {'sd of 5':>9s} {'diff %':>7s}")
    for p in POINTS:
        v = np.array([r.result.models["linear"].acceleration[p].rms for r in runs])
        print(f"   {p:8s} {sp['acceleration_rms'][p]:10.5f} {v.mean():10.5f} {v.std(ddof=1):9.5f} "
              f"{(sp['acceleration_rms'][p] / v.mean() - 1) * 100:+7.2f}")


def _fmt(st: dict, digits: int = 4) -> str:
    if not st or st.get("mean") is None:
        return "-"
    ci, pr = st["ci95_mean"], st["p2_5_p97_5"]
    f = f"{{:.{digits}f}}"
    return (f"{f.format(st['mean'])} +- {f.format(st['sd'])}  CI [{f.format(ci[0])}, {f.format(ci[1])}]  "
            f"runs [{f.format(pr[0])}, {f.format(pr[1])}]")


def ensemble_table(speed: float, n_seeds: int, scaling: str, duration_s: float) -> None:
    spec = EnsembleSpec.model_validate({"scenario": {"speed_kmh": speed, "duration_s": duration_s,
                                                     "track": {"type": "random", "quality": "QN1", "scaling": scaling}},
                                        "n_seeds": n_seeds})
    t0 = time.perf_counter()
    entries = [(s.model_dump(mode="json"), simulate(s).result.model_dump(mode="json")) for s in spec.scenarios()]
    wall = time.perf_counter() - t0
    g = statistics(entries)
    tr = g["scenario"]["track"]
    print(f"\n2. {speed:g} km/h, QN1, scaling {tr['scaling']}, band {tr['wavelength_band_m']} m, amplitude table "
          f"{tr['amplitude_table']}, {duration_s:g} s, seeds 0-{n_seeds - 1} ({wall:.1f} s for {2 * n_seeds} runs)")
    spec_rms = g["spectral"]["acceleration_rms"] if g["spectral"] else {}
    for key in [f"acceleration_rms.{p}" for p in POINTS] + [f"acceleration_max.{p}" for p in POINTS] + ["creepage_max"]:
        digits = 6 if key.startswith("creepage") else 4
        print(f"   {key}")
        exact = spec_rms.get(key.split(".")[1]) if key.startswith("acceleration_rms") else None
        if exact is not None:
            print(f"      spectral (linear, exact)  {exact:.4f}  (K = {g['spectral']['K']:.4g})")
        for m in ("linear", "nonlinear"):
            print(f"      {m:10s} {_fmt(g['models'][m][key], digits)}")
        print(f"      diff %     {_fmt(g['difference_pct'][key], 2)}")
    print(f"   linear model valid in {g['linear_valid_fraction']:.0%} of the runs; spectral exceedance probability "
          f"{g['spectral']['exceedance_probability']:.3g}" if g["spectral"] else "")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--scaling", default="paper", choices=["paper", "spectrum"])
    p.add_argument("--duration", type=float, default=60.0, help="run length, s (default 60, as the paper)")
    args = p.parse_args()
    spectral_check()
    for v in (100.0, 200.0):
        ensemble_table(v, args.seeds, args.scaling, args.duration)


if __name__ == "__main__":
    main()
