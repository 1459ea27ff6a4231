"""Ensembles of random-track realisations: N seeds of one scenario, and their statistics.

A single random-track run is one realisation; its RMS depends on the seed by tens of percent. An
ensemble runs the same scenario with N seeds (listed, or counted from ``first_seed``) and reports every
statistic as

- ``mean`` and ``sd`` (sample standard deviation, ddof = 1) over the realisations;
- ``ci95_mean``: the 95 % confidence interval of the mean, mean -+ t_{0.975, N-1} sd / sqrt(N)
  (Student's t): how well N runs pin down the expected value;
- ``p2_5_p97_5``: the 2.5 and 97.5 percentiles of the realisations (numpy's linear interpolation):
  the spread of single runs, what one more run would fall in 95 % of the time.

Both are given because they answer different questions; with 20 seeds the first is about 4.5 times
narrower than the second. Statistics are per model and for the model difference, taken per seed (the
two models of one seed see the same track): ``linear - nonlinear`` and ``(linear - nonlinear) /
nonlinear x 100``. For the linear model the exact expectation from ``analysis.stochastic`` is given
beside the ensemble mean when the scenario allows it.
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Any

import numpy as np
from pydantic import BeforeValidator, Field, model_validator

from raildyn_core.post.timeseries import POINTS
from raildyn_core.request_base import JsonInt, integral
from raildyn_core.schema.scenario import RandomTrack, Request, Scenario
from raildyn_core.verdict import verdict_of

#: Largest ensemble accepted in one request (the batch limit of the service applies too).
MAX_SEEDS = 1000
#: Ensembles of one batch given the spectral expectation beside their statistics.
MAX_SPECTRAL = 20
#: Statistics taken from each model's result, as (name, path into the result's model block).
STATISTICS: tuple[tuple[str, tuple], ...] = (
    *((f"acceleration_rms.{p}", ("acceleration", p, "rms")) for p in POINTS),
    *((f"acceleration_max.{p}", ("acceleration", p, "max")) for p in POINTS),
    ("creepage_max", ("creepage", "max")),
    *((f"creepage_max.wheelset_{j + 1}", ("creepage", "per_wheelset_max", j)) for j in range(4)),
    *((f"sperling_wz.{p}", ("comfort", p, "sperling_wz")) for p in POINTS),
    *((f"en12299_cc_y_p95.{p}", ("comfort", p, "en12299_cc_y_p95_ms2")) for p in POINTS),
)


class EnsembleSpec(Request):
    """N realisations of one random-track scenario: ``seeds`` listed, or ``n_seeds`` counted from
    ``first_seed``. The scenario's own ``track.seed`` is replaced."""

    scenario: Scenario
    seeds: list[JsonInt] | None = Field(default=None, min_length=2, max_length=MAX_SEEDS,
                                    description="seeds of the realisations (distinct)")
    # the bounds inside the Annotated, before the validator: outside, the document got "ge"/"le" keys
    n_seeds: Annotated[int, Field(ge=2, le=MAX_SEEDS), BeforeValidator(integral)] | None = Field(
        default=None, description="number of seeds")
    first_seed: JsonInt = Field(default=0, ge=0, le=2**32 - MAX_SEEDS, description="first seed with n_seeds")

    @model_validator(mode="after")
    def _check(self) -> EnsembleSpec:
        if not isinstance(self.scenario.track, RandomTrack):
            raise ValueError(f"scenario.track: an ensemble needs a random track, got {self.scenario.track.type!r}")
        if (self.seeds is None) == (self.n_seeds is None):
            raise ValueError("give exactly one of seeds or n_seeds")
        if self.seeds is not None:
            if len(set(self.seeds)) != len(self.seeds):
                raise ValueError("seeds: each seed may be given once")
            bad = [s for s in self.seeds if not 0 <= s <= 2**32 - 1]
            if bad:
                raise ValueError(f"seeds: {bad[0]} is outside 0 .. 2^32 - 1")
        return self

    def seed_list(self) -> list[int]:
        if self.seeds is not None:
            return list(self.seeds)
        assert self.n_seeds is not None  # the validator asks for exactly one of the two
        return list(range(self.first_seed, self.first_seed + self.n_seeds))

    def scenarios(self) -> list[Scenario]:
        base = self.scenario.model_dump(mode="json")
        return [Scenario.model_validate({**base, "track": {**base["track"], "seed": s}}) for s in self.seed_list()]


