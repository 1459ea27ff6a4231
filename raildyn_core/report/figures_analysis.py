"""Figures of the applicability domain and the sensitivities, as PNG or SVG bytes (the conventions of
:mod:`raildyn_core.report.figures_base`).

``render_domain_sweep``
    Maximum creepage against irregularity amplitude, one curve per label, with the validity limit (the
    paper's Figs. 4-5).
``render_domain_map``
    The applicability domain of the linear model, speed by amplitude: the largest valid amplitude of each
    harmonic frequency or wavelength (or of the isolated defect) against speed, the valid region below
    it shaded, speeds above the linear critical speed shaded red; random-track rows as markers at their
    amplitude, valid or not; the UIC 518 QN1 and QN2
    alignment limits per speed band drawn as steps (what a real track of that quality may hold).
``render_tornado``
    Ranked elasticities of the linear critical speed and of the ride comfort to the vehicle parameters
    (``analysis.sensitivity``), one horizontal bar chart each; each bar labelled with what the parameter
    is, its symbol and its unit, the physical constants (g, and E and nu of steel) in grey below the
    ranked design parameters.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from raildyn_core.report.figures_base import DEFAULT_CREEPAGE_LIMIT, check_fmt, new_figure, to_bytes
from raildyn_core.track.spectrum import UIC518_ALIGNMENT_LIMITS_MM

#: figure sizes, inches (PNG size = size x figures_base.DPI)
DOMAIN_SWEEP_SIZE_IN = (8.0, 5.0)
DOMAIN_MAP_SIZE_IN = (8.0, 5.5)
TORNADO_SIZE_IN = (14.0, 6.5)
#: bars shown per panel of the tornado figure
TORNADO_TOP = 15


def render_domain_sweep(rows: list[dict], fmt: str = "png", *, title: str = "domain sweep",
                        creepage_limit: float = DEFAULT_CREEPAGE_LIMIT) -> bytes:
    """Maximum creepage versus irregularity amplitude (the paper's Figs. 4-5), with the validity limit.

    Parameters
    ----------
    rows : list of dict
        Each ``{"amplitude_mm": float, "max_creepage": float, "label": str}``; rows sharing a label form
        one curve (a wheelset, a case, a speed), sorted by amplitude.
    fmt : {"png", "svg"}
        Output format.
    title : str
        Figure title (name the sweep: speed, track type, model).
    creepage_limit : float
        Validity limit drawn, dimensionless.

    Returns
    -------
    bytes
        The encoded image.
    """
    check_fmt(fmt)
    if not rows:
        raise ValueError("no rows to plot")
    curves: dict[str, list[tuple[float, float]]] = {}
    for r in rows:
        curves.setdefault(str(r.get("label", "")), []).append((float(r["amplitude_mm"]), float(r["max_creepage"])))
    fig = new_figure(DOMAIN_SWEEP_SIZE_IN)
    ax = fig.subplots()
    for label, pts in curves.items():
        pts.sort()
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", ms=4, lw=1.2, label=label or None)
    ax.axhline(creepage_limit, color="red", ls="--", lw=1.2, label=f"validity limit {creepage_limit:g}")
    ax.set_xlabel("irregularity amplitude $\\zeta_0$ (mm)")
    ax.set_ylabel("maximum creepage (-)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title(f"Maximum creepage versus amplitude: {title}")
    return to_bytes(fig, fmt)


def _rows_figure(data: dict, fmt: str, size_in: tuple[float, float], what: str) -> tuple[list[dict], Figure]:
    """The rows of an analysis result and a figure of that size for them; ValueError for a bad format
    or no rows."""
    check_fmt(fmt)
    rows = data.get("rows") or []
    if not rows:
        raise ValueError(f"no {what} to plot")
    return rows, new_figure(size_in)


def _uic518_steps(v_max: float, quality: str) -> tuple[list[float], list[float]]:
    """Step line of the UIC 518 limit from 0 to v_max km/h (the last band continues beyond 300 km/h)."""
    xs, ys, lo = [], [], 0.0
    for upper in sorted(UIC518_ALIGNMENT_LIMITS_MM):
        if lo >= v_max:
            break
        hi = min(upper, v_max)
        val = UIC518_ALIGNMENT_LIMITS_MM[upper][quality]
        xs += [lo, hi]
        ys += [val, val]
        lo = upper
    if lo < v_max:
        val = UIC518_ALIGNMENT_LIMITS_MM[max(UIC518_ALIGNMENT_LIMITS_MM)][quality]
        xs += [lo, v_max]
        ys += [val, val]
    return xs, ys


def render_domain_map(result: dict, fmt: str = "png", *, title: str = "applicability domain") -> bytes:
    """Speed by amplitude map of a finished domain analysis (``analysis.domain`` output).

    Parameters
    ----------
    result : dict
        ``{"rows": [...], "request": {...}}`` as ``analysis.domain`` returns it.
    fmt : {"png", "svg"}
    title : str
        Figure title.

    Returns
    -------
    bytes
        The encoded image.
    """
    rows, fig = _rows_figure(result, fmt, DOMAIN_MAP_SIZE_IN, "rows")
    ax = fig.subplots()
    speeds = [float(r["speed_kmh"]) for r in rows]
    v_max = max(speeds) * 1.05 + 5.0
    curves: dict[str, list[tuple[float, float, str]]] = {}
    for r in rows:
        if r.get("max_valid_amplitude_mm") is None:
            continue
        if r.get("length_m") is not None:
            label = f"isolated defect, L = {r['length_m']:g} m"
        elif result.get("request", {}).get("track", {}).get("wavelengths_m"):
            label = f"harmonic, Lambda = {r['wavelength_m']:.3g} m"
        else:
            label = f"harmonic, f = {r['frequency_hz']:.3g} Hz"
        curves.setdefault(label, []).append((float(r["speed_kmh"]), float(r["max_valid_amplitude_mm"]),
                                             str(r.get("limited_by"))))
    top = 1.0
    for k, (label, pts) in enumerate(curves.items()):
        pts.sort()
        x = np.array([p[0] for p in pts])
        y = np.array([p[1] for p in pts])
        top = max(top, float(y.max()))
        color = f"C{k % 10}"
        ax.plot(x, y, marker="o", ms=4, lw=1.4, color=color, label=f"largest valid amplitude: {label}")
        ax.fill_between(x, 0, y, color=color, alpha=0.12)
        for xi, yi, why in pts:
            if why == "flange":  # creepage-bounded points stay plain: flange-bounded ones are marked
                ax.plot(xi, yi, marker="s", ms=7, mfc="none", color=color)
    rnd = [r for r in rows if r.get("quality") is not None and r.get("amplitude_limit_mm") is not None]
    for ok, marker, color, text in ((True, "o", "tab:green", "random track: linear model valid"),
                                    (False, "x", "tab:red", "random track: not valid")):
        rnd_pts = [(float(r["speed_kmh"]), float(r["amplitude_limit_mm"])) for r in rnd
                   if bool(r.get("linear_model_valid")) is ok]
        if rnd_pts:
            ax.plot(*zip(*rnd_pts, strict=True), ls="none", marker=marker, ms=8, color=color, label=text)
            top = max(top, max(p[1] for p in rnd_pts))
    for q, ls in (("QN1", "--"), ("QN2", ":")):
        xs, ys = _uic518_steps(v_max, q)
        ax.plot(xs, ys, color="black", ls=ls, lw=1.3, label=f"UIC 518 alignment limit {q}")
        top = max(top, max(ys))
    if any(p[2] == "flange" for pts in curves.values() for p in pts):
        ax.plot([], [], marker="s", ms=7, mfc="none", ls="none", color="gray", label="bounded by the flange")
    unstable = [float(r["speed_kmh"]) for r in rows if r.get("limited_by") == "instability"]
    if unstable:  # no amplitude is valid there: shade from the first such speed on
        ax.axvspan(min(unstable), v_max, color="tab:red", alpha=0.12, lw=0,
                   label="linear model unstable (above its critical speed)")
    ax.set_xlim(0, v_max)
    ax.set_ylim(0, top * 1.15)
    ax.set_xlabel("speed (km/h)")
    ax.set_ylabel("irregularity amplitude (mm)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="best")
    ax.set_title(f"Linear model valid below the curves: {title}")
    return to_bytes(fig, fmt)


#: What each vehicle parameter is (paper Tables 1-2, symbols as in raildyn_core.vehicle), for the tornado
#: labels: a reader of the figure should not need the paper's symbol list (heights as docs/physics.md reads
#: them: h_c below the carbody CG, h_b2 above and h_b1 below the bogie's).
PARAMETER_DESCRIPTIONS = {
    "m_c": "carbody mass", "m_b": "bogie frame mass", "m_w": "wheelset mass",
    "J_xc": "carbody roll inertia", "J_zc": "carbody yaw inertia", "J_xb": "bogie roll inertia",
    "J_zb": "bogie yaw inertia", "J_xw": "wheelset roll inertia", "J_zw": "wheelset yaw inertia",
    "J_yw": "wheelset spin inertia", "a_c": "half bogie distance", "a_b": "half wheelbase",
    "b_c": "half lateral base, secondary", "b_b": "half lateral base, primary",
    "h_c": "secondary plane below carbody CG", "h_b1": "axle below bogie CG",
    "h_b2": "secondary plane above bogie CG",
    "c_xc": "secondary longit. damping", "c_yc": "secondary lateral damping", "c_zc": "secondary vertical damping",
    "k_xc": "secondary longit. stiffness", "k_yc": "secondary lateral stiffness",
    "k_zc": "secondary vertical stiffness", "k_phic": "anti-roll stiffness",
    "c_xb": "primary longit. damping", "c_yb": "primary lateral damping", "c_zb": "primary vertical damping",
    "k_xb": "primary longit. stiffness", "k_yb": "primary lateral stiffness", "k_zb": "primary vertical stiffness",
    "k_yr": "lateral rail stiffness", "sigma": "track clearance", "mu": "friction coefficient",
    "rho_w": "wheel profile radius", "rho_r": "rail profile radius", "gamma_w": "contact angle",
    "e_w": "half contact-point distance", "r_w": "rolling radius", "gamma_e": "equivalent conicity",
    "E": "Young's modulus of steel", "nu": "Poisson's ratio of steel", "g": "gravity acceleration",
    "Q_w": "static wheel load", "h_ref": "reference points below carbody CG",
}
#: Not design parameters of the vehicle: constants of nature and of the material, shown apart (grey,
#: below a line) so they are not read as something a designer could change.
PHYSICAL_CONSTANTS = frozenset({"g", "nu", "E"})


def parameter_label(row: dict) -> str:
    """``primary lateral stiffness k_yb (N/m)``: what it is, its symbol, its unit."""
    name = str(row["parameter"])
    unit = row.get("unit") or ""
    desc = PARAMETER_DESCRIPTIONS.get(name)
    text = f"{desc} {name}" if desc else name
    return f"{text} ({unit})" if unit and unit != "-" else text


def _tornado_panel(ax, rows: list[dict], key: str, xlabel: str, top: int) -> None:
    sel = [r for r in rows if r.get(key) is not None]
    design = sorted((r for r in sel if r["parameter"] not in PHYSICAL_CONSTANTS), key=lambda r: -abs(r[key]))
    consts = sorted((r for r in sel if r["parameter"] in PHYSICAL_CONSTANTS), key=lambda r: -abs(r[key]))
    # largest at the top; the constants under a line at the bottom
    shown = consts[::-1] + design[:top][::-1]
    vals = np.array([r[key] for r in shown], dtype=float)
    ypos = np.arange(len(shown)) + np.array([0.0] * len(consts) + [1.0] * (len(shown) - len(consts)))
    colors = ["lightgrey" if r["parameter"] in PHYSICAL_CONSTANTS else ("tab:blue" if v >= 0 else "tab:orange")
              for r, v in zip(shown, vals, strict=True)]
    ax.barh(ypos, vals, color=colors, edgecolor=["grey" if c == "lightgrey" else c for c in colors],
            hatch=None)
    ax.set_yticks(ypos, [parameter_label(r) for r in shown], fontsize="small")
    if consts:
        ax.axhline(len(consts), color="grey", lw=0.8, ls=":")
        ax.annotate("physical constants (not design parameters)", (0.99, (len(consts) - 0.5) / (ypos.max() + 1.0)),
                    xycoords=("axes fraction", "axes fraction"), ha="right", va="center", fontsize="x-small",
                    color="dimgrey")
        for lab in ax.get_yticklabels()[:len(consts)]:
            lab.set_color("dimgrey")
    ax.axvline(0.0, color="black", lw=0.8)
    ax.set_xlabel(xlabel)
    ax.grid(True, axis="x", alpha=0.3)


def render_tornado(sens: dict, fmt: str = "png", *, title: str = "paper vehicle", top: int = TORNADO_TOP) -> bytes:
    """Tornado chart of ``analysis.sensitivity`` output: the ``top`` largest elasticities of each quantity.

    Parameters
    ----------
    sens : dict
        ``{"critical_speed_kmh", "speed_kmh", "comfort", "rows": [...]}``.
    fmt : {"png", "svg"}
    title : str
        Figure title (name the vehicle).
    top : int
        Bars per panel.

    Returns
    -------
    bytes
        The encoded image.
    """
    rows, fig = _rows_figure(sens, fmt, TORNADO_SIZE_IN, "sensitivity rows")
    ax_v, ax_c = fig.subplots(1, 2)
    v_cr = sens.get("critical_speed_kmh")
    _tornado_panel(ax_v, rows, "critical_speed_elasticity", "elasticity d ln V_cr / d ln p (-)", top)
    ax_v.set_title(f"linear critical speed {v_cr:.1f} km/h" if v_cr is not None else "no critical speed")
    comfort = sens.get("comfort")
    _tornado_panel(ax_c, rows, "comfort_elasticity", "elasticity d ln a_Wd / d ln p (-)", top)
    ax_c.set_title(f"ride comfort on QN1 at {sens['speed_kmh']:g} km/h\n"
                   f"a_Wd r.m.s. {comfort['a_wd_rms_ms2']:.3g} m/s$^2$ ({comfort['point']})"
                   if comfort else "ride comfort: not available (speed at or above V_cr)")
    fig.suptitle(f"Sensitivities: {title}")
    return to_bytes(fig, fmt)


__all__ = ["render_domain_map", "render_domain_sweep", "render_tornado", "parameter_label", "DOMAIN_MAP_SIZE_IN",
           "DOMAIN_SWEEP_SIZE_IN", "PARAMETER_DESCRIPTIONS", "PHYSICAL_CONSTANTS", "TORNADO_SIZE_IN"]
