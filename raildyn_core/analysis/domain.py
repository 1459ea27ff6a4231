"""Applicability domain of the linear model: the largest irregularity amplitude it may be used for.

The linear model (Kalker's linear creep law) is taken as applicable while, on the reference model
(the non-linear one by default), the creepage sqrt(nu_x^2 + nu_y^2) (eq. 55) stays below the limit
(default 0.0015) at every contact and no wheelset uses up its clearance (|y_w - zeta| <= sigma / 2).

Harmonic and isolated tracks
----------------------------
For each speed and each frequency (or wavelength; or the isolated defect), the largest valid amplitude
is searched on the model named in ``model``:

1. Linear estimate. Creepage and displacement are proportional to the amplitude in the linear model,
   so a_lin = min(limit / c1, (sigma / 2) / y1) with c1 the maximum creepage per mm and y1 the maximum
   |y_w - zeta| per mm: exact (frequency response, ``frequency_response.py``) for a harmonic track,
   from a linear run at 1 mm for an isolated defect.
2. Bracketing and refinement on the model. ``h(a) = max(c(a) / limit, y(a) / (sigma / 2)) - 1`` is
   negative exactly where amplitude a is valid; a run that fails (``SimulationError``) counts as
   invalid with h = +inf. Starting from a_lin, each step estimates the root of h (proportional
   scaling from the largest valid amplitude, then false position inside the bracket, bisection after a
   failure or every third step) and runs the model just below and just above the estimate (half the
   tolerance either side), until the largest valid and the smallest invalid amplitude are within
   ``max(rel_tol * a, abs_tol_mm)`` (defaults 1 % and 0.001 mm). Amplitude 0 is valid (h = -1).
3. The search is capped at ``max_amplitude_mm`` (default 50 mm): if that amplitude is still valid the
   row says so (``limited_by = "max_amplitude"``) and gives the cap. A row stops after ``max_runs``
   runs with ``converged = false`` and the bracket found.

``limited_by`` names the criterion exceeded at the smallest invalid amplitude: ``"creepage"``,
``"flange"``, ``"failure"`` (the run failed), ``"max_amplitude"`` (cap reached) or ``"instability"``
(the speed is at or above the linear critical speed: the linear model has no steady state, every
amplitude counts as invalid and no run is made).

Harmonic runs start in the linear steady state (``simulate.initial_state``) and are judged on the last
half of the run (``duration_s``, default max(20 s, 10 periods)); the non-linear run's remaining start-up
transient is the difference between the two models' steady states, small where the linear model
applies, and decays with the least-damped carbody mode (0.05 damping at 0.46 Hz: e^-1.4 over 10 s).
Isolated defects are judged over the whole run (the scenario's default duration: the defect passes
every wheelset and 8 s of decay follow).

Context
-------
Every row also gives, at its limit amplitude, the carbody floor acceleration, the secondary lateral
stroke, what bounded it, and whether the limit reaches the UIC 518 QN1 / QN2 alignment limits at the
row's speed (``domain_context.py``; the limit amplitude runs once more to keep its states).

Random tracks
-------------
For each quality (QN1, QN2) and speed, the scenario is run once on both models and judged on the
non-linear one (``results.validity``): ``{"speed_kmh", "quality", "linear_model_valid",
"max_creepage", "flange_contact", "max_creepage_linear", ...}``. A failed non-linear run is invalid.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, model_validator
from pydantic_core import PydanticCustomError

from ..errors import SimulationError
from ..models.params import SIGMA
from ..scenario import (
    MAX_HARMONIC_FREQUENCY_HZ,
    MAX_SPEED_KMH,
    MAX_WAVELENGTH_M,
    MIN_SPEED_KMH,
    Request,
    Scenario,
    isolated_duration_s,
)
from ..simulate import simulate
from .domain_context import limit_context, random_context, run_summary, uic518_table
from .frequency_response import harmonic_response
from .modes import linear_system

#: Upper bound on speed x case rows of one request (each may take up to ``max_runs`` runs).
MAX_ROWS = 400

Progress = Callable[[float], None]


class HarmonicDomainTrack(Request):
    """Harmonic alignment (eq. 56-58) at several frequencies f = V / Lambda or wavelengths Lambda."""

    type: Literal["harmonic"]
    frequencies_hz: list[Annotated[float, Field(gt=0, le=100)]] | None = Field(
        default=None, min_length=1, max_length=100, description="excitation frequencies, Hz")
    wavelengths_m: list[Annotated[float, Field(gt=0, le=10_000)]] | None = Field(
        default=None, min_length=1, max_length=100, description="wavelengths Lambda, m")

    @model_validator(mode="after")
    def _one_list(self) -> HarmonicDomainTrack:
        if (self.frequencies_hz is None) == (self.wavelengths_m is None):
            raise ValueError("give exactly one of frequencies_hz or wavelengths_m")
        return self


class IsolatedDomainTrack(Request):
    """Isolated sin^2 defect of length L (eq. 59)."""

    type: Literal["isolated"]
    length_m: float = Field(default=10.0, gt=0, le=1000, description="defect length L, m")
    start_m: float = Field(default=5.0, ge=0, le=10_000, description="distance to the defect start, m")


class RandomDomainTrack(Request):
    """Pseudo-random alignment (eq. 60-63) scaled to each quality's UIC 518 limit."""

    type: Literal["random"]
    qualities: list[Literal["QN1", "QN2"]] = Field(default_factory=lambda: list[Literal["QN1", "QN2"]](["QN1", "QN2"]),
                                                   min_length=1)
    seed: int = Field(default=0, ge=0, le=2**32 - 1)
    length_m: float | None = Field(default=None, gt=0, le=200_000, description="track length, m")
    fade_in_m: float = Field(default=50.0, ge=0, le=10_000, description="L_0 of eq. (62), m")
    amplitude_table: Literal["paper", "uic518"] = Field(
        default="paper", description="zeta_adm per quality: 'paper' 4 / 6 mm (QN1 / QN2), 'uic518' the "
        "leaflet's speed bands (then linear_model_valid answers 'valid on every track of this quality')")