def summary(values: list[float] | np.ndarray) -> dict[str, Any]:
    """mean, sd, t-based 95 % interval of the mean and 2.5-97.5 percentiles of finite values."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    n = int(v.size)
    if n == 0:
        return {"n": 0, "mean": None, "sd": None, "ci95_mean": None, "p2_5_p97_5": None}
    mean = float(v.mean())
    if n == 1:
        return {"n": 1, "mean": mean, "sd": None, "ci95_mean": None, "p2_5_p97_5": None}
    sd = float(v.std(ddof=1))
    from scipy import stats as sps  # here: scipy.stats is 0.2 s of the API's start-up

    half = float(sps.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    lo, hi = np.percentile(v, [2.5, 97.5])
    return {"n": n, "mean": mean, "sd": sd, "ci95_mean": [mean - half, mean + half],
            "p2_5_p97_5": [float(lo), float(hi)]}


def _get(block: Any, path: tuple) -> float | None:
    for key in path:
        if block is None:
            return None
        try:
            block = block[key]
        except (KeyError, IndexError, TypeError):
            return None
    return float(block) if isinstance(block, (int, float)) and not isinstance(block, bool) else None


def group_key(scenario: dict) -> str | None:
    """The scenario without its seed (canonical JSON), or None unless it has a random track."""
    track = scenario.get("track") or {}
    if track.get("type") != "random":
        return None
    return json.dumps({**scenario, "track": {k: v for k, v in track.items() if k != "seed"}}, sort_keys=True)


def _spectral(scenario: dict) -> dict | None:
    from raildyn_core.analysis.stochastic import stochastic
    from raildyn_core.errors import SimulationError

    try:
        sp = stochastic(scenario)
    except (ValueError, SimulationError):
        return None
    return {"acceleration_rms": sp["acceleration_rms"], "creepage_rms": sp["creepage_rms"],
            "sperling_wz": {p: sp["comfort"][p]["sperling_wz"] for p in POINTS},
            "en12299_weighted_rms": {p: sp["comfort"][p]["en12299_weighted_rms_ms2"] for p in POINTS},
            "exceedance_probability": sp["validity"]["exceedance_probability"],
            "flange_contact_probability": sp["validity"]["flange_contact_probability"],
            "linear_model_valid_probability": sp["validity"]["linear_model_valid_probability"],
            "linear_model_valid": sp["validity"]["linear_model_valid"],
            "confidence": sp["validity"]["confidence"],
            "K": sp["track"]["K"], "K_method": sp["track"]["K_method"], "wall_time_s": sp["wall_time_s"]}


def statistics(entries: list[tuple[dict, dict | None]], spectral: bool = True) -> dict[str, Any]:
    """Ensemble statistics of realisations of one scenario.

    Parameters
    ----------
    entries : list of (scenario dict, result dict or None)
        The realisations (result None: not finished or failed; left out, and counted).
    spectral : bool
        Also compute the linear model's exact expectation (``analysis.stochastic``).

    Returns
    -------
    dict
        ``{"n", "n_missing", "seeds", "scenario" (seed removed), "models": {model: {statistic: summary}},
        "difference": {statistic: summary of linear - nonlinear}, "difference_pct": {...},
        "linear_valid_fraction", "spectral": {...} or None, "interval_note"}``.
    """
    done = [(s, r) for s, r in entries if r is not None]
    seeds = [s.get("track", {}).get("seed", 0) for s, _ in done]
    models = sorted({m for _, r in done for m in (r.get("models") or {})})
    out_models: dict[str, dict] = {}
    values: dict[str, dict[str, list]] = {}
    for m in models:
        values[m] = {name: [_get(r.get("models", {}).get(m), path) for _, r in done] for name, path in STATISTICS}
        out_models[m] = {name: summary(v) for name, v in values[m].items()}
    diff, pct = {}, {}
    if "linear" in values and "nonlinear" in values:
        for name, _ in STATISTICS:
            a, b = values["linear"][name], values["nonlinear"][name]
            d = [x - y for x, y in zip(a, b, strict=True) if x is not None and y is not None]
            p = [(x - y) / y * 100.0 for x, y in zip(a, b, strict=True) if x is not None and y is not None and y != 0]
            diff[name], pct[name] = summary(d), summary(p)
    # each seed's verdict by the one rule, from its validity block's parts (results.verdict_of)
    verdicts = [verdict_of(r.get("validity")) for _, r in done]
    valid = [v for v in verdicts if isinstance(v, bool)]
    base = dict(entries[0][0]) if entries else {}
    if base.get("track"):
        base["track"] = {k: v for k, v in base["track"].items() if k != "seed"}
    spec = _spectral({**base, "track": {**base["track"], "seed": 0}}) if spectral and base.get("track") else None
    return {
        "n": len(done), "n_missing": len(entries) - len(done), "seeds": seeds, "scenario": base,
        "models": out_models, "difference": diff, "difference_pct": pct,
        "linear_valid_fraction": (sum(valid) / len(valid)) if valid else None,
        "spectral": spec,
        "interval_note": "ci95_mean: t-based 95 % interval of the mean (uncertainty of the expected value); "
                         "p2_5_p97_5: 2.5-97.5 percentiles of the realisations (spread of single runs); "
                         "difference: per seed, linear - nonlinear and (linear - nonlinear) / nonlinear x 100",
    }


def ensembles(entries: list[tuple[dict | None, dict | None]], spectral: bool = True) -> list[dict[str, Any]]:
    """Group a batch's scenarios into ensembles (same scenario but for the random-track seed, at least two
    seeds) and give the statistics of each, in order of first appearance."""
    groups: dict[str, list[tuple[dict, dict | None]]] = {}
    for sc, res in entries:
        key = group_key(sc) if sc else None
        if sc and key is not None:
            groups.setdefault(key, []).append((sc, res))
    found = [g for g in groups.values() if len(g) >= 2]
    # the spectral expectation costs 0.1-0.5 s per ensemble: a batch of many small ensembles gets it for the
    # first MAX_SPECTRAL ones only (the others say "spectral": null)
    return [statistics(g, spectral and i < MAX_SPECTRAL) for i, g in enumerate(found)]


__all__ = ["EnsembleSpec", "summary", "statistics", "ensembles", "group_key", "STATISTICS", "MAX_SEEDS"]
