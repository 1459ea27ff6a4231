"""Statistics of a run: maxima and RMS over the evaluation window, creepage, verdict, comparison."""

from __future__ import annotations

import numpy as np

from raildyn_core.post.spectra import window_indices
from raildyn_core.post.timeseries import POINTS, TimeSeries
from raildyn_core.schema.scenario import Compare, CreepageSummary, ModelResult, PointStats, Validity
from raildyn_core.verdict import linear_model_valid


def _abs_max(a: np.ndarray) -> np.ndarray:
    """max |a| per row, without the temporary array |a| (each temporary of a 300 s run costs a pass); + 0.0
    turns the -0.0 of an all-zero row (-min) into 0.0, as np.abs gives it."""
    return np.maximum(a.max(axis=1), -a.min(axis=1)) + 0.0


def model_summary(ts: TimeSeries, start_s: float, sigma_m: float, step_s: float, wall_s: float) -> ModelResult:
    # t_s increases: the window is a tail, taken as a slice (a boolean mask copied every array); the
    # same window as the comfort values and the PSD
    w = window_indices(ts.t_s, start_s)
    acc = ts.acc[:, w]
    peak, rms = _abs_max(acc), np.sqrt(np.einsum("ij,ij->i", acc, acc) / acc.shape[1])
    stats = {p: PointStats(max=float(peak[i]), rms=float(rms[i])) for i, p in enumerate(POINTS)}
    per_contact = np.max(ts.creepage[:, w], axis=1)
    per_ws = np.maximum(per_contact[0::2], per_contact[1::2])
    yrel = _abs_max(ts.y_rel_mm[:, w])
    flange = bool(np.any(yrel > 0.5 * sigma_m * 1e3))
    return ModelResult(
        acceleration=stats,
        critical_point=max(POINTS, key=lambda p: stats[p].max),
        creepage=CreepageSummary(max=float(per_contact.max()), per_wheelset_max=per_ws.tolist(),
                                 per_contact_max=per_contact.tolist()),
        flange_contact=flange,
        max_flange_force_n=float(_abs_max(ts.flange_force_n[:, w]).max()),
        max_lateral_displacement_mm=yrel.tolist(),
        step_s=step_s,
        wall_time_s=wall_s,
    )


def validity(models: dict[str, ModelResult], limit: float) -> Validity:
    """The verdict of a run, by the one rule (``verdict.linear_model_valid``).

    Judged on the non-linear run when there is one (it is the reference), else on the linear run.
    """
    ref = models.get("nonlinear") or models["linear"]
    max_c = ref.creepage.max
    flange = ref.flange_contact
    return Validity(creepage_limit=limit, max_creepage=max_c, flange_contact=flange,
                    linear_model_valid=linear_model_valid(max_c, limit, flange))


def pct(lin: float | None, non: float | None) -> float | None:
    """Percent difference, the project's convention (linear - nonlinear) / nonlinear x 100
    (docs/physics.md#outputs-and-verdict); None (JSON null) where it is undefined: a value missing, or
    the non-linear value 0. The one home of it (acceleration and comfort comparisons)."""
    if lin is None or non is None or non == 0:
        return None
    return float((lin - non) / non * 100.0)


def compare(models: dict[str, ModelResult]) -> Compare | None:
    if "linear" not in models or "nonlinear" not in models:
        return None
    lin, non = models["linear"].acceleration, models["nonlinear"].acceleration
    return Compare(max_diff_pct={p: pct(lin[p].max, non[p].max) for p in POINTS},
                   rms_diff_pct={p: pct(lin[p].rms, non[p].rms) for p in POINTS})
