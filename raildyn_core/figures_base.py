"""What every figure module shares: the formats, the resolution, a display-free figure, repeatable bytes.

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas, never through pyplot, so
rendering needs no display, keeps no global figure state and is safe in a web worker thread.
"""

from __future__ import annotations

import io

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


__all__ = ["DPI", "FORMATS", "MAX_POINTS_PER_LINE", "check_fmt", "new_figure", "thin", "to_bytes"]