def _harmonic_in_range(track: HarmonicDomainTrack, speeds_kmh: list[float]) -> None:
    """Each wavelength a frequency V / Lambda <= 100 Hz, each frequency a wavelength <= 10 km, at every
    speed (the scenario's bounds; ctx "field" names the list for the API)."""
    v_lo, v_hi = min(speeds_kmh) / 3.6, max(speeds_kmh) / 3.6
    for w in track.wavelengths_m or []:
        if v_hi / w > MAX_HARMONIC_FREQUENCY_HZ:
            raise PydanticCustomError("harmonic_range", f"wavelength {w:g} m gives V / Lambda = {v_hi / w:.3g} Hz "
                                      f"at {v_hi * 3.6:g} km/h, above {MAX_HARMONIC_FREQUENCY_HZ:g} Hz",
                                      {"field": "track.wavelengths_m"})
    for f in track.frequencies_hz or []:
        if v_lo / f > MAX_WAVELENGTH_M:
            raise PydanticCustomError("harmonic_range", f"frequency {f:g} Hz gives Lambda = V / f = {v_lo / f:.3g} m "
                                      f"at {v_lo * 3.6:g} km/h, above {MAX_WAVELENGTH_M:g} m",
                                      {"field": "track.frequencies_hz"})


DomainTrack = Annotated[HarmonicDomainTrack | IsolatedDomainTrack | RandomDomainTrack, Field(discriminator="type")]


