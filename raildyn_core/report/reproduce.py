"""Reproduce the paper's Tables 3 and 4: our maxima beside the printed ones.

Rows run at the printed wavelength (docs/readings.md#tables-3-and-4-wavelengths). Where the printed
wavelength and V / f differ by more than ``WAVELENGTH_MISMATCH`` (only 100 km/h, 0.46 Hz: 60.98 m
printed, 60.39 m from V / f), the row is also run at V / f and reported beside it, because near the
0.458 Hz mode (5 % damping) a 1 % shift of the excitation frequency turns the carbody yaw phase by
about 10 degrees, which moves the acceleration above the front bogie (the difference of sway and
yaw) by about 20 %.
"""

from __future__ import annotations

from raildyn_core.report.paper_tables import LAST_DIGIT, MISPRINTS, POINTS, TABLE_ROWS
from raildyn_core.schema.scenario import Compare, HarmonicTrack, Result, Scenario
from raildyn_core.simulation.simulate import simulate

TOLERANCE = 0.10  # acceptance: within 10 % of the printed value (issue 2)
WAVELENGTH_MISMATCH = 0.005  # relative difference of printed wavelength and V / f that triggers a V / f run


def _compare(res: Result) -> Compare:
    if res.compare is None:  # both models run by default: a missing comparison is a defect, not data
        raise RuntimeError("the paper's table needs both models' results")
    return res.compare


def table_scenario(speed_kmh: float, wavelength_m: float, amplitude_mm: float) -> Scenario:
    return Scenario(speed_kmh=speed_kmh,
                    track=HarmonicTrack(type="harmonic", amplitude_mm=amplitude_mm, wavelength_m=wavelength_m))


def wavelength_from_frequency(speed_kmh: float, frequency_hz: float) -> float:
    return speed_kmh / 3.6 / frequency_hz


def cell_ok(ours: float, paper: float) -> bool:
    # the table prints four decimals: half a unit of the last digit is the printed value's own error
    tol = TOLERANCE * paper + 0.5 * LAST_DIGIT
    return abs(ours - paper) <= tol


def compare_cells(res: Result, key: tuple, lin: tuple, non: tuple) -> list[dict]:
    """One dict per printed cell: paper, ours, relative difference, misprint, verdict."""
    v, f, amp = key
    cells = []
    for model, printed in (("linear", lin), ("nonlinear", non)):
        for p, paper in zip(POINTS, printed, strict=True):
            ours = res.models[model].acceleration[p].max
            cells.append({"model": model, "point": p, "paper": paper, "ours": round(ours, 6),
                          "rel_diff_pct": round((ours - paper) / paper * 100, 2),
                          "misprint": (v, f, amp, p) in MISPRINTS, "within_tolerance": cell_ok(ours, paper)})
    return cells


def _tally(rows: list[dict], cells_key: str) -> tuple[int, int, list[dict]]:
    n = ok = 0
    outside = []
    for row in rows:
        for c in row.get(cells_key) or row["cells"]:
            if c["misprint"]:
                continue
            n += 1
            ok += c["within_tolerance"]
            if not c["within_tolerance"]:
                outside.append({"speed_kmh": row["speed_kmh"], "frequency_hz": row["frequency_hz"],
                                "amplitude_mm": row["amplitude_mm"], **c})
    return n, ok, outside


def reproduce(progress=None, keep: dict | None = None) -> dict:
    """Run every row. Returns {"rows", "cells", "within_tolerance", "outside"} at the printed wavelengths
    and the same tally ("at_v_over_f") with the mismatching rows run at V / f. ``keep``, if given,
    receives each printed-wavelength row's Simulation under (speed, wavelength, amplitude), so a report
    can reuse the runs."""
    rows = []
    for k, (v, f, lam, amp, lin, non) in enumerate(TABLE_ROWS):
        sim = simulate(table_scenario(v, lam, amp))
        if keep is not None:
            keep[(v, lam, amp)] = sim
        res = sim.result
        row = {"speed_kmh": v, "frequency_hz": f, "wavelength_m": lam, "amplitude_mm": amp,
               "cells": compare_cells(res, (v, f, amp), lin, non)}
        lam_f = wavelength_from_frequency(v, f)
        if abs(lam_f - lam) / lam > WAVELENGTH_MISMATCH:
            res_f = simulate(table_scenario(v, lam_f, amp)).result
            row["wavelength_v_over_f_m"] = round(lam_f, 3)
            row["cells_v_over_f"] = compare_cells(res_f, (v, f, amp), lin, non)
        paper_diff = {p: (lin[i] - non[i]) / non[i] * 100 for i, p in enumerate(POINTS)}
        row["diff_pct"] = {"paper": {p: round(x, 2) for p, x in paper_diff.items()},
                           "ours": {p: None if x is None else round(x, 2)
                                    for p, x in _compare(res).max_diff_pct.items()}}
        row["critical_point"] = {"ours": res.models["linear"].critical_point,
                                 "paper": POINTS[max(range(3), key=lambda i: lin[i])]}
        rows.append(row)
        if progress:
            progress((k + 1) / len(TABLE_ROWS))
    n, ok, outside = _tally(rows, "cells")
    n_f, ok_f, outside_f = _tally(rows, "cells_v_over_f")
    return {"tolerance_pct": TOLERANCE * 100, "rows": rows, "cells": n, "within_tolerance": ok,
            "outside": outside,
            "at_v_over_f": {"cells": n_f, "within_tolerance": ok_f, "outside": outside_f}}


def format_table(rep: dict) -> str:
    """Plain-text side-by-side table."""
    lines = [f"{'V':>4} {'f':>5} {'Lambda':>7} {'zeta0':>5}  {'model':<9} {'point':<6} "
             f"{'paper':>8} {'ours':>8} {'diff %':>7}"]

    def add(row, lam, cells):
        for c in cells:
            flag = " misprint" if c["misprint"] else ("" if c["within_tolerance"] else "  <-- outside")
            lines.append(f"{row['speed_kmh']:>4} {row['frequency_hz']:>5} {lam:>7} "
                         f"{row['amplitude_mm']:>5}  {c['model']:<9} {c['point']:<6} {c['paper']:>8.4f} "
                         f"{c['ours']:>8.4f} {c['rel_diff_pct']:>7.1f}{flag}")

    for row in rep["rows"]:
        add(row, row["wavelength_m"], row["cells"])
        if "cells_v_over_f" in row:
            add(row, row["wavelength_v_over_f_m"], row["cells_v_over_f"])
    alt = rep["at_v_over_f"]
    lines.append(f"{rep['within_tolerance']} of {rep['cells']} cells within {rep['tolerance_pct']:.0f} % "
                 "at the printed wavelengths (misprints excluded)")
    lines.append(f"{alt['within_tolerance']} of {alt['cells']} with the rows whose printed wavelength differs "
                 "from V / f run at V / f")
    return "\n".join(lines)
