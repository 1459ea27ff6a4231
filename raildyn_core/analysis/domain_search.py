"""The applicability domain's amplitude search: the largest amplitude a model keeps valid, by bracketing.

``largest_valid_amplitude`` knows nothing of tracks or scenarios: it calls ``evaluate(a)`` for a run's
summary at amplitude a (``domain_rows``) and brackets the root of the margin h(a) as the docstring of
``domain.py`` describes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from raildyn_core.verdict import linear_model_valid


def _margin(rec: dict[str, Any], limit: float, half_clearance_mm: float) -> float:
    if rec["failed"]:
        return math.inf
    return max(rec["max_creepage"] / limit, rec["max_displacement_mm"] / half_clearance_mm) - 1.0


def _valid(rec: dict[str, Any], limit: float) -> bool:
    # a failed run counts as invalid; otherwise the project's one rule
    return (not rec["failed"]) and linear_model_valid(rec["max_creepage"], limit, rec["flange_contact"])


def largest_valid_amplitude(evaluate: Callable[[float], dict], a0: float, cap: float, limit: float,
                            half_clearance_mm: float, rel_tol: float, abs_tol: float,
                            max_runs: int) -> dict[str, Any]:
    """Largest amplitude (mm) with ``evaluate(a)`` valid, by the bracketing search of ``domain.py``'s docstring.

    ``evaluate(a)`` returns ``{"failed", "max_creepage", "max_displacement_mm", "flange_contact"}``.
    Returns ``{"amplitude_mm", "lo", "hi", "runs", "converged", "capped"}`` where lo / hi are the
    records (with ``amplitude_mm`` and ``h``) of the largest valid and smallest invalid amplitudes.
    """
    lo = {"amplitude_mm": 0.0, "h": -1.0, "failed": False, "max_creepage": 0.0, "max_displacement_mm": 0.0,
          "flange_contact": False}
    hi: dict[str, Any] | None = None
    runs = 0
    cache: dict[float, dict] = {}

    def tol(a: float) -> float:
        return max(rel_tol * a, abs_tol)

    def run(a: float) -> None:
        nonlocal lo, hi, runs
        a = float(min(max(a, 0.0), cap))
        if a in cache or a <= lo["amplitude_mm"] or (hi is not None and a >= hi["amplitude_mm"]):
            return
        rec = dict(evaluate(a))
        runs += 1
        rec["amplitude_mm"] = a
        rec["h"] = _margin(rec, limit, half_clearance_mm)
        cache[a] = rec
        if _valid(rec, limit):
            lo = rec
        else:
            hi = rec

    def estimate(step: int) -> float:
        a_lo, h_lo = lo["amplitude_mm"], lo["h"]
        if hi is None:
            return a_lo / (1.0 + h_lo) if a_lo > 0 else a0
        a_hi, h_hi = hi["amplitude_mm"], hi["h"]
        mid = 0.5 * (a_lo + a_hi)
        if step % 3 == 2:
            return mid
        if math.isfinite(h_hi) and h_hi > h_lo:
            r = a_lo + (0.0 - h_lo) * (a_hi - a_lo) / (h_hi - h_lo)
        elif a_lo > 0:
            r = a_lo / (1.0 + h_lo)
        else:
            r = mid
        return min(max(r, a_lo), a_hi)

    run(min(a0, cap))
    step = 0
    while runs < max_runs:
        if hi is None and lo["amplitude_mm"] >= cap:
            break
        if hi is not None and hi["amplitude_mm"] - lo["amplitude_mm"] <= tol(lo["amplitude_mm"]):
            break
        r = estimate(step)
        t = 0.45 * tol(max(r, lo["amplitude_mm"]))
        n_before = runs
        for a in (r + t, r - t):
            if runs >= max_runs:
                break
            run(a)
        if runs == n_before:  # both probes outside the open bracket: bisect
            if hi is None:
                run(min(2.0 * max(lo["amplitude_mm"], a0), cap))
            else:
                run(0.5 * (lo["amplitude_mm"] + hi["amplitude_mm"]))
            if runs == n_before:
                break
        step += 1
    capped = hi is None and lo["amplitude_mm"] >= cap
    converged = capped or (hi is not None and hi["amplitude_mm"] - lo["amplitude_mm"] <= tol(lo["amplitude_mm"]))
    return {"amplitude_mm": lo["amplitude_mm"], "lo": lo, "hi": hi, "runs": runs, "converged": bool(converged),
            "capped": bool(capped)}


def limited_by(search: dict[str, Any], limit: float, half_clearance_mm: float) -> str:
    if search["capped"]:
        return "max_amplitude"
    hi = search["hi"]
    if hi is None:
        return "max_amplitude"
    if hi["failed"]:
        return "failure"
    if hi["max_creepage"] / limit >= hi["max_displacement_mm"] / half_clearance_mm:
        return "creepage"
    return "flange"


__all__ = ["largest_valid_amplitude", "limited_by"]