class DomainRequest(Request):
    """An applicability-domain request (docs/physics.md#linear-model-analysis)."""

    # the scenario's speed bounds: every row runs scenarios at these speeds
    speeds_kmh: list[Annotated[float, Field(ge=MIN_SPEED_KMH, le=MAX_SPEED_KMH)]] = Field(min_length=1, max_length=50)
    track: DomainTrack
    creepage_limit: float = Field(default=0.0015, gt=0, le=1, description="validity limit of creepage")
    max_amplitude_mm: float = Field(default=50.0, gt=0, le=100, description="cap of the amplitude search, mm")
    vehicle: dict[str, float] = Field(default_factory=dict, description="parameter overrides by symbol, SI")
    model: Literal["nonlinear", "linear"] = Field(
        default="nonlinear", description="model judged in the amplitude search (the reference: non-linear)")
    rel_tol: float = Field(default=0.01, gt=0, le=0.5, description="relative tolerance of the amplitude")
    abs_tol_mm: float = Field(default=0.001, gt=0, le=10, description="absolute tolerance of the amplitude, mm")
    max_runs: int = Field(default=16, ge=2, le=100, description="runs per row at most")
    duration_s: float | None = Field(default=None, gt=0, le=600, description="simulated time per run, s")

    @model_validator(mode="after")
    def _bounded(self) -> DomainRequest:
        from ..vehicle import validate_overrides

        validate_overrides(self.vehicle)
        n_case = 1
        if isinstance(self.track, HarmonicDomainTrack):
            _harmonic_in_range(self.track, self.speeds_kmh)
            n_case = len(self.track.frequencies_hz or self.track.wavelengths_m or [])
        elif isinstance(self.track, RandomDomainTrack):
            n_case = len(self.track.qualities)
        if len(self.speeds_kmh) * n_case > MAX_ROWS:
            raise ValueError(f"{len(self.speeds_kmh)} speeds x {n_case} cases exceed {MAX_ROWS} rows")
        return self


# ---------------------------------------------------------------- one run


def _run(req: DomainRequest, speed_kmh: float, track: dict, duration_s: float | None,
         models: list[str]) -> dict[str, Any]:
    """Run one scenario; summary of the judged model: creepage, displacement, flange, failure."""
    sc = Scenario.model_validate({"speed_kmh": speed_kmh, "track": track, "models": models, "vehicle": req.vehicle,
                                  "duration_s": duration_s, "creepage_limit": req.creepage_limit})
    try:
        res = simulate(sc).result
    except SimulationError as exc:
        return {"failed": True, "error": str(exc)}
    m = res.models[models[-1]]
    out = {"failed": False, "max_creepage": m.creepage.max, "flange_contact": m.flange_contact,
           "max_displacement_mm": max(m.max_lateral_displacement_mm), "result": res, "scenario": sc,
           **run_summary(res, models[-1])}
    return out


def _margin(rec: dict[str, Any], limit: float, half_clearance_mm: float) -> float:
    if rec["failed"]:
        return math.inf
    return max(rec["max_creepage"] / limit, rec["max_displacement_mm"] / half_clearance_mm) - 1.0


def _valid(rec: dict[str, Any], limit: float) -> bool:
    return (not rec["failed"]) and rec["max_creepage"] < limit and not rec["flange_contact"]


# ---------------------------------------------------------------- amplitude search


