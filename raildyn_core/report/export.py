"""Time series of a run as files engineers open directly: CSV (any spreadsheet, pandas, stdlib csv) and
MATLAB ``.mat`` (``scipy.io.savemat``, format 5: MATLAB ``load``, Octave, ``scipy.io.loadmat``).

Both files hold the same columns, every series of every model run (:func:`columns`): the time ``t_s``
and the track alignment seen by each wheelset (the same input for every model) once, then, prefixed by
the model (``linear_``, ``nonlinear_``):

- ``acc_{centre,front,rear}_ms2``: carbody lateral acceleration, m/s^2;
- ``creepage_w{1..4}_{right,left}``: creepage sqrt(nu_x^2 + nu_y^2) of each contact, dimensionless;
- ``creepage_w{1..4}``: the larger of the two contacts of the wheelset (what the figures draw);
- ``y_rel_w{1..4}_mm``: wheelset lateral displacement on the track y_w - zeta, mm;
- ``flange_force_w{1..4}_kn``: flange reaction, eq. (10), kN;
- ``y_w{1..4}_{right,left}_kn``, ``q_w{1..4}_{right,left}_kn``: lateral and vertical wheel-rail force
  of each wheel, kN (Y > 0 toward the right rail; raildyn_core.post.safety), when recorded.

The unit is the name's last part (``_ms2``, ``_mm``, ``_kn``, ``_s``; none: dimensionless); :data:`UNITS`
spells each out, and the ``.mat`` file carries it as the ``units`` struct (field = variable name) next to
``scenario`` (the scenario JSON, when given) and ``columns`` (the names in file order). MATLAB variable
names are at most 63 characters and start with a letter: these do. Values are float64 as computed.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from raildyn_core.post.timeseries import POINTS, WHEEL_SIDES, TimeSeries

#: Unit by name suffix, for UNITS and the files' documentation.
_SUFFIX_UNITS = {"_s": "s", "_ms2": "m/s^2", "_mm": "mm", "_kn": "kN"}


def _unit(name: str) -> str:
    return next((u for suf, u in _SUFFIX_UNITS.items() if name.endswith(suf)), "1")


def model_columns(ts: TimeSeries) -> dict[str, np.ndarray]:
    """Every series of one run, by name without the model prefix (time and track alignment excluded)."""
    cols: dict[str, np.ndarray] = {}
    for i, p in enumerate(POINTS):
        cols[f"acc_{p}_ms2"] = ts.acc[i]
    for c in range(ts.creepage.shape[0]):
        cols[f"creepage_w{c // 2 + 1}_{WHEEL_SIDES[c % 2]}"] = ts.creepage[c]
    cpw = ts.creepage_per_wheelset
    for j in range(cpw.shape[0]):
        cols[f"creepage_w{j + 1}"] = cpw[j]
    for j in range(ts.y_rel_mm.shape[0]):
        cols[f"y_rel_w{j + 1}_mm"] = ts.y_rel_mm[j]
    for j in range(ts.flange_force_n.shape[0]):
        cols[f"flange_force_w{j + 1}_kn"] = ts.flange_force_n[j] / 1e3
    if ts.wheel_y_n is not None and ts.wheel_q_n is not None:
        for c in range(ts.wheel_y_n.shape[0]):
            side = f"w{c // 2 + 1}_{WHEEL_SIDES[c % 2]}"
            cols[f"y_{side}_kn"] = ts.wheel_y_n[c] / 1e3
            cols[f"q_{side}_kn"] = ts.wheel_q_n[c] / 1e3
    return cols


def columns(series: Mapping[str, TimeSeries]) -> dict[str, np.ndarray]:
    """The columns of the export files, in file order (module docstring); ValueError when the models
    were not sampled at the same times (one time column serves them all)."""
    if not series:
        raise ValueError("no time series to export")
    first = next(iter(series.values()))
    for name, ts in series.items():
        if ts.t_s.shape != first.t_s.shape or not np.array_equal(ts.t_s, first.t_s):
            raise ValueError(f"model {name!r} is not sampled at the same times as the others")
    cols: dict[str, np.ndarray] = {"t_s": first.t_s}
    for j in range(first.zeta_mm.shape[0]):
        cols[f"zeta_w{j + 1}_mm"] = first.zeta_mm[j]
    for name, ts in series.items():
        cols.update({f"{name}_{k}": v for k, v in model_columns(ts).items()})
    return cols


def units(names: list[str]) -> dict[str, str]:
    """Unit of each column name ("1": dimensionless)."""
    return {n: _unit(n) for n in names}


def to_csv(series: Mapping[str, TimeSeries]) -> str:
    """CSV text: a header row of the column names (units in them), then one row per sample; floats as
    ``repr`` (the shortest text that reads back to the same float64)."""
    cols = columns(series)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    w.writerows(zip(*(v.tolist() for v in cols.values()), strict=True))
    return buf.getvalue()


def to_mat(series: Mapping[str, TimeSeries], scenario_json: str | None = None) -> bytes:
    """A MATLAB 5 ``.mat`` file: one column vector per name of :func:`columns`, a ``units`` struct and
    a ``columns`` cell array of the names; ``scenario`` (JSON text) when given."""
    from scipy.io import savemat

    cols = columns(series)
    doc: dict[str, object] = {k: v.reshape(-1, 1) for k, v in cols.items()}
    doc["units"] = units(list(cols))
    doc["columns"] = np.array(list(cols), dtype=object).reshape(-1, 1)
    if scenario_json is not None:
        doc["scenario"] = scenario_json
    buf = io.BytesIO()
    # uncompressed: zlib gains little on float64 rows (timeseries.to_npz_bytes measured 17-19 %)
    savemat(buf, doc, do_compression=False, oned_as="column")
    return buf.getvalue()




def figures_of(scenario, sim, fmt: str = "png") -> dict[str, bytes]:
    """Every figure of a finished run by file stem: the single-run figures (``figures.FIGURE_NAMES``)
    and, when both models ran, ``compare`` (:mod:`raildyn_core.report.figures_compare`)."""
    from raildyn_core.report import figures
    from raildyn_core.report.figures_compare import render_compare, sigma_of

    start = sim.result.evaluation_window_s[0]
    out = {name: figures.render(name, sim.timeseries, scenario.title(), fmt, creepage_limit=scenario.creepage_limit,
                                start_s=start, speed_kmh=scenario.speed_kmh)
           for name in figures.FIGURE_NAMES}
    if all(m in sim.timeseries for m in ("linear", "nonlinear")):
        out["compare"] = render_compare(sim.timeseries, scenario.title(), fmt, creepage_limit=scenario.creepage_limit,
                                        sigma_m=sigma_of(scenario.vehicle), start_s=start)
    return out


def write_outputs(directory: Path, scenario, sim, result_doc: object, fmt: str = "png") -> list[Path]:
    """``raildyn run --save DIR``: ``result.json`` (the printed document), ``timeseries.csv``,
    ``timeseries.mat`` and every figure (``<name>.png``, or ``.svg``) into ``directory``, made if
    missing; returns the paths written."""
    import json

    directory.mkdir(parents=True, exist_ok=True)
    files = {"result.json": (json.dumps(result_doc, indent=2, allow_nan=False) + "\n").encode(),
             "timeseries.csv": to_csv(sim.timeseries).encode(),
             "timeseries.mat": to_mat(sim.timeseries, scenario.model_dump_json())}
    files.update({f"{name}.{fmt}": data for name, data in figures_of(scenario, sim, fmt).items()})
    paths = []
    for name, data in files.items():
        (directory / name).write_bytes(data)
        paths.append(directory / name)
    return paths


__all__ = ["columns", "figures_of", "model_columns", "to_csv", "to_mat", "units", "write_outputs"]
