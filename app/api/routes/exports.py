"""Outputs of a finished scenario that engineers open elsewhere: the compare figure (both models on the
same axes, :mod:`raildyn_core.report.figures_compare`) and the time series of every model as one CSV or MATLAB
file (:mod:`raildyn_core.report.export`: the columns, their names and units).

Registered before the scenarios router: ``/scenarios/{id}/figures/compare.{fmt}`` would otherwise be
taken by the generic ``/scenarios/{id}/figures/{name}.{fmt}``.
"""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Response

from app.api.common import FIGURE_MEDIA, figure_response
from app.api.deps import StoreDep, TasksDep
from app.api.routes.scenarios import _series, load_finished
from app.problems import responses
from raildyn_core.schema.scenario import Result, Scenario
from service.problems import ProblemError
from service.storage import Record, Storage

router = APIRouter(prefix="/scenarios", tags=["scenarios"])

BOTH = ["linear", "nonlinear"]
_BINARY = {"schema": {"type": "string", "format": "binary"}}


def _both(scenario_id: str, result: Result) -> None:
    missing = [m for m in BOTH if m not in result.models]
    if missing:
        raise ProblemError(409, f"scenario {scenario_id} did not run the {' and '.join(missing)} model; the "
                                "compare figure needs both (models: [\"linear\", \"nonlinear\"])")


def _all_series(store: Storage, scenario_id: str, rec: Record, result: Result) -> dict:
    series = _series(store, rec, result)
    return {m: series[m] for m in BOTH if m in series}


@router.get("/{scenario_id}/figures/compare.{fmt}", response_class=Response,
            responses={**responses(404, 409, 410, 503), 200: figure_response("the figure: PNG or SVG bytes")})
def compare_figure(scenario_id: str, fmt: Literal["png", "svg"], store: StoreDep, tasks: TasksDep) -> Response:
    """Linear and non-linear model on the same axes, one row per quantity, with their difference: the
    three carbody accelerations, the creepage of the critical contact, Y/Q and sum Y, and |y_w - zeta|
    against half the clearance; axes scaled to the data, limits drawn (or named when far off scale).
    409 when the scenario did not run both models."""
    from raildyn_core.report.figures_compare import render_compare, sigma_of

    rec, result = load_finished(store, tasks, scenario_id)
    _both(scenario_id, result)
    key = f"compare.{fmt}"
    data = store.figure(rec, key)
    if data is None:
        scenario = Scenario.model_validate_json(rec.request)
        data = render_compare(_all_series(store, scenario_id, rec, result), scenario.title(), fmt,
                              creepage_limit=scenario.creepage_limit, sigma_m=sigma_of(scenario.vehicle),
                              start_s=result.evaluation_window_s[0])
        store.put_figure(rec, key, data)
    return Response(data, media_type=FIGURE_MEDIA[fmt])


@router.get("/{scenario_id}/timeseries.csv", response_class=Response,
            responses={**responses(404, 409, 410, 503), 200: {"content": {"text/csv": {"schema": {"type": "string"}}},
                                                               "description": "CSV with a header row"}})
def timeseries_csv(scenario_id: str, store: StoreDep, tasks: TasksDep) -> Response:
    """Every series of every model run, one column each, one row per sample: ``t_s``, the track
    alignment ``zeta_w1_mm`` ... once, then per model (``linear_``, ``nonlinear_``) the accelerations
    ``acc_front_ms2`` ..., creepage per contact and per wheelset, ``y_rel_w1_mm``, flange force and
    wheel forces in kN; the unit is the name's last part (none: dimensionless)."""
    from raildyn_core.report.export import to_csv

    rec, result = load_finished(store, tasks, scenario_id)
    return Response(to_csv(_all_series(store, scenario_id, rec, result)), media_type="text/csv", headers={
        "Content-Disposition": f'attachment; filename="{scenario_id}-timeseries.csv"'})


@router.get("/{scenario_id}/timeseries.mat", response_class=Response,
            responses={**responses(404, 409, 410, 503), 200: {"content": {"application/x-matlab-data": _BINARY},
                                                               "description": "MATLAB 5 .mat file"}})
def timeseries_mat(scenario_id: str, store: StoreDep, tasks: TasksDep) -> Response:
    """The CSV's columns as a MATLAB 5 ``.mat`` file (``load`` in MATLAB or Octave, ``scipy.io.loadmat``):
    one column vector per name, a ``units`` struct (field = variable name), ``columns`` (the names in
    order) and ``scenario`` (its JSON)."""
    from raildyn_core.report.export import to_mat

    rec, result = load_finished(store, tasks, scenario_id)
    data = to_mat(_all_series(store, scenario_id, rec, result), rec.request)
    return Response(data, media_type="application/x-matlab-data", headers={
        "Content-Disposition": f'attachment; filename="{scenario_id}-timeseries.mat"'})
