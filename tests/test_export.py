"""The export files read back: the CSV with the stdlib csv module, the .mat with scipy.io.loadmat, both
equal to the series and to the JSON columns the service answers (TimeSeries.columns); units named."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest
from scipy.io import loadmat

from raildyn_core.report import export
from tests.synthetic import synthetic_series

SERIES = {"linear": synthetic_series(1.0, duration_s=3.0), "nonlinear": synthetic_series(1.1, duration_s=3.0)}


def _json_columns(model: str) -> dict[str, list[float]]:
    """What GET /scenarios/{id}/timeseries?model=... answers (its columns, through JSON)."""
    return json.loads(json.dumps({k: v.tolist() for k, v in SERIES[model].columns().items()}))


def test_csv_round_trips_with_the_stdlib_reader():
    rows = list(csv.reader(io.StringIO(export.to_csv(SERIES))))
    header, body = rows[0], rows[1:]
    assert len(body) == SERIES["linear"].t_s.size
    table = {name: np.array([float(r[i]) for r in body]) for i, name in enumerate(header)}
    ts = SERIES["nonlinear"]
    np.testing.assert_array_equal(table["t_s"], ts.t_s)  # repr floats: exactly the float64 values
    np.testing.assert_array_equal(table["nonlinear_acc_front_ms2"], ts.acc[1])
    np.testing.assert_array_equal(table["nonlinear_creepage_w3_left"], ts.creepage[5])
    np.testing.assert_array_equal(table["nonlinear_y_rel_w2_mm"], ts.y_rel_mm[1])
    np.testing.assert_array_equal(table["zeta_w4_mm"], ts.zeta_mm[3])
    for model in SERIES:  # every column of the JSON API is in the CSV, prefixed by its model
        for name, values in _json_columns(model).items():
            key = name if name == "t_s" or name.startswith("zeta_") else f"{model}_{name}"
            np.testing.assert_array_equal(table[key], values)


def test_every_name_carries_its_unit():
    names = list(export.columns(SERIES))
    units = export.units(names)
    assert units["t_s"] == "s" and units["linear_acc_front_ms2"] == "m/s^2" and units["zeta_w1_mm"] == "mm"
    assert units["nonlinear_q_w1_right_kn"] == "kN" and units["linear_creepage_w1_left"] == "1"
    dimensionless = {n for n, u in units.items() if u == "1"}
    assert dimensionless and all("creepage" in n for n in dimensionless)
    assert all(len(n) <= 63 and n[0].isalpha() for n in names)  # valid MATLAB variable names
    assert len(names) == 1 + 4 + 2 * (3 + 8 + 4 + 4 + 4 + 16)


def test_mat_file_loads_with_scipy_and_equals_the_json_series():
    data = export.to_mat(SERIES, '{"speed_kmh": 200}')
    mat = loadmat(io.BytesIO(data), simplify_cells=True)
    for model in SERIES:
        for name, values in _json_columns(model).items():
            key = name if name == "t_s" or name.startswith("zeta_") else f"{model}_{name}"
            np.testing.assert_array_equal(mat[key], values)
    np.testing.assert_array_equal(mat["nonlinear_flange_force_w1_kn"], SERIES["nonlinear"].flange_force_n[0] / 1e3)
    assert mat["units"]["linear_acc_centre_ms2"] == "m/s^2"
    assert list(mat["columns"]) == list(export.columns(SERIES))
    assert json.loads(mat["scenario"]) == {"speed_kmh": 200}
    raw = loadmat(io.BytesIO(data))  # as MATLAB sees it: column vectors
    assert raw["t_s"].shape == (SERIES["linear"].t_s.size, 1)


def test_one_model_exports_without_the_other_and_mismatched_times_are_refused():
    cols = export.columns({"nonlinear": SERIES["nonlinear"]})
    assert "nonlinear_acc_front_ms2" in cols and not any(k.startswith("linear_") for k in cols)
    with pytest.raises(ValueError, match="same times"):
        export.columns({"linear": SERIES["linear"], "nonlinear": synthetic_series(1.0, duration_s=2.0)})
    with pytest.raises(ValueError):
        export.columns({})
