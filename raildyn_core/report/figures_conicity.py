"""Figure of an EN 15302 conicity analysis, as PNG or SVG bytes (the conventions of :mod:`figures_base`).

Four panels: Delta r against the wheelset displacement; the equivalent conicity against amplitude
(Annex B, with the harmonic linearisation as a cross-check); the left wheel and the left rail profiles,
each in its own frame, with the contact points of the table drawn on them, coloured by the displacement.
"""

from __future__ import annotations

import numpy as np

from raildyn_core.report.figures_base import check_fmt, new_figure, to_bytes

#: figure size, inches (PNG size = size x figures_base.DPI)
CONICITY_SIZE_IN = (11.0, 8.0)
#: contact points drawn per profile (every k-th row of the table)
MAX_MARKERS = 60


def _arr(values: list) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def render_conicity(doc: dict, wheel: tuple[np.ndarray, np.ndarray], rail: tuple[np.ndarray, np.ndarray],
                    fmt: str = "png", *, title: str = "S1002 / 60E1") -> bytes:
    """The figure of a :func:`raildyn_core.analysis.conicity.conicity` answer; ``wheel`` and ``rail`` are
    the (y, z) tables of the left profiles (mm)."""
    check_fmt(fmt)
    fig = new_figure(CONICITY_SIZE_IN)
    ax = fig.subplots(2, 2)
    y = _arr(doc["delta_r_mm"]["y_mm"])
    dr = _arr(doc["delta_r_mm"]["value"])
    a = ax[0, 0]
    a.plot(y, dr, color="C0")
    a.axhline(0, color="0.6", lw=0.6)
    a.axvline(0, color="0.6", lw=0.6)
    for side in ("left", "right"):
        yf = doc.get("flange_contact_y_mm", {}).get(side)
        if isinstance(yf, int | float):
            a.axvline(yf, color="C3", ls="--", lw=0.8, label="flange contact" if side == "left" else None)
    a.set_xlabel("wheelset lateral displacement y, mm (+ left)")
    a.set_ylabel("Delta r = r_left - r_right, mm")
    a.set_title("rolling radius difference (rigid, no roll)")
    if a.get_legend_handles_labels()[0]:
        a.legend(loc="upper left")
    a = ax[0, 1]
    amp = np.asarray(doc["amplitude_mm"], dtype=float)
    a.plot(amp, _arr(doc["equivalent_conicity"]), "o-", color="C0", label="EN 15302 Annex B")
    a.plot(amp, _arr(doc["harmonic_conicity"]), "s--", color="C1", ms=3, label="harmonic linearisation")
    a.set_xlabel("amplitude (half peak-to-peak), mm")
    a.set_ylabel("equivalent conicity tan(gamma_e)")
    a.set_title(f"equivalent conicity, {title}")
    a.set_ylim(bottom=0)
    a.legend()
    left = doc["contact"]["left"]
    ty = _arr(doc["contact"]["y_mm"])
    step = max(1, len(ty) // MAX_MARKERS)
    sl = slice(None, None, step)
    for a, (py, pz), key, what in ((ax[1, 0], wheel, "wheel_y_mm", "left wheel (its frame)"),
                                    (ax[1, 1], rail, "rail_y_mm", "left rail, upright (its frame)")):
        a.plot(py, pz, color="0.2", lw=1.0)
        cy = _arr(left[key])[sl]
        cz = np.interp(cy, py, pz)
        sc = a.scatter(cy, cz, c=ty[sl], cmap="coolwarm", s=14, zorder=3)
        a.set_xlabel("y, mm (+ away from the track centre)")
        a.set_ylabel("z, mm (up)")
        a.set_title(f"contact points on the {what}")
        a.set_aspect("equal", adjustable="datalim")
        fig.colorbar(sc, ax=a, label="wheelset displacement y, mm")
    return to_bytes(fig, fmt)


__all__ = ["CONICITY_SIZE_IN", "render_conicity"]