def largest_valid_amplitude(evaluate: Callable[[float], dict], a0: float, cap: float, limit: float,
                            half_clearance_mm: float, rel_tol: float, abs_tol: float,
                            max_runs: int) -> dict[str, Any]:
    """Largest amplitude (mm) with ``evaluate(a)`` valid, by the bracketing search of the module docstring.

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


def _limited_by(search: dict[str, Any], limit: float, half_clearance_mm: float) -> str:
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


def _search_row(req: DomainRequest, speed_kmh: float, make_track: Callable[[float], dict],
                duration_s: float | None, c1: float, y1_mm: float, base: dict[str, Any]) -> dict[str, Any]:
    """Common part of a harmonic or isolated row (``base``: its speed and case): linear estimate, search,
    verdict, and the quantities at the limit (``domain_context``)."""
    P, _, _ = linear_system(speed_kmh, req.vehicle)
    half = 0.5 * P[SIGMA] * 1e3
    est_c = req.creepage_limit / c1 if c1 > 0 else math.inf
    est_f = half / y1_mm if y1_mm > 0 else math.inf
    a_lin = min(est_c, est_f)
    row: dict[str, Any] = {
        "linear_estimate_mm": float(a_lin),
        "linear_limited_by": "creepage" if est_c <= est_f else "flange",
        "max_creepage_per_mm_linear": float(c1),
        "max_displacement_mm_per_mm_linear": float(y1_mm),
    }

    def evaluate(a: float) -> dict:
        return _run(req, speed_kmh, make_track(a), duration_s, [req.model])

    s = largest_valid_amplitude(evaluate, a_lin, req.max_amplitude_mm, req.creepage_limit, half, req.rel_tol,
                                req.abs_tol_mm, req.max_runs)
    lo, hi = s["lo"], s["hi"]
    row.update({
        "max_valid_amplitude_mm": float(s["amplitude_mm"]),
        "limited_by": _limited_by(s, req.creepage_limit, half),
        "creepage_at_limit": float(lo["max_creepage"]),
        "displacement_mm_at_limit": float(lo["max_displacement_mm"]),
        "bracket_mm": [float(lo["amplitude_mm"]), float(hi["amplitude_mm"]) if hi is not None else None],
        "creepage_above_limit": (float(hi["max_creepage"]) if hi is not None and not hi["failed"] else None),
        "runs": s["runs"],
        "converged": s["converged"],
        "model": req.model,
    })
    notes = []
    if s["capped"]:
        notes.append(f"still valid at the cap max_amplitude_mm = {req.max_amplitude_mm} mm: the true limit is higher")
    if hi is not None and hi["failed"]:
        notes.append(f"the run at {hi['amplitude_mm']:.4g} mm failed and counts as invalid: {hi['error']}")
    if not s["converged"]:
        notes.append(f"stopped after {s['runs']} runs before reaching the tolerance; bracket {row['bracket_mm']}")
    if lo["amplitude_mm"] == 0.0 and hi is not None:
        notes.append("no valid amplitude found above 0")
    row["note"] = "; ".join(notes)
    at_limit = lo.get("scenario") if lo["amplitude_mm"] > 0 else None
    row.update(limit_context(at_limit, req.model, lo, {**base, **row}))
    return row


def _unstable(speed_kmh: float, vehicle: dict) -> float | None:
    """Largest real part of the linear model's eigenvalues if positive (the speed is supercritical)."""
    _, A, _ = linear_system(speed_kmh, vehicle)
    re = float(np.linalg.eigvals(A).real.max())
    return re if re >= 0 else None


def _unstable_row(req: DomainRequest, re: float) -> dict[str, Any]:
    return {"max_valid_amplitude_mm": 0.0, "limited_by": "instability", "linear_estimate_mm": 0.0,
            "creepage_at_limit": None, "max_creepage_per_mm_linear": None, "runs": 0, "converged": True,
            "model": req.model,
            "note": f"the linear model is unstable at this speed (max Re lambda = {re:.4g} 1/s): at or above the "
                    "linear critical speed it has no steady state and is not applicable at any amplitude"}


def harmonic_duration_s(frequency_hz: float) -> float:
    """Default run length for a harmonic track: max(20 s, 10 periods)."""
    return max(20.0, 10.0 / frequency_hz)


