"""The report's ensemble section, as data for its template: statistics of the ensembles (scenarios
differing only in the random-track seed) among nested rows, with the linear model's exact spectral
expectation and its acceleration PSD, modes marked."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from raildyn_core.post.timeseries import MODEL_NAMES, POINTS
from raildyn_core.report.rows import MODELS, as_dict, creep, num

#: statistics of an ensemble shown in the report (keys of ``ensemble.STATISTICS``); the template names them
STATISTICS = (*(f"acceleration_rms.{p}" for p in POINTS), *(f"acceleration_max.{p}" for p in POINTS),
              "creepage_max", *(f"sperling_wz.{p}" for p in POINTS))


@dataclass
class Stat:
    """One statistic over the runs of an ensemble, formatted; ``ci``, ``spread`` (low, high) or None."""

    mean: str
    sd: str
    ci: tuple[str, str] | None
    spread: tuple[str, str] | None


@dataclass
class StatRow:
    name: str  # e.g. "acceleration_rms"
    point: str  # "" for a statistic over the whole vehicle
    exact: str  # the spectral (exact) value, or ""
    stats: list[Stat | None]  # per model, then the difference when the ensemble has one


@dataclass
class Group:
    speed: str
    quality: Any
    scaling: Any
    band: Any
    n: int
    n_missing: int
    models: list[str]  # display names
    has_difference: bool
    rows: list[StatRow]
    spectral_note: dict[str, Any] | None = None
    psd: bytes | None = None


def _stat(st: dict | None, fmt: Callable[[Any], str]) -> Stat | None:
    if not st or st.get("mean") is None:
        return None
    ci, pr = st.get("ci95_mean"), st.get("p2_5_p97_5")
    return Stat(mean=fmt(st["mean"]), sd=fmt(st["sd"]) if st.get("sd") is not None else "",
                ci=(fmt(ci[0]), fmt(ci[1])) if ci else None, spread=(fmt(pr[0]), fmt(pr[1])) if pr else None)


def _format_of(key: str) -> Callable[[Any], str]:
    if key.startswith("creepage"):
        return creep
    if "sperling" in key:
        return lambda v: num(v, 3)
    return num


def ensemble_groups(rows: list[dict]) -> list[Group]:
    """The ensembles among ``rows`` (report rows), each with its statistics and spectral expectation."""
    from raildyn_core.analysis.ensemble import ensembles
    from raildyn_core.report.figures_modal import render_spectral_psd

    pairs = [(as_dict(r).get("scenario"), as_dict(r).get("result")) for r in rows]
    if not any(isinstance(s, dict) for s, _ in pairs):
        return []
    found = ensembles([(s if isinstance(s, dict) else None, res if isinstance(res, dict) else None)
                       for s, res in pairs])
    groups = []
    for g in found:
        sc, spec = g["scenario"], g.get("spectral")
        tr = sc.get("track", {})
        models = [m for m in MODELS if m in g["models"]]
        stat_rows = []
        for key in STATISTICS:
            name, _, point = key.partition(".")
            exact = ""
            if spec is not None and name == "acceleration_rms":
                exact = num(spec["acceleration_rms"][point])
            elif spec is not None and name == "sperling_wz":
                exact = num(spec["sperling_wz"][point], 3)
            stats = [_stat(g["models"][m].get(key), _format_of(key)) for m in models]
            if g["difference_pct"]:
                stats.append(_stat(g["difference_pct"].get(key), lambda v: f"{float(v):+.1f}"))
            stat_rows.append(StatRow(name, point, exact, stats))
        group = Group(speed=num(sc.get("speed_kmh"), 0), quality=tr.get("quality"),
                      scaling=tr.get("scaling", "paper"), band=tr.get("wavelength_band_m"), n=g["n"],
                      n_missing=g["n_missing"], models=[MODEL_NAMES[m] for m in models],
                      has_difference=bool(g["difference_pct"]), rows=stat_rows)
        if spec is not None:
            group.spectral_note = {"K": f"{spec['K']:.4g}", "K_method": spec["K_method"],
                                   "exceedance": f"{spec['exceedance_probability']:.3g}",
                                   "flange": f"{spec['flange_contact_probability']:.3g}",
                                   "p_valid": f"{spec['linear_model_valid_probability']:.3g}",
                                   "valid": spec["linear_model_valid"], "confidence": f"{spec['confidence']:g}",
                                   "seed_fraction": ("" if g.get("linear_valid_fraction") is None
                                                     else f"{g['linear_valid_fraction']:.0%}"),
                                   "wall_ms": f"{spec['wall_time_s'] * 1e3:.0f}"}
            try:
                from raildyn_core.analysis.stochastic import stochastic

                group.psd = render_spectral_psd(stochastic({**sc, "track": {**tr, "seed": 0}}), "png",
                                                title=f"{num(sc.get('speed_kmh'), 0)} km/h, {tr.get('quality')}")
            except (ValueError, KeyError):
                pass
        groups.append(group)
    return groups
