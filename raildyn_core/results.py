"""Statistics of a run: maxima and RMS over the evaluation window, creepage, verdict, comparison."""

from __future__ import annotations

import numpy as np

from .scenario import Compare, CreepageSummary, ModelResult, PointStats, Validity
from .timeseries import POINTS, TimeSeries


def window_mask(ts: TimeSeries, start_s: float) -> np.ndarray:
    return ts.t_s >= start_s - 1e-9


def model_summary(ts: TimeSeries, start_s: float, sigma_m: float, step_s: float, wall_s: float) -> ModelResult:
    # t_s increases: the window is a tail, taken as a slice (a boolean mask copied every array)
    w = slice(int(np.searchsorted(ts.t_s, start_s - 1e-9)), None)
    acc = ts.acc[:, w]
    stats = {p: PointStats(max=float(np.max(np.abs(acc[i]))), rms=float(np.sqrt(np.mean(acc[i] ** 2))))
             for i, p in enumerate(POINTS)}
    per_contact = np.max(ts.creepage[:, w], axis=1)
    per_ws = np.maximum(per_contact[0::2], per_contact[1::2])
    yrel = np.max(np.abs(ts.y_rel_mm[:, w]), axis=1)
    flange = bool(np.any(yrel > 0.5 * sigma_m * 1e3))
    return ModelResult(
        acceleration=stats,
        critical_point=max(POINTS, key=lambda p: stats[p].max),
        creepage=CreepageSummary(max=float(per_contact.max()), per_wheelset_max=per_ws.tolist(),
                                 per_contact_max=per_contact.tolist()),
        flange_contact=flange,
        max_flange_force_n=float(np.max(np.abs(ts.flange_force_n[:, w]))),
        max_lateral_displacement_mm=yrel.tolist(),
        step_s=step_s,
        wall_time_s=wall_s,
    )


def validity(models: dict[str, ModelResult], limit: float) -> Validity:
    """The linear model is valid while creepage stays below the limit and no flange contact occurs.

    Judged on the non-linear run when there is one (it is the reference), else on the linear run.
    """
    ref = models.get("nonlinear") or models["linear"]
    max_c = ref.creepage.max
    flange = ref.flange_contact
    return Validity(creepage_limit=limit, max_creepage=max_c, flange_contact=flange,
                    linear_model_valid=bool(max_c < limit and not flange))


def pct(lin: float, non: float) -> float | None:
    """Percent difference; None (JSON null) when the non-linear value is 0 and it is undefined."""
    return float((lin - non) / non * 100.0) if non != 0 else None


def compare(models: dict[str, ModelResult]) -> Compare | None:
    if "linear" not in models or "nonlinear" not in models:
        return None
    lin, non = models["linear"].acceleration, models["nonlinear"].acceleration
    return Compare(max_diff_pct={p: pct(lin[p].max, non[p].max) for p in POINTS},
                   rms_diff_pct={p: pct(lin[p].rms, non[p].rms) for p in POINTS})