def _harmonic_rows(req: DomainRequest, progress: Progress | None) -> list[dict]:
    tr = req.track
    assert isinstance(tr, HarmonicDomainTrack)
    by_freq = tr.frequencies_hz is not None
    cases = tr.frequencies_hz if tr.frequencies_hz is not None else tr.wavelengths_m
    assert cases is not None  # the request's validator asks for exactly one of the two
    rows, n, k = [], len(req.speeds_kmh) * len(cases), 0
    for v in req.speeds_kmh:
        V = v / 3.6
        re = _unstable(v, req.vehicle)
        P, A, B = linear_system(v, req.vehicle)
        for c in cases:
            f = c if by_freq else V / c
            lam = V / f
            row: dict[str, Any] = {"speed_kmh": float(v), "frequency_hz": float(f), "wavelength_m": float(lam)}
            if re is not None:
                row.update(_unstable_row(req, re))
                row.update(limit_context(None, req.model, {}, row))
            else:
                fr = harmonic_response(P, A, B, f)
                c1 = float(fr["creepage"].max())
                y1 = float(fr["displacement_m"].max() * 1e3)
                spec = {"type": "harmonic", **({"frequency_hz": f} if by_freq else {"wavelength_m": c})}
                dur = req.duration_s or harmonic_duration_s(f)
                def track_at(a: float, spec: dict[str, Any] = spec) -> dict[str, Any]:
                    return {**spec, "amplitude_mm": a}

                row.update(_search_row(req, v, track_at, dur, c1, y1, row))
            rows.append(row)
            k += 1
            if progress:
                progress(k / n)
    return rows


def _isolated_rows(req: DomainRequest, progress: Progress | None) -> list[dict]:
    tr = req.track
    assert isinstance(tr, IsolatedDomainTrack)
    rows = []
    for i, v in enumerate(req.speeds_kmh):
        V = v / 3.6
        row: dict[str, Any] = {"speed_kmh": float(v), "length_m": tr.length_m, "frequency_hz": V / tr.length_m,
                               "wavelength_m": tr.length_m}
        re = _unstable(v, req.vehicle)
        if re is not None:
            row.update(_unstable_row(req, re))
            row.update(limit_context(None, req.model, {}, row))
        else:
            def spec(a: float) -> dict:
                return {"type": "isolated", "amplitude_mm": a, "length_m": tr.length_m, "start_m": tr.start_m}
            lin = _run(req, v, spec(1.0), req.duration_s, ["linear"])
            if lin["failed"]:
                raise SimulationError(f"linear run on the isolated defect failed at {v} km/h: {lin['error']}")
            row.update(_search_row(req, v, spec, req.duration_s, lin["max_creepage"], lin["max_displacement_mm"],
                                   row))
        rows.append(row)
        if progress:
            progress((i + 1) / len(req.speeds_kmh))
    return rows


def _random_rows(req: DomainRequest, progress: Progress | None) -> list[dict]:
    tr = req.track
    assert isinstance(tr, RandomDomainTrack)
    from ..track.random import AMPLITUDE_TABLES, alignment_limit_mm

    rows, n, k = [], len(req.speeds_kmh) * len(tr.qualities), 0
    for q in tr.qualities:
        for v in req.speeds_kmh:
            spec = {"type": "random", "quality": q, "seed": tr.seed, "fade_in_m": tr.fade_in_m,
                    "amplitude_table": tr.amplitude_table}
            if tr.length_m is not None:
                spec["length_m"] = tr.length_m
            row: dict[str, Any] = {"speed_kmh": float(v), "quality": q, "seed": tr.seed,
                                   "amplitude_limit_mm": alignment_limit_mm(q, v, AMPLITUDE_TABLES[tr.amplitude_table]),
                                   "amplitude_table": tr.amplitude_table}
            re = _unstable(v, req.vehicle)
            lin = _run(req, v, spec, req.duration_s, ["linear"]) if re is None else {"failed": True}
            non = _run(req, v, spec, req.duration_s, ["nonlinear"])
            notes = []
            if re is not None:
                notes.append(f"the linear model is unstable at this speed (max Re lambda = {re:.4g} 1/s)")
            if non["failed"]:
                notes.append(f"the non-linear run failed and counts as invalid: {non['error']}")
            valid = (re is None and not non["failed"] and non["max_creepage"] < req.creepage_limit
                     and not non["flange_contact"])
            row.update({
                "linear_model_valid": bool(valid),
                "max_creepage": None if non["failed"] else float(non["max_creepage"]),
                "flange_contact": None if non["failed"] else bool(non["flange_contact"]),
                "max_displacement_mm": None if non["failed"] else float(non["max_displacement_mm"]),
                "max_creepage_linear": None if lin["failed"] else float(lin["max_creepage"]),
                "limited_by": (None if valid else "instability" if re is not None else "failure" if non["failed"]
                               else "creepage" if non["max_creepage"] >= req.creepage_limit else "flange"),
                "note": "; ".join(notes),
            })
            row.update(random_context(non.get("scenario"), non.get("result"), row))
            rows.append(row)
            k += 1
            if progress:
                progress(k / n)
    return rows


