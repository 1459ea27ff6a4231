"""Reports written without a server: the paper's study (``raildyn reproduce --report``) and any list of
scenarios (``raildyn report``), built on ``report.write_report`` and ``figures``."""

from __future__ import annotations

from pathlib import Path

from raildyn_core.report import figures, figures_analysis, figures_modal
from raildyn_core.report.batch import write_report
from raildyn_core.report.paper_tables import POINTS, TABLE_ROWS
from raildyn_core.report.reproduce import table_scenario
from raildyn_core.schema.scenario import HarmonicTrack, Scenario
from raildyn_core.simulation.simulate import Simulation, simulate

#: Figures of the paper reproduced in the study report: (figure label, speed, wavelength, amplitude).
PAPER_FIGURES = (
    ("Fig. 6", 200, 120.77, 0.5),
    ("Fig. 7", 200, 71.22, 0.5),
    ("Fig. 8", 200, 45.91, 0.5),
)


def _row(s: Scenario, with_figures: bool, sim: Simulation | None = None, compare: bool = False) -> dict:
    sim = sim or simulate(s)
    row = {"scenario": s.model_dump(mode="json"), "result": sim.result.model_dump(mode="json"),
           "label": s.title()}
    if with_figures:
        figs = {name: figures.render(name, sim.timeseries, s.title(), "png", creepage_limit=s.creepage_limit)
                for name in ("acceleration", "creepage")}
        if compare and all(m in sim.timeseries for m in ("linear", "nonlinear")):
            from raildyn_core.report.figures_compare import render_compare, sigma_of

            figs["compare"] = render_compare(sim.timeseries, s.title(), "png", creepage_limit=s.creepage_limit,
                                             sigma_m=sigma_of(s.vehicle), start_s=sim.result.evaluation_window_s[0])
        row["figures"] = figs
    return row


def write_scenarios_report(directory: Path, scenarios: list[dict], title: str) -> Path:
    # each scenario's figures and, when both models ran, the two on the same axes (figures_compare)
    rows = [_row(Scenario.model_validate(sc), with_figures=True, compare=True) for sc in scenarios]
    from raildyn_core.report.figures_sweep import is_sweep, points, render_sweep

    study = {"sweep": render_sweep(rows, "png", title)} if is_sweep(points(rows)) else None
    return write_report(directory, rows, title, figures=study)


#: Extra cases of the paper's sections 5 b) and c), shown with their figures (Figs. 11-12, 15-16).
PAPER_CASES = (
    ("Fig. 11", {"speed_kmh": 100, "track": {"type": "isolated", "amplitude_mm": 6.0, "length_m": 10.0}}),
    ("Fig. 12", {"speed_kmh": 200, "track": {"type": "isolated", "amplitude_mm": 6.0, "length_m": 10.0}}),
    ("Fig. 15", {"speed_kmh": 100, "track": {"type": "random", "quality": "QN1", "seed": 1}, "duration_s": 60}),
    ("Fig. 16", {"speed_kmh": 200, "track": {"type": "random", "quality": "QN1", "seed": 1}, "duration_s": 60}),
)
#: Amplitudes of the creepage sweeps of Figs. 4-5 (the paper uses 0.1 ... 2 mm), mm.
SWEEP_AMPLITUDES_MM = (0.1, 0.5, 1.0, 1.5, 2.0)


def creepage_sweep_figure(speed_kmh: float) -> bytes:
    """Figs. 4-5: maximum creepage of each wheelset (non-linear model) versus harmonic amplitude."""
    rows = []
    for f in (0.46, 0.78, 1.21):
        for amp in SWEEP_AMPLITUDES_MM:
            sc = Scenario(speed_kmh=speed_kmh, models=["nonlinear"],
                          track=HarmonicTrack(type="harmonic", amplitude_mm=amp, frequency_hz=f))
            per_ws = simulate(sc).result.models["nonlinear"].creepage.per_wheelset_max
            rows += [{"amplitude_mm": amp, "max_creepage": c, "label": f"{f} Hz, wheelset {j + 1}"}
                     for j, c in enumerate(per_ws)]
    return figures_analysis.render_domain_sweep(rows, "png",
                                                title=f"Figs. 4-5: wheelset creepage at {speed_kmh:g} km/h")


def write_paper_report(directory: Path, rep: dict, sims: dict | None = None) -> Path:
    """Tables 3 and 4 (ours with the paper's values beside them), Figs. 4-8, 11-12, 15-16 and the
    root locus of the linear model; ``sims`` are the table rows' runs kept by ``reproduce``."""
    sims = sims or {}
    from raildyn_core.analysis import root_locus

    rows = []
    figure_rows = {(v, lam, amp) for _, v, lam, amp in PAPER_FIGURES}
    for v, _f, lam, amp, lin, non in TABLE_ROWS:
        row = _row(table_scenario(v, lam, amp), with_figures=(v, lam, amp) in figure_rows,
                   sim=sims.get((v, lam, amp)))
        row["reference"] = {"label": "paper", "models": {
            "linear": {p: {"max": x} for p, x in zip(POINTS, lin, strict=True)},
            "nonlinear": {p: {"max": x} for p, x in zip(POINTS, non, strict=True)}}}
        row["label"] = f"Table {3 if v == 100 else 4}: " + row["label"]
        rows.append(row)
    for label, sc in PAPER_CASES:
        row = _row(Scenario.model_validate(sc), with_figures=True)
        row["label"] = f"{label}: " + row["label"]
        rows.append(row)
    study = {f"creepage_sweep_{v}kmh": creepage_sweep_figure(v) for v in (100, 200)}
    study["root_locus"] = figures_modal.render_root_locus(root_locus(None, list(range(20, 301, 10))), "png",
                                                    title="linear model: frequency and damping versus speed")
    title = (f"raildyn: the paper's study ({rep['within_tolerance']} of {rep['cells']} cells of Tables 3 and 4 "
             f"within {rep['tolerance_pct']:.0f} % at the printed wavelengths, "
             f"{rep['at_v_over_f']['within_tolerance']} of {rep['at_v_over_f']['cells']} at V / f)")
    return write_report(directory, rows, title, figures=study)
