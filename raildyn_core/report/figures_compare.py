"""The two models on the same axes: the ``compare`` figure (conventions of :mod:`raildyn_core.report.figures_base`).

One row per quantity; on the left the linear (Kalker) and the non-linear (Polach) run drawn over each
other, on the right their difference linear - non-linear on the same time axis:

- carbody lateral acceleration at the centre, above the front and above the rear bogie, m/s^2;
- creepage sqrt(nu_x^2 + nu_y^2) of the critical contact, against the validity limit;
- Y/Q of the critical wheel and the track shift force sum Y of the critical wheelset, raw, against the
  EN 14363 limits (0.8 and 10 + 2 Q0 / 3 kN; the 2 m sliding means are in the ``forces`` figure);
- the lateral displacement |y_w - zeta| of the critical wheelset against half the clearance sigma / 2,
  where the flange takes over (eq. 10: the linear model knows no flange, the verdict needs none).

"Critical" is the contact, wheel or wheelset with the largest peak of that quantity in the non-linear
run over the evaluation window (the run the validity verdict judges); both models are drawn for the
same one. Every panel is scaled to its data; a limit far from the data is named at the axis edge with
the peak as a fraction of it (``figures_base.scale_to_data``), so a small harmonic case is not a flat line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from raildyn_core.post.timeseries import MODEL_LABELS, POINTS, TimeSeries
from raildyn_core.report.figures_base import POINT_LABELS, check_fmt, new_figure, scale_to_data, thin, to_bytes

#: The two models, in drawing order, and their colours (the same as every other figure: C0, C1).
MODELS = ("linear", "nonlinear")
COLORS = {"linear": "C0", "nonlinear": "C1"}
#: Figure size, inches: a 2.1 in row per quantity.
SIZE_IN = (13.0, 16.0)
QUANTITIES = ("acc_centre", "acc_front", "acc_rear", "creepage", "y_q", "sum_y", "y_rel")


@dataclass
class Panel:
    """One quantity: its series per model (same samples as ``t_s``), its labels and its limits."""

    key: str
    ylabel: str
    what: str  # which contact / wheel / wheelset, for the panel title
    data: dict[str, np.ndarray]
    limits: list[tuple[float, str | None]]


def _critical(rows_by_model: dict[str, np.ndarray], mask: np.ndarray) -> int:
    """Index of the row with the largest |peak| in the evaluation window of the judged run."""
    judged = rows_by_model.get("nonlinear", next(iter(rows_by_model.values())))
    return int(np.argmax(np.max(np.abs(judged[:, mask]), axis=1)))


def panels(series: dict[str, TimeSeries], *, creepage_limit: float, sigma_m: float | None = None,
           start_s: float | None = None) -> list[Panel]:
    """The quantities of the compare figure, computed from the two runs (no drawing): the figure draws
    exactly these arrays, and tests read them back from its lines. ``sigma_m`` is the track clearance
    (None: the paper vehicle's, Table 1), ``start_s`` the start of the evaluation window."""
    from raildyn_core.post import safety
    missing = [m for m in MODELS if m not in series]
    if missing:
        raise ValueError(f"the compare figure needs both models; missing: {', '.join(missing)}")
    t = series["linear"].t_s
    if series["nonlinear"].t_s.shape != t.shape or not np.allclose(series["nonlinear"].t_s, t):
        raise ValueError("the two models' time series are not sampled at the same times")
    mask = t >= (start_s or 0.0)
    if not mask.any():
        mask = np.ones_like(t, dtype=bool)
    out = [Panel(f"acc_{p}", "lateral acc. (m/s$^2$)", f"carbody lateral acceleration, {POINT_LABELS[p]}",
                 {m: series[m].acc[i] for m in MODELS}, []) for i, p in enumerate(POINTS)]
    creep = {m: series[m].creepage for m in MODELS}
    c = _critical(creep, mask)
    out.append(Panel("creepage", "creepage (-)", f"creepage, critical contact: {safety.wheel_label(c)} wheel",
                     {m: creep[m][c] for m in MODELS}, [(creepage_limit, f"validity limit {creepage_limit:g}")]))
    forces = {m: (series[m].wheel_y_n, series[m].wheel_q_n) for m in MODELS}
    if all(y is not None and q is not None for y, q in forces.values()):
        fy = {m: np.asarray(forces[m][0]) for m in MODELS}
        fq = {m: np.asarray(forces[m][1]) for m in MODELS}
        yq = {m: fy[m] / np.maximum(fq[m], 1.0) for m in MODELS}
        w = _critical(yq, mask)
        out.append(Panel("y_q", "Y/Q, raw (-)", f"Y/Q, critical wheel: {safety.wheel_label(w)}",
                         {m: yq[m][w] for m in MODELS},
                         [(safety.Y_Q_LIMIT, f"EN 14363 limit |Y/Q| {safety.Y_Q_LIMIT:g}"), (-safety.Y_Q_LIMIT, None)]))
        sy = {m: (fy[m][0::2] + fy[m][1::2]) / 1e3 for m in MODELS}
        ws = _critical(sy, mask)
        q0 = float(np.mean(fq["nonlinear"][0::2] + fq["nonlinear"][1::2])) / 2.0  # (11): a wheelset carries 2 Q0
        lim = safety.sum_y_limit_kn(q0)
        out.append(Panel("sum_y", "$\\Sigma Y$, raw (kN)", f"track shift force, critical wheelset {ws + 1}",
                         {m: sy[m][ws] for m in MODELS},
                         [(lim, f"EN 14363 limit |$\\Sigma Y$| {lim:.1f} kN"), (-lim, None)]))
    rel = {m: np.abs(series[m].y_rel_mm) for m in MODELS}
    r = _critical(rel, mask)
    half = (sigma_of(None) if sigma_m is None else sigma_m) / 2 * 1e3
    out.append(Panel("y_rel", "|$y_w - \\zeta$| (mm)",
                     f"lateral displacement on the track, critical wheelset {r + 1}", {m: rel[m][r] for m in MODELS},
                     [(half, f"flange contact at half the clearance $\\sigma$/2 = {half:g} mm")]))
    return out


def compare_figure(series: dict[str, TimeSeries], title: str, *, creepage_limit: float,
                   sigma_m: float | None = None, start_s: float | None = None) -> Figure:
    """The figure object (for tests and callers that add to it); :func:`render_compare` encodes it.

    Each overlay line has the gid ``"<model>:<quantity>"`` and each difference line ``"diff:<quantity>"``
    (quantities in :data:`QUANTITIES`).
    """
    rows = panels(series, creepage_limit=creepage_limit, sigma_m=sigma_m, start_s=start_s)
    t = series["linear"].t_s
    fig = new_figure(SIZE_IN)
    axes = fig.subplots(len(rows), 2, sharex=True, squeeze=False, gridspec_kw={"width_ratios": [3, 1.3]})
    for i, panel in enumerate(rows):
        ax, ax_d = axes[i]
        for m in MODELS:
            (line,) = ax.plot(*thin(t, panel.data[m]), lw=0.9, color=COLORS[m], label=MODEL_LABELS[m],
                              alpha=0.9 if m == "linear" else 0.8, ls="-" if m == "nonlinear" else "--")
            line.set_gid(f"{m}:{panel.key}")
        n_models = len(ax.lines)
        scale_to_data(ax, list(panel.data.values()), panel.limits)
        named = [ln for ln in ax.lines[n_models:] if not str(ln.get_label()).startswith("_")]
        if named:  # a limit drawn: its own legend (the models' is the figure's)
            ax.legend(handles=named, loc="upper right", fontsize="x-small")
        diff = panel.data["linear"] - panel.data["nonlinear"]
        (line,) = ax_d.plot(*thin(t, diff), lw=0.8, color="C2")
        line.set_gid(f"diff:{panel.key}")
        scale_to_data(ax_d, [diff], [(0.0, None)], color="grey")
        if start_s:
            for a in (ax, ax_d):  # what lies before the window does not count in the maxima and RMS
                a.axvspan(float(t[0]), start_s, color="grey", alpha=0.08, lw=0)
        ax.set_ylabel(panel.ylabel)
        ax.set_title(f"{panel.what}", fontsize="small", loc="left")
        ax_d.set_title("linear - non-linear", fontsize="small", loc="left")
        for a in (ax, ax_d):
            a.grid(True, alpha=0.3)
    for a in axes[-1]:
        a.set_xlabel("time (s)")
    # one legend of the two models for every row, below them: none covers a curve
    fig.legend(handles=axes[0, 0].lines[:len(MODELS)], loc="outside lower center", ncol=len(MODELS))
    shade = ", evaluation window unshaded" if start_s else ""
    fig.suptitle(f"Linear (Kalker) against non-linear (Polach) model{shade}: {title}")
    return fig


def render_compare(series: dict[str, TimeSeries], title: str, fmt: str = "png", *, creepage_limit: float,
                   sigma_m: float | None = None, start_s: float | None = None) -> bytes:
    """The compare figure as PNG or SVG bytes; ValueError for a bad format or a missing model."""
    check_fmt(fmt)
    return to_bytes(compare_figure(series, title, creepage_limit=creepage_limit, sigma_m=sigma_m,
                                   start_s=start_s), fmt)


def sigma_of(vehicle: dict[str, float] | None) -> float:
    """The track clearance sigma of a scenario's vehicle (its overrides over the paper's), m."""
    from raildyn_core.vehicle import DEFAULT_VEHICLE

    return float(DEFAULT_VEHICLE.with_overrides(vehicle or {}).sigma)


__all__ = ["MODELS", "QUANTITIES", "SIZE_IN", "Panel", "compare_figure", "panels", "render_compare", "sigma_of"]