def domain(request: dict | DomainRequest, progress: Progress | None = None) -> dict[str, Any]:
    """Applicability domain of the linear model (see the module docstring).

    Parameters
    ----------
    request : dict or DomainRequest
        ``{"speeds_kmh": [...], "track": {"type": "harmonic", "frequencies_hz" | "wavelengths_m": [...]}
        | {"type": "isolated", "length_m": 10} | {"type": "random", "qualities": [...], "seed": 0},
        "creepage_limit": 0.0015, "max_amplitude_mm": 50, ...}``; unknown fields are errors.
    progress : callable, optional
        Called with the fraction of rows done.

    Returns
    -------
    dict
        ``{"rows": [...], "request": {...normalised}, "creepage_limit", "half_clearance_mm",
        "wall_time_s", "method"}``; rows as in the module docstring.
    """
    req = request if isinstance(request, DomainRequest) else DomainRequest.model_validate(request)
    t0 = time.perf_counter()
    if isinstance(req.track, HarmonicDomainTrack):
        rows = _harmonic_rows(req, progress)
    elif isinstance(req.track, IsolatedDomainTrack):
        rows = _isolated_rows(req, progress)
    else:
        rows = _random_rows(req, progress)
    P, _, _ = linear_system(req.speeds_kmh[0], req.vehicle)
    return {
        "rows": rows,
        "request": req.model_dump(mode="json"),
        "creepage_limit": req.creepage_limit,
        "half_clearance_mm": float(0.5 * P[SIGMA] * 1e3),
        "uic518": uic518_table(),
        "wall_time_s": time.perf_counter() - t0,
        "method": ("largest amplitude with max creepage < limit and |y_w - zeta| <= sigma/2 on the "
                   f"{req.model} model, bracketed from the linear estimate to max({req.rel_tol:g} a, "
                   f"{req.abs_tol_mm:g} mm); a failed run counts as invalid"
                   if not isinstance(req.track, RandomDomainTrack) else
                   "one run per quality and speed, judged on the non-linear model"),
    }


def estimate_wall_time_s(request: dict | DomainRequest) -> float:
    """A generous estimate of ``domain``'s wall time (for job timeouts), s."""
    req = request if isinstance(request, DomainRequest) else DomainRequest.model_validate(request)
    per_run = 0.05
    total = 5.0
    for v in req.speeds_kmh:
        factor = max(1.0, 100.0 / v)
        if isinstance(req.track, HarmonicDomainTrack):
            cases = req.track.frequencies_hz or [v / 3.6 / w for w in req.track.wavelengths_m or []]
            for f in cases:
                d = req.duration_s or harmonic_duration_s(f)
                # + 1: the limit amplitude runs again for its states (domain_context)
                total += (req.max_runs + 1) * (per_run + d / 50.0 * factor)
        elif isinstance(req.track, IsolatedDomainTrack):
            d = req.duration_s or isolated_duration_s(req.track.start_m, req.track.length_m, v / 3.6)
            total += (req.max_runs + 2) * (per_run + d / 50.0 * factor)  # the linear run, the states run
        else:
            d = req.duration_s or 60.0
            # the linear run, the non-linear run and its repeat for the states
            total += len(req.track.qualities) * (3 * per_run + 2 * d / 50.0 * factor + d / 500.0)
    return total


__all__ = ["domain", "DomainRequest", "largest_valid_amplitude", "estimate_wall_time_s"]
