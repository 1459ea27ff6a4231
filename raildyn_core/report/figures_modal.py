"""Figures of the linear model's modes, as PNG or SVG bytes (the conventions of
:mod:`raildyn_core.report.figures_base`).

``render_root_locus``
    Natural frequency and damping ratio of every mode against speed (``analysis.root_locus``).
``render_spectral_psd``
    The exact stationary acceleration PSD on a random track (``analysis.stochastic``), the modes marked.
"""

from __future__ import annotations

import numpy as np

from raildyn_core.post.timeseries import POINTS
from raildyn_core.report.figures_base import POINT_LABELS, check_fmt, new_figure, to_bytes

#: figure sizes, inches (PNG size = size x figures_base.DPI)
ROOT_LOCUS_SIZE_IN = (11.0, 4.5)
SPECTRAL_PSD_SIZE_IN = (8.0, 4.5)

#: 20 distinct colours, then line styles and markers: a root locus has 14 or more branches, and the
#: 10-colour cycle gave two branches the same colour.
_MODE_LINESTYLES = ("-", "--", "-.", ":")
_MODE_MARKERS = (".", "x", "+", "1")


def _mode_style(k: int) -> dict:
    from matplotlib import colormaps

    return {"color": colormaps["tab20"](k % 20), "ls": _MODE_LINESTYLES[(k // 5) % 4],
            "marker": _MODE_MARKERS[(k // 20) % 4], "ms": 4, "lw": 1.3}


def _unique_labels(modes: list[dict]) -> list[str]:
    """Each branch's label, numbered where several branches carry the same one (the twin branches of a
    mode, or two wheelset motions labelled alike), so no legend entry is repeated."""
    labels = [str(m.get("label") or f"mode {k + 1}") for k, m in enumerate(modes)]
    counts = {lab: labels.count(lab) for lab in labels}
    seen: dict[str, int] = {}
    out = []
    for lab in labels:
        if counts[lab] > 1:
            seen[lab] = seen.get(lab, 0) + 1
            lab = f"{lab} ({seen[lab]} of {counts[lab]})"
        out.append(lab)
    return out


def render_root_locus(locus: dict, fmt: str = "png", *, title: str = "modal analysis") -> bytes:
    """Natural frequency and damping ratio of the modes versus speed (two panels).

    Parameters
    ----------
    locus : dict
        ``{"speeds_kmh": [...], "modes": [{"label": str, "frequency_hz": [...], "damping_ratio": [...]}]}``,
        one value per speed for each mode (None or NaN where a mode is absent).
    fmt : {"png", "svg"}
        Output format.
    title : str
        Figure title (name the vehicle and model).

    Returns
    -------
    bytes
        The encoded image.
    """
    check_fmt(fmt)
    speeds = np.asarray(locus.get("speeds_kmh", []), dtype=float)
    modes = locus.get("modes", [])
    if speeds.size == 0 or not modes:
        raise ValueError("root locus needs speeds_kmh and at least one mode")
    fig = new_figure(ROOT_LOCUS_SIZE_IN)
    ax_f, ax_d = fig.subplots(1, 2, sharex=True)
    for k, (mode, label) in enumerate(zip(modes, _unique_labels(modes), strict=True)):
        freq = np.array([np.nan if v is None else v for v in mode["frequency_hz"]], dtype=float)
        damp = np.array([np.nan if v is None else v for v in mode["damping_ratio"]], dtype=float)
        if freq.shape != speeds.shape or damp.shape != speeds.shape:
            raise ValueError(f"mode {mode.get('label', k)!r}: one frequency and damping value per speed needed")
        style = _mode_style(k)
        ax_f.plot(speeds, freq, label=label, **style)
        ax_d.plot(speeds, damp, **style)
    # zero damping is the stability limit: a mode crossing it marks the critical speed
    ax_d.axhline(0.0, color="red", ls="--", lw=1.0, label="stability limit (zero damping)")
    ax_f.set_ylabel("natural frequency (Hz)")
    ax_d.set_ylabel("damping ratio (-)")
    for ax in (ax_f, ax_d):
        ax.set_xlabel("speed (km/h)")
        ax.grid(True, alpha=0.3)
    # one legend for both panels, outside them on the right: it never covers a curve
    handles = ax_f.get_legend_handles_labels()[0] + ax_d.get_legend_handles_labels()[0][-1:]
    fig.legend(handles=handles, loc="outside right center", fontsize="x-small", title="mode")
    fig.suptitle(f"Root locus: {title}")
    return to_bytes(fig, fmt)


def render_spectral_psd(spectral: dict, fmt: str = "png", *, title: str = "spectral response",
                        welch: dict | None = None) -> bytes:
    """Exact stationary acceleration PSD of the linear model (``analysis.stochastic``), modes marked.

    Parameters
    ----------
    spectral : dict
        Output of :func:`raildyn_core.analysis.stochastic.stochastic` (its ``psd`` and ``modes``).
    fmt : {"png", "svg"}
    title : str
    welch : dict, optional
        A run's Welch PSD (``ModelResult.psd``) to draw beside it, dashed, for the front point.

    Returns
    -------
    bytes
    """
    check_fmt(fmt)
    psd = spectral["psd"]
    f = np.asarray(psd["frequency_hz"], dtype=float)
    fig = new_figure(SPECTRAL_PSD_SIZE_IN)
    ax = fig.subplots()
    for point in POINTS:
        ax.loglog(f, psd["psd"][point], lw=1.2, label=f"{POINT_LABELS[point]} (exact)")
    if welch:
        fw, pw = np.asarray(welch["frequency_hz"]), np.asarray(welch["psd"]["front"])
        keep = (fw >= f[0]) & (fw <= f[-1]) & (pw > 0)
        ax.loglog(fw[keep], pw[keep], "k--", lw=0.8, label="above front bogie (one run, Welch)")
    for k, m in enumerate(spectral.get("modes", [])):
        ax.axvline(m["frequency_hz"], color="grey", ls=":", lw=1.0)
        ax.annotate(f"{m['label']}\n{m['frequency_hz']:.2f} Hz", (m["frequency_hz"], 1.0),
                    xycoords=("data", "axes fraction"), xytext=(2, -4 - 22 * k), textcoords="offset points",
                    fontsize="x-small", va="top", color="dimgrey", bbox={"fc": "white", "alpha": 0.7, "lw": 0})
    p_max = max(max(psd["psd"][p]) for p in POINTS)
    if p_max > 0:
        ax.set_ylim(p_max * 1e-6, p_max * 3.0)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("PSD of lateral acc. ((m/s$^2$)$^2$/Hz)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower left", fontsize="small")
    ax.set_title(f"Stationary response, linear model: {title}")
    return to_bytes(fig, fmt)




__all__ = ["ROOT_LOCUS_SIZE_IN", "SPECTRAL_PSD_SIZE_IN", "render_root_locus", "render_spectral_psd"]
