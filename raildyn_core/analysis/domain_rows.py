"""The rows of an applicability-domain analysis: one per speed and case (``domain.py`` describes them).

Each row's runs are scenarios built by ``row_scenario`` from the track cases below; ``planned_runs`` lists
the same scenarios with how often each may run, for the wall-time estimate.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from pydantic import ValidationError

from raildyn_core.analysis.domain_context import limit_context, random_context, run_summary
from raildyn_core.analysis.domain_schema import (
    DomainRequest,
    HarmonicDomainTrack,
    IsolatedDomainTrack,
    RandomDomainTrack,
    harmonic_duration_s,
)
from raildyn_core.analysis.domain_search import largest_valid_amplitude, limited_by
from raildyn_core.analysis.frequency_response import harmonic_response
from raildyn_core.analysis.modes import linear_system, vehicle_on
from raildyn_core.errors import SimulationError
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate
from raildyn_core.vehicle import Vehicle
from raildyn_core.verdict import invalid_reasons, linear_model_valid

Progress = Callable[[float], None]


# ---------------------------------------------------------------- the runs of a row


def request_vehicle(req: DomainRequest) -> Vehicle:
    """The linear model's vehicle of the request: on its contact geometry (the paper's cone, or the table
    linearised at its amplitude), as every run of the rows sees it."""
    return vehicle_on(req.vehicle or None, req.contact_geometry)


def geometry_context(v: Vehicle) -> dict[str, Any]:
    """What each row says of the geometry: where its linear model was linearised (nothing on the cone)."""
    lg = getattr(v, "linearisation", None)
    return {} if lg is None else {"linearisation_amplitude_mm": lg.amplitude_mm}


def row_scenario(req: DomainRequest, speed_kmh: float, track: dict, duration_s: float | None,
                 models: list[str]) -> Scenario:
    return Scenario.model_validate({"speed_kmh": speed_kmh, "track": track, "models": models, "vehicle": req.vehicle,
                                    "duration_s": duration_s, "creepage_limit": req.creepage_limit,
                                    "contact_geometry": req.contact_geometry})


def _harmonic_cases(tr: HarmonicDomainTrack) -> list[float]:
    cases = tr.frequencies_hz if tr.frequencies_hz is not None else tr.wavelengths_m
    assert cases is not None  # the request's validator asks for exactly one of the two
    return cases


def _harmonic_case(tr: HarmonicDomainTrack, V: float, c: float) -> tuple[float, dict[str, Any]]:
    """(frequency at speed V, the track without its amplitude) of one listed frequency or wavelength c."""
    if tr.frequencies_hz is not None:
        return c, {"type": "harmonic", "frequency_hz": c}
    return V / c, {"type": "harmonic", "wavelength_m": c}


def _isolated_spec(tr: IsolatedDomainTrack, a: float) -> dict[str, Any]:
    return {"type": "isolated", "amplitude_mm": a, "length_m": tr.length_m, "start_m": tr.start_m}


def _random_spec(tr: RandomDomainTrack, quality: str) -> dict[str, Any]:
    spec: dict[str, Any] = {"type": "random", "quality": quality, "seed": tr.seed, "fade_in_m": tr.fade_in_m,
                            "amplitude_table": tr.amplitude_table}
    if tr.length_m is not None:
        spec["length_m"] = tr.length_m
    return spec


def planned_runs(req: DomainRequest, strict: bool = False) -> list[tuple[Scenario, int]]:
    """Each row's scenario and how often it runs at most: a searched row ``max_runs`` times and once more
    for its states at the limit (``domain_context``), an isolated row also the linear run at 1 mm, a random
    row the linear run, the non-linear one and that again for its states. The amplitude changes neither
    the steps nor the samples of a run, so one scenario at 1 mm stands for every run of the search;
    supercritical rows count as searched (an upper bound). A run the scenario schema refuses (too many
    samples) is left out: it fails at once and ends the analysis; with ``strict`` its ValidationError is
    raised instead (the service refuses such a request at admission)."""
    tr = req.track
    out: list[tuple[Scenario, int]] = []

    def add(v: float, track: dict, duration_s: float | None, models: list[str], n: int) -> None:
        try:
            out.append((row_scenario(req, v, track, duration_s, models), n))
        except ValidationError:
            if strict:
                raise

    for v in req.speeds_kmh:
        if isinstance(tr, HarmonicDomainTrack):
            for c in _harmonic_cases(tr):
                f, spec = _harmonic_case(tr, v / 3.6, c)
                dur = req.duration_s or harmonic_duration_s(f)
                add(v, {**spec, "amplitude_mm": 1.0}, dur, [req.model], req.max_runs + 1)
        elif isinstance(tr, IsolatedDomainTrack):
            add(v, _isolated_spec(tr, 1.0), req.duration_s, [req.model], req.max_runs + 1)
            add(v, _isolated_spec(tr, 1.0), req.duration_s, ["linear"], 1)
        else:
            for q in tr.qualities:
                add(v, _random_spec(tr, q), req.duration_s, ["linear"], 1)
                add(v, _random_spec(tr, q), req.duration_s, ["nonlinear"], 2)
    return out


def _run(req: DomainRequest, speed_kmh: float, track: dict, duration_s: float | None,
         models: list[str]) -> dict[str, Any]:
    """Run one scenario; summary of the judged model: creepage, displacement, flange, failure."""
    sc = row_scenario(req, speed_kmh, track, duration_s, models)
    try:
        res = simulate(sc).result
    except SimulationError as exc:
        return {"failed": True, "error": str(exc)}
    m = res.models[models[-1]]
    out = {"failed": False, "max_creepage": m.creepage.max, "flange_contact": m.flange_contact,
           "max_displacement_mm": max(m.max_lateral_displacement_mm), "result": res, "scenario": sc,
           **run_summary(res, models[-1])}
    return out



def _search_row(req: DomainRequest, speed_kmh: float, make_track: Callable[[float], dict],
                duration_s: float | None, c1: float, y1_mm: float, base: dict[str, Any]) -> dict[str, Any]:
    """Common part of a harmonic or isolated row (``base``: its speed and case): linear estimate, search,
    verdict, and the quantities at the limit (``domain_context``)."""
    P, _, _ = linear_system(speed_kmh, request_vehicle(req))
    half = 0.5 * P.sigma * 1e3  # on a table: its flange contact onset (table_vehicle.on_geometry)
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
        "limited_by": limited_by(s, req.creepage_limit, half),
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


def _unstable(speed_kmh: float, vehicle: Vehicle) -> float | None:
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


def harmonic_rows(req: DomainRequest, progress: Progress | None) -> list[dict]:
    tr = req.track
    assert isinstance(tr, HarmonicDomainTrack)
    cases = _harmonic_cases(tr)
    rows, n, k = [], len(req.speeds_kmh) * len(cases), 0
    veh = request_vehicle(req)
    for v in req.speeds_kmh:
        V = v / 3.6
        re = _unstable(v, veh)
        P, A, B = linear_system(v, veh)
        for c in cases:
            f, spec = _harmonic_case(tr, V, c)
            row: dict[str, Any] = {"speed_kmh": float(v), "frequency_hz": float(f), "wavelength_m": float(V / f),
                                   **geometry_context(veh)}
            if re is not None:
                row.update(_unstable_row(req, re))
                row.update(limit_context(None, req.model, {}, row))
            else:
                fr = harmonic_response(P, A, B, f)
                c1 = float(fr["creepage"].max())
                y1 = float(fr["displacement_m"].max() * 1e3)
                def track_at(a: float, spec: dict[str, Any] = spec) -> dict[str, Any]:
                    return {**spec, "amplitude_mm": a}

                dur = req.duration_s or harmonic_duration_s(f)
                row.update(_search_row(req, v, track_at, dur, c1, y1, row))
            rows.append(row)
            k += 1
            if progress:
                progress(k / n)
    return rows


def isolated_rows(req: DomainRequest, progress: Progress | None) -> list[dict]:
    tr = req.track
    assert isinstance(tr, IsolatedDomainTrack)
    rows = []
    veh = request_vehicle(req)
    for i, v in enumerate(req.speeds_kmh):
        V = v / 3.6
        row: dict[str, Any] = {"speed_kmh": float(v), "length_m": tr.length_m, "frequency_hz": V / tr.length_m,
                               "wavelength_m": tr.length_m, **geometry_context(veh)}
        re = _unstable(v, veh)
        if re is not None:
            row.update(_unstable_row(req, re))
            row.update(limit_context(None, req.model, {}, row))
        else:
            def spec(a: float) -> dict:
                return _isolated_spec(tr, a)

            lin = _run(req, v, spec(1.0), req.duration_s, ["linear"])
            if lin["failed"]:
                raise SimulationError(f"linear run on the isolated defect failed at {v} km/h: {lin['error']}")
            row.update(_search_row(req, v, spec, req.duration_s, lin["max_creepage"], lin["max_displacement_mm"],
                                   row))
        rows.append(row)
        if progress:
            progress((i + 1) / len(req.speeds_kmh))
    return rows


def random_rows(req: DomainRequest, progress: Progress | None) -> list[dict]:
    tr = req.track
    assert isinstance(tr, RandomDomainTrack)
    from raildyn_core.track.spectrum import AMPLITUDE_TABLES, alignment_limit_mm

    rows, n, k = [], len(req.speeds_kmh) * len(tr.qualities), 0
    veh = request_vehicle(req)
    for q in tr.qualities:
        for v in req.speeds_kmh:
            spec = _random_spec(tr, q)
            row: dict[str, Any] = {"speed_kmh": float(v), "quality": q, "seed": tr.seed,
                                   "amplitude_limit_mm": alignment_limit_mm(q, v, AMPLITUDE_TABLES[tr.amplitude_table]),
                                   "amplitude_table": tr.amplitude_table, **geometry_context(veh)}
            re = _unstable(v, veh)
            lin = _run(req, v, spec, req.duration_s, ["linear"]) if re is None else {"failed": True}
            non = _run(req, v, spec, req.duration_s, ["nonlinear"])
            notes = []
            if re is not None:
                notes.append(f"the linear model is unstable at this speed (max Re lambda = {re:.4g} 1/s)")
            if non["failed"]:
                notes.append(f"the non-linear run failed and counts as invalid: {non['error']}")
            # unstable linear model or failed non-linear run: invalid; otherwise the one rule
            why = (["instability"] if re is not None else ["failure"] if non["failed"]
                   else invalid_reasons(non["max_creepage"], req.creepage_limit, non["flange_contact"]))
            valid = (re is None and not non["failed"]
                     and linear_model_valid(non["max_creepage"], req.creepage_limit, non["flange_contact"]))
            row.update({
                "linear_model_valid": bool(valid),
                "max_creepage": None if non["failed"] else float(non["max_creepage"]),
                "flange_contact": None if non["failed"] else bool(non["flange_contact"]),
                "max_displacement_mm": None if non["failed"] else float(non["max_displacement_mm"]),
                "max_creepage_linear": None if lin["failed"] else float(lin["max_creepage"]),
                "limited_by": why[0] if why else None,
                "note": "; ".join(notes),
            })
            row.update(random_context(non.get("scenario"), non.get("result"), row))
            rows.append(row)
            k += 1
            if progress:
                progress(k / n)
    return rows


__all__ = ["harmonic_rows", "isolated_rows", "random_rows", "planned_runs", "row_scenario", "request_vehicle",
           "Progress"]
