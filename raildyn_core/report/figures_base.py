"""What every figure module shares: the formats, the resolution, a display-free figure, repeatable bytes.

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas, never through pyplot, so
rendering needs no display, keeps no global figure state and is safe in a web worker thread.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

FORMATS = ("png", "svg")
#: Resolution of PNG output, dots per inch; figure sizes are in inches, so PNG size = size x DPI.
DPI = 100
#: Longest line drawn per curve; longer series are reduced to min/max pairs per bucket, which keeps every
#: peak that a reader would look for while keeping SVG files small.
MAX_POINTS_PER_LINE = 4000
#: Default validity limit of creepage for the linear model (the paper's 0.0015; scenario.creepage_limit).
DEFAULT_CREEPAGE_LIMIT = 0.0015
#: The three carbody points of ``post.timeseries.POINTS`` as figure labels.
POINT_LABELS = {"centre": "carbody centre", "front": "above front bogie", "rear": "above rear bogie"}


def check_fmt(fmt: str) -> None:
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; allowed: {', '.join(FORMATS)}")


def new_figure(size_in: tuple[float, float]) -> Figure:
    """A figure of that size (inches) on the Agg canvas."""
    fig = Figure(figsize=size_in, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def to_bytes(fig: Figure, fmt: str) -> bytes:
    buf = io.BytesIO()
    # no date or software stamp: equal inputs give equal bytes, so figures can be cached and compared
    metadata = {"Date": None} if fmt == "svg" else {"Software": None}
    # a fixed salt makes the SVG element ids repeatable (they are random otherwise)
    with rc_context({"svg.hashsalt": "raildyn"}):
        fig.savefig(buf, format=fmt, dpi=DPI, metadata=metadata)
    return buf.getvalue()


def thin(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS_PER_LINE) -> tuple[np.ndarray, np.ndarray]:
    """Reduce a long line to the min and max of each bucket, in time order; short lines pass unchanged."""
    n = len(t)
    if n <= max_points:
        return t, y
    n_buckets = max_points // 2
    edges = np.linspace(0, n, n_buckets + 1).astype(int)
    picks: list[int] = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        seg = y[a:b]
        i_min, i_max = a + int(np.argmin(seg)), a + int(np.argmax(seg))
        picks.extend(sorted((i_min, i_max)))
    idx = np.asarray(picks)
    return t[idx], y[idx]


#: A limit line is brought into view when it lies within this many data spans of the data; farther out
#: it would squash the data to a flat line (a 0.1 mm harmonic case against the 0.0015 creepage limit),
#: so it is named at the axis edge instead.
LIMIT_REACH_SPANS = 1.0


def scale_to_data(ax, arrays: Sequence[np.ndarray], limits: Sequence[tuple[float, str | None]] = (), *,
                  color: str = "red") -> list[float]:
    """Scale the y axis to the data and draw the limits that fit; name the others at the edge.

    A limit within ``LIMIT_REACH_SPANS`` data spans of the data widens the axis and is drawn as a dashed
    line; one farther out is written at the top (or bottom) edge with the data's peak as a fraction of
    it, so the reader sees both the signal and how far it stays from the limit. A limit labelled None
    (the mirror of a symmetric pair) is drawn when it fits but not named. Returns the limits drawn.
    """
    finite = [a[np.isfinite(a)] for a in arrays]
    finite = [a for a in finite if a.size]
    lo = min((float(a.min()) for a in finite), default=0.0)
    hi = max((float(a.max()) for a in finite), default=0.0)
    span = hi - lo
    if span <= 0.0:  # a constant signal: a band around it
        span = max(abs(hi) * 0.2, 1e-12)
        lo, hi = lo - span / 2, hi + span / 2
    y0, y1 = lo, hi
    drawn: list[float] = []
    off: list[tuple[float, str]] = []
    for value, label in limits:
        if lo - LIMIT_REACH_SPANS * span <= value <= hi + LIMIT_REACH_SPANS * span:
            y0, y1 = min(y0, value), max(y1, value)
            ax.axhline(value, color=color, ls="--", lw=1.2, label=label)
            drawn.append(value)
        elif label is not None:
            off.append((value, label))
    pad = 0.06 * (y1 - y0)
    ax.set_ylim(y0 - pad, y1 + pad)
    peak = max(abs(lo), abs(hi))
    for k, (value, label) in enumerate(off):
        above = value > hi
        ax.annotate(f"{'above' if above else 'below'}: {label}, off scale (peak {peak / abs(value):.1%} of it)",
                    (0.01, 0.98 - 0.09 * k if above else 0.02 + 0.09 * k), xycoords="axes fraction",
                    va="top" if above else "bottom", ha="left", fontsize="x-small", color=color,
                    bbox={"fc": "white", "alpha": 0.8, "lw": 0})
    return drawn


__all__ = ["DEFAULT_CREEPAGE_LIMIT", "DPI", "FORMATS", "LIMIT_REACH_SPANS", "MAX_POINTS_PER_LINE", "POINT_LABELS",
           "check_fmt", "new_figure", "scale_to_data", "thin", "to_bytes"]
