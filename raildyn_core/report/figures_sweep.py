"""Sweep figures of a batch: the response against speed and against amplitude for each model, with the
linear model's validity boundary marked (conventions of :mod:`raildyn_core.report.figures_base`).

Four panels: the carbody lateral acceleration (max |a| at each model's critical point, m/s^2) and the
largest creepage, each against speed (one curve per amplitude) and against amplitude (one curve per
speed). Linear runs are solid lines with circles, non-linear runs dashed with squares, one colour per
curve. A scenario whose linear result is judged invalid (``verdict.verdict_of``: creepage above the
limit or flange contact) is ringed in red, and where a curve passes from valid to invalid a dotted
vertical line marks the boundary halfway between the last valid and the first invalid point. The
creepage panels draw the validity limit (scaled to the data like every figure: ``scale_to_data``).

The input is the batch's rows, ``{"scenario": {...}, "result": {...}}`` (Scenario and Result JSON);
rows without a result (queued, failed) are left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from raildyn_core.post.timeseries import MODEL_LABELS, MODEL_NAMES
from raildyn_core.report.figures_base import check_fmt, new_figure, scale_to_data, to_bytes
from raildyn_core.verdict import verdict_of

MODELS = ("linear", "nonlinear")
STYLES = {"linear": ("-", "o"), "nonlinear": ("--", "s")}
SIZE_IN = (12.8, 8.4)


@dataclass(frozen=True)
class SweepPoint:
    """One finished scenario of the sweep: its coordinates, each model's responses, the verdict."""

    speed_kmh: float
    amplitude_mm: float | None
    track: str  # the curve's label part for tracks without an amplitude (random QN1, measured)
    acc: dict[str, float]  # model -> max |a| at its critical point, m/s^2
    creepage: dict[str, float]  # model -> largest creepage, -
    valid: bool | None
    creepage_limit: float | None


def points(rows: list[dict]) -> list[SweepPoint]:
    """The finished rows as sweep points (the figure draws exactly these; tests read them back)."""
    out = []
    for r in rows:
        sc, res = r.get("scenario") or {}, r.get("result") or {}
        if not res or sc.get("speed_kmh") is None:
            continue
        track = sc.get("track") or {}
        acc, creep = {}, {}
        for m, mr in (res.get("models") or {}).items():
            a = mr.get("acceleration") or {}
            peaks = [float(v["max"]) for v in a.values() if isinstance(v, dict) and v.get("max") is not None]
            if peaks:
                acc[m] = max(peaks)
            c = (mr.get("creepage") or {}).get("max")
            if c is not None:
                creep[m] = float(c)
        label = track.get("type", "")
        if label == "random" and track.get("quality"):
            label = f"random {track['quality']}"
        validity = res.get("validity") or {}
        amp = track.get("amplitude_mm")
        out.append(SweepPoint(float(sc["speed_kmh"]), None if amp is None else float(amp), label, acc, creep,
                              verdict_of(validity) if validity else None, validity.get("creepage_limit")))
    return out


def is_sweep(pts: list[SweepPoint]) -> bool:
    """Worth a sweep figure: at least two points that differ in speed or in amplitude."""
    return len({(p.speed_kmh, p.amplitude_mm) for p in pts}) >= 2


def _curves(pts: list[SweepPoint], along: str) -> dict[str, list[SweepPoint]]:
    """Points by curve, each sorted along the x quantity: per amplitude (against speed) or per speed."""
    out: dict[str, list[SweepPoint]] = {}
    for p in pts:
        if along == "speed":
            key = f"{p.amplitude_mm:g} mm" if p.amplitude_mm is not None else p.track
        else:
            if p.amplitude_mm is None:
                continue
            key = f"{p.speed_kmh:g} km/h"
        out.setdefault(key, []).append(p)
    for ps in out.values():
        ps.sort(key=lambda p: p.speed_kmh if along == "speed" else (p.amplitude_mm or 0.0))
    return out


def _x(p: SweepPoint, along: str) -> float:
    return p.speed_kmh if along == "speed" else float(p.amplitude_mm or 0.0)


def _panel(ax, pts: list[SweepPoint], along: str, quantity: str) -> None:
    curves = _curves(pts, along)
    arrays = []
    for k, (label, ps) in enumerate(curves.items()):
        color = f"C{k % 10}"
        xs = np.array([_x(p, along) for p in ps])
        for m in MODELS:
            ys = np.array([getattr(p, quantity).get(m, np.nan) for p in ps])
            if np.all(np.isnan(ys)):
                continue
            ls, marker = STYLES[m]
            ax.plot(xs, ys, ls=ls, marker=marker, color=color, ms=5, lw=1.4,
                    label=f"{MODEL_NAMES[m]}, {label}", gid=f"sweep:{quantity}:{along}:{m}:{label}")
            arrays.append(ys)
            bad = np.array([p.valid is False for p in ps])
            if bad.any():
                ax.plot(xs[bad], ys[bad], ls="none", marker="o", ms=11, mfc="none", mec="red", mew=1.3)
        for a, b in zip(ps[:-1], ps[1:], strict=True):  # the validity boundary along this curve
            if a.valid is not None and b.valid is not None and a.valid != b.valid:
                ax.axvline(0.5 * (_x(a, along) + _x(b, along)), color=color, ls=":", lw=1.3)
    limits: list[tuple[float, str | None]] = []
    lim = next((p.creepage_limit for p in pts if p.creepage_limit is not None), None)
    if quantity == "creepage" and lim is not None:
        limits.append((float(lim), f"validity limit {lim:g}"))
    scale_to_data(ax, arrays, limits)
    ax.set_xlabel("speed V, km/h" if along == "speed" else "amplitude, mm")
    ax.set_ylabel("carbody lateral acceleration max |a|, m/s$^2$" if quantity == "acc"
                  else "largest creepage, -")
    ax.grid(alpha=0.3)
    if curves:
        ax.legend(fontsize="x-small", ncol=2, loc="best")
    else:  # random or measured tracks have no amplitude
        ax.text(0.5, 0.5, f"no {along} varies in these runs", transform=ax.transAxes, ha="center", color="0.4")


def render_sweep(rows: list[dict], fmt: str = "png", title: str = "sweep") -> bytes:
    """The sweep figure of a batch's rows (see the module docstring); PNG or SVG bytes."""
    check_fmt(fmt)
    return to_bytes(sweep_figure(rows, title), fmt)


def sweep_figure(rows: list[dict], title: str = "sweep"):
    """The figure object (tests read its lines: ``gid`` names each curve)."""
    pts = points(rows)
    fig = new_figure(SIZE_IN)
    axes = fig.subplots(2, 2)
    for j, along in enumerate(("speed", "amplitude")):
        for i, quantity in enumerate(("acc", "creepage")):
            ax = axes[i][j]
            _panel(ax, pts, along, quantity)
            what = "acceleration" if quantity == "acc" else "creepage"
            ax.set_title(f"{what} against {along}", fontsize="medium")
    n_bad = sum(p.valid is False for p in pts)
    fig.suptitle(f"{title}: {len(pts)} runs; red rings: linear model invalid ({n_bad}), dotted: validity "
                 f"boundary; {MODEL_LABELS['linear']} solid, {MODEL_LABELS['nonlinear']} dashed", fontsize="medium")
    return fig


__all__ = ["SweepPoint", "is_sweep", "points", "render_sweep", "sweep_figure"]
