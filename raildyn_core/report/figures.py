"""Figures of a run, as PNG or SVG bytes (matplotlib, no display).

Figures are built as :mod:`raildyn_core.report.figures_base` says: no display, no global state, repeatable bytes.

Names for :func:`render` are in :data:`FIGURE_NAMES`:

``acceleration``
    Carbody lateral acceleration at the centre, above the front and above the rear bogie, one row per point,
    one column per model (linear and non-linear side by side, as the paper's Figs. 6-8, 11-12, 15-16).
``creepage``
    Creepage sqrt(nu_x^2 + nu_y^2) per wheelset (the larger of its two wheels) over time, with the linear
    model's validity limit, one panel per model.
``track``
    Lateral track irregularity zeta seen by each wheelset, mm (the same input for every model), against
    the distance travelled when ``speed_kmh`` is given (time on the top axis), else against time; each
    wheelset in its own colour, line style and width, as the rear ones follow the front one closely.
``psd``
    Welch PSD of the three accelerations, one panel per model (see :mod:`raildyn_core.post.spectra`).
``forces``
    Wheel-rail forces (see :mod:`raildyn_core.post.safety`): Y/Q of every wheel and the track shift force
    sum Y of every wheelset over time, with the EN 14363 limits; with ``speed_kmh`` the 2 m sliding mean
    on which the standard judges them is drawn over the raw signal. One column per model.

The y axes are scaled to the data: a limit line far from it would flatten the signal, so a limit within
one data span is drawn and one farther out is named at the axis edge with the peak as a fraction of it
(:func:`raildyn_core.report.figures_base.scale_to_data`). The two models on the same axes with their difference
are the ``compare`` figure (:mod:`raildyn_core.report.figures_compare`). The figures of analyses are in
``figures_analysis`` (domain sweep and map, sensitivities), ``figures_modal`` (root locus, stationary PSD),
``figures_sweep`` (a batch) and ``figures_conicity``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from raildyn_core.post import spectra
from raildyn_core.post.timeseries import MODEL_LABELS, POINTS, TimeSeries
from raildyn_core.report.figure_names import FIGURE_NAMES
from raildyn_core.report.figures_base import (
    DEFAULT_CREEPAGE_LIMIT,
    DPI,
    FORMATS,
    MAX_POINTS_PER_LINE,
    POINT_LABELS,
    check_fmt,
    new_figure,
    scale_to_data,
    thin,
    to_bytes,
)

#: Figure size per name, inches (width, height); a function of the number of models where it says so.
SIZE_IN = {
    "acceleration": lambda n_models: (5.0 * max(n_models, 1) + 1.0, 8.0),
    "creepage": lambda n_models: (5.0 * max(n_models, 1) + 1.0, 4.5),
    "track": lambda n_models: (8.0, 4.5),
    "psd": lambda n_models: (5.0 * max(n_models, 1) + 1.0, 4.5),
    "forces": lambda n_models: (5.0 * max(n_models, 1) + 1.0, 7.0),
}


def _model_label(name: str) -> str:
    return MODEL_LABELS.get(name, name)


def _new_figure(kind: str, n_models: int = 1) -> Figure:
    return new_figure(SIZE_IN[kind](n_models))


def _check_series(series: dict[str, TimeSeries]) -> list[str]:
    if not series:
        raise ValueError("no time series to plot")
    return list(series)


def _acceleration(fig: Figure, series: dict[str, TimeSeries], title: str) -> None:
    models = _check_series(series)
    axes = fig.subplots(len(POINTS), len(models), sharex=True, sharey="row", squeeze=False)
    for j, model in enumerate(models):
        ts = series[model]
        for i, point in enumerate(POINTS):
            ax = axes[i, j]
            ax.plot(*thin(ts.t_s, ts.acc[i]), lw=0.8, color=f"C{j}", label=_model_label(model))
            ax.grid(True, alpha=0.3)
            if i == 0:
                ax.set_title(_model_label(model))
            if j == 0:
                ax.set_ylabel(f"{POINT_LABELS[point]}\nlateral acc. (m/s$^2$)")
            if i == len(POINTS) - 1:
                ax.set_xlabel("time (s)")
            ax.legend(loc="upper right", fontsize="small")
    fig.suptitle(f"Carbody lateral acceleration: {title}")


def _creepage(fig: Figure, series: dict[str, TimeSeries], title: str, creepage_limit: float) -> None:
    models = _check_series(series)
    axes = fig.subplots(1, len(models), sharey=True, squeeze=False)[0]
    for j, model in enumerate(models):
        ts = series[model]
        ax = axes[j]
        cpw = ts.creepage_per_wheelset
        for w in range(cpw.shape[0]):
            ax.plot(*thin(ts.t_s, cpw[w]), lw=0.8, label=f"wheelset {w + 1}")
        ax.set_title(_model_label(model))
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
    # one y scale for the panels (shared): the data's, the limit drawn when near it, named when not
    limit = [(creepage_limit, f"validity limit {creepage_limit:g}")]
    data = [r for m in models for r in series[m].creepage_per_wheelset]
    for ax in axes:  # the same data and limit for each: the same scale, the limit on every panel or none
        scale_to_data(ax, data, limit)
        ax.legend(loc="upper right", fontsize="small")
    axes[0].set_ylabel("creepage $\\sqrt{\\nu_x^2+\\nu_y^2}$ (-)")
    fig.suptitle(f"Creepage per wheelset: {title}")


#: Line styles and widths of the four wheelsets of the track figure: the rear wheelsets run over the same
#: track a few metres later, so their traces nearly coincide; style and width keep each one visible.
WHEELSET_STYLES = (("-", 2.4), ("--", 1.8), ("-.", 1.3), (":", 1.0))


def _track(fig: Figure, series: dict[str, TimeSeries], title: str, speed_kmh: float | None) -> None:
    models = _check_series(series)
    ts = series[models[0]]  # the track input is the same for every model
    ax = fig.subplots()
    v = speed_kmh / 3.6 if speed_kmh else None
    x = ts.t_s * v if v else ts.t_s
    for w in range(ts.zeta_mm.shape[0]):
        ls, lw = WHEELSET_STYLES[w % len(WHEELSET_STYLES)]
        label = f"wheelset {w + 1}" + (" (leading)" if w == 0 else "")
        ax.plot(*thin(x, ts.zeta_mm[w]), lw=lw, ls=ls, color=f"C{w}", label=label)
    if v:
        ax.set_xlabel("distance travelled (m)")
        def to_time(d: Any) -> Any:
            return np.asarray(d) / v

        def to_distance(t: Any) -> Any:
            return np.asarray(t) * v

        top = ax.secondary_xaxis("top", functions=(to_time, to_distance))
        top.set_xlabel("time (s)")
    else:
        ax.set_xlabel("time (s)")
    ax.set_ylabel("lateral irregularity $\\zeta$ (mm)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
    ax.set_title(f"Track irregularity seen by each wheelset\n{title}")


def _psd(fig: Figure, series: dict[str, TimeSeries], title: str, start_s: float | None) -> None:
    models = _check_series(series)
    axes = fig.subplots(1, len(models), sharey=True, squeeze=False)[0]
    resolution = None
    p_max = 0.0
    for j, model in enumerate(models):
        out = spectra.psd(series[model], start_s=start_s)
        resolution = out["resolution_hz"]
        ax = axes[j]
        f = np.asarray(out["frequency_hz"])
        for point in POINTS:
            p = np.asarray(out["psd"][point])
            # a log axis cannot show zeros (a silent point, or the DC line after mean removal)
            ax.semilogy(f[p > 0], p[p > 0], lw=1.0, label=POINT_LABELS[point])
            p_max = max(p_max, float(p.max(initial=0.0)))
        ax.set_title(_model_label(model))
        ax.set_xlabel(f"frequency (Hz), resolution {resolution:g} Hz")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    if p_max > 0:
        # eight decades are plenty to see the peaks; below that is window leakage and round-off
        axes[0].set_ylim(p_max * 1e-8, p_max * 3.0)
    axes[0].set_ylabel("PSD of lateral acc. ((m/s$^2$)$^2$/Hz)")
    fig.suptitle(f"Power spectral density (Welch, Hann): {title}")


def _yq_rows(ts: TimeSeries) -> list[np.ndarray]:
    if ts.wheel_y_n is None or ts.wheel_q_n is None:
        return []
    return list(ts.wheel_y_n / np.maximum(ts.wheel_q_n, 1.0))


def _sum_y_rows(ts: TimeSeries) -> list[np.ndarray]:
    if ts.wheel_y_n is None:
        return []
    return list((ts.wheel_y_n[0::2] + ts.wheel_y_n[1::2]) / 1e3)


def _forces(fig: Figure, series: dict[str, TimeSeries], title: str, speed_kmh: float | None) -> None:
    from raildyn_core.post import safety
    models = _check_series(series)
    axes = fig.subplots(2, len(models), sharex=True, sharey="row", squeeze=False)
    for j, model in enumerate(models):
        ts = series[model]
        ax_yq, ax_sy = axes[0, j], axes[1, j]
        ax_yq.set_title(_model_label(model))
        ax_sy.set_xlabel("time (s)")
        if ts.wheel_y_n is None or ts.wheel_q_n is None:
            for ax in (ax_yq, ax_sy):
                ax.text(0.5, 0.5, "no wheel forces recorded", ha="center", va="center", transform=ax.transAxes)
            continue
        yq, sum_y = _yq_rows(ts), _sum_y_rows(ts)
        q0 = float(np.mean(ts.wheel_q_n[0::2] + ts.wheel_q_n[1::2])) / 2.0  # (11): each wheelset carries 2 Q0
        n_win = None
        if speed_kmh and ts.t_s.size > 1:
            n_win = safety.window_samples(speed_kmh / 3.6, 1.0 / (ts.t_s[1] - ts.t_s[0]))
        for ax, rows, labels in ((ax_yq, yq, [safety.wheel_label(i) for i in range(8)]),
                                 (ax_sy, sum_y, [f"wheelset {w + 1}" for w in range(4)])):
            for k, (y, lab) in enumerate(zip(rows, labels, strict=True)):
                if n_win is None:
                    ax.plot(*thin(ts.t_s, y), lw=0.8, color=f"C{k}", label=lab)
                    continue
                ax.plot(*thin(ts.t_s, y), lw=0.5, color=f"C{k}", alpha=0.3)
                t_mid = ts.t_s[(n_win - 1) // 2:(n_win - 1) // 2 + y.size - min(n_win, y.size) + 1]
                ax.plot(*thin(t_mid, safety.sliding_mean(y, n_win)), lw=1.0, color=f"C{k}", label=lab)
            ax.grid(True, alpha=0.3)
        # each panel scaled to its data (rows share y: the last model's call sets the scale of all
        # of them, so it is given every model's data), the limits drawn when near, named when not
        lim = safety.sum_y_limit_kn(q0)
        scale_to_data(ax_yq, [r for m in models for r in _yq_rows(series[m])],
                      [(safety.Y_Q_LIMIT, "EN 14363 limit |Y/Q| 0.8"), (-safety.Y_Q_LIMIT, None)])
        scale_to_data(ax_sy, [r for m in models for r in _sum_y_rows(series[m])],
                      [(lim, f"EN 14363 limit |$\\Sigma Y$| {lim:.1f} kN"), (-lim, None)])
        ax_yq.legend(loc="upper right", fontsize="x-small", ncol=3)
        ax_sy.legend(loc="upper right", fontsize="x-small", ncol=3)
    axes[0, 0].set_ylabel("Y/Q per wheel (-)")
    axes[1, 0].set_ylabel("track shift force $\\Sigma Y$ (kN)")
    how = "2 m sliding mean over raw (light)" if speed_kmh else "raw"
    fig.suptitle(f"Wheel-rail forces, {how}, Y > 0 toward the right rail: {title}")


def render(name: str, series: dict[str, TimeSeries], title: str, fmt: str = "png", *,
           creepage_limit: float = DEFAULT_CREEPAGE_LIMIT, start_s: float | None = None,
           speed_kmh: float | None = None) -> bytes:
    """Render one figure of a run.

    Parameters
    ----------
    name : str
        One of :data:`FIGURE_NAMES`.
    series : dict of str to TimeSeries
        Model name ("linear", "nonlinear") -> its time series; columns follow the dict order.
    title : str
        Scenario description put in the figure title (e.g. "100 km/h, harmonic 1 mm, 0.46 Hz").
    fmt : {"png", "svg"}
        Output format.
    creepage_limit : float
        Validity limit drawn on the "creepage" figure, dimensionless.
    start_s : float, optional
        Start of the window analysed by the "psd" figure, s (None: whole run).
    speed_kmh : float, optional
        Vehicle speed: the "forces" figure then draws the 2 m sliding mean (its window in samples).

    Returns
    -------
    bytes
        The encoded image.

    Raises
    ------
    ValueError
        For an unknown name or format, or an empty ``series``.
    """
    if name not in FIGURE_NAMES:
        raise ValueError(f"unknown figure {name!r}; allowed: {', '.join(FIGURE_NAMES)}")
    check_fmt(fmt)
    _check_series(series)
    fig = _new_figure(name, len(series))
    if name == "acceleration":
        _acceleration(fig, series, title)
    elif name == "creepage":
        _creepage(fig, series, title, creepage_limit)
    elif name == "track":
        _track(fig, series, title, speed_kmh)
    elif name == "forces":
        _forces(fig, series, title, speed_kmh)
    else:
        _psd(fig, series, title, start_s)
    return to_bytes(fig, fmt)


# DPI, FORMATS, MAX_POINTS_PER_LINE, DEFAULT_CREEPAGE_LIMIT and POINT_LABELS are figures_base's, named here
# too for the callers of this module
__all__ = ["FIGURE_NAMES", "FORMATS", "DPI", "SIZE_IN", "DEFAULT_CREEPAGE_LIMIT", "MAX_POINTS_PER_LINE",
           "POINT_LABELS", "render"]
