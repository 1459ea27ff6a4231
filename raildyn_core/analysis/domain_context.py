"""The applicability domain in physical terms: what the vehicle does at the limit, and what real tracks hold.

Each domain row (``domain.py``) is given, at its limit amplitude (the largest valid one, on the model the
search judged), from that run:

``carbody_acceleration_at_limit_ms2``, ``carbody_acceleration_point``
    The largest |lateral floor acceleration| over the evaluation window, at the reference point where it
    is largest (``critical_point`` of the run: centre, above the front or the rear bogie), m/s^2.
``secondary_stroke_at_limit_mm``
    The largest relative lateral displacement of the secondary suspension, carbody point above the bogie
    minus bogie top, y_c + h_c phi_c +- a_c alpha_c - (y_bi - h_b2 phi_bi) (the spring deflection of
    eqs. (1)-(5), ``models.suspension``), over both bogies and the evaluation window, mm. It is derived
    from the states, so the limit amplitude is run once more with the states kept (one run per row).
``displacement_mm_at_limit`` and ``creepage_at_limit``
    max |y_w - zeta| and the largest creepage there (``domain.py``); ``limited_by`` says which criterion
    bounds the amplitude: ``creepage`` or ``flange`` (|y_w - zeta| reaching sigma / 2).

And the comparison with the UIC 518 alignment limits at the row's speed (``track.random``:
``UIC518_ALIGNMENT_LIMITS_MM``, the leaflet's QN1 / QN2 maximum mean-to-peak alignment of isolated defects
in the 3-25 m band, per speed band): ``uic518_qn1_limit_mm``, ``uic518_qn2_limit_mm``, ``valid_for_qn1``,
``valid_for_qn2`` (the limit amplitude is at or above the track-quality limit: every alignment defect of
this shape that a track of that quality may contain keeps the linear model valid), ``in_uic518_band``
(the wavelength lies in the leaflet's 3-25 m band; outside it the comparison is indicative only) and a
sentence, ``uic518_verdict``. Random-track rows are judged at their own amplitude (``amplitude_limit_mm``,
the paper's 4 / 6 mm, or the leaflet's limit with ``"amplitude_table": "uic518"``): ``covers_uic518_limit``
says whether that amplitude reaches the leaflet's limit for the row's quality, ``uic518_verdict`` what
the row then says about tracks of that quality (one seed is one sample of them).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from raildyn_core.errors import SimulationError
from raildyn_core.models.params import N_STATE, Params
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.integrate import choose_step, foh_discretisation, linear_run
from raildyn_core.simulation.linear_response import linear_step
from raildyn_core.simulation.rk4_driver import checked_chunks, default_chunk
from raildyn_core.simulation.simulate import evaluation_start, excitation, initial_state, prepare
from raildyn_core.track.spectrum import UIC518_ALIGNMENT_LIMITS_MM, alignment_limit_mm

#: UIC 518 judges alignment in the D1 band, 3-25 m (the comment on UIC518_ALIGNMENT_LIMITS_MM)
UIC518_BAND_M = (3.0, 25.0)


def secondary_stroke_m(P: Params, X: np.ndarray) -> np.ndarray:
    """Secondary lateral deflection of the front and rear bogie, shape (2, n), m, from states X (38, n)
    (real states, or complex phasors of a harmonic steady state: then the deflection's phasors)."""
    out = np.empty((2, X.shape[1]), dtype=np.result_type(X.dtype, np.float64))
    for i, s in enumerate((1.0, -1.0)):  # front bogie at +a_c (models.suspension)
        k = 3 + 3 * i
        out[i] = X[0] + P.h_c * X[1] + s * P.a_c * X[2] - (X[k] - P.h_b2 * X[k + 1])
    return out


def _states(scenario: Scenario, model: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, X (38, n)) of one model's run of the scenario, from the start state and with the step rules of
    ``simulate`` (the non-linear RK4 step of ``integrate.choose_step``; the linear model's exact
    discretisation with steps of at most ``linear_response.LINEAR_MAX_STEP_S``), keeping the states that the
    runs of ``simulate`` reduce to their outputs."""
    setup = prepare(scenario)
    x = initial_state(setup)
    n, dt = setup.n_out, setup.dt_out
    X = np.empty((N_STATE, n))
    if model != "linear":
        h, n_sub = choose_step(setup.A, setup.P, dt, scenario.step_s, T=setup.T)
        for c in checked_chunks(x, h, n_sub, n, dt, setup.P, lambda t: excitation(setup, t), setup.T,
                                scenario.step_s is None):  # simulate's checks of the automatic step
            c.raise_on_failure(dt)
            X[:, c.samples] = c.state
        return np.arange(n) * dt, X
    h, n_sub = linear_step(dt)
    Phi, G0, G1 = foh_discretisation(setup.A, setup.B, h)
    chunk = default_chunk(n_sub)
    for s0 in range(0, n, chunk):
        m = min(chunk, n - s0)
        t = (s0 + np.arange(m * n_sub + 1) / n_sub) * dt
        z, zd, _ = excitation(setup, t)
        U = np.vstack([z, zd])
        Xc = np.empty((N_STATE, m))
        st, k = linear_run(x, Phi, np.ascontiguousarray(G0 @ U[:, :-1] + G1 @ U[:, 1:]), n_sub, m, Xc)
        if st != 0:
            raise SimulationError(f"linear model produced a non-finite state near t = {(s0 + k) * dt:.3f} s")
        X[:, s0:s0 + m] = Xc
    return np.arange(n) * dt, X


def secondary_stroke_max_mm(scenario: Scenario, model: str) -> float:
    """Largest |secondary lateral deflection| over both bogies and the evaluation window, mm."""
    t, X = _states(scenario, model)
    P = prepare(scenario).P
    w = t >= evaluation_start(scenario) - 1e-12
    return float(np.abs(secondary_stroke_m(P, X[:, w])).max() * 1e3)


def run_summary(result: Any, model: str) -> dict[str, Any]:
    """Carbody floor acceleration at the critical point of one model's run (a ``Result``)."""
    m = result.models[model]
    return {"carbody_acceleration_max_ms2": float(m.acceleration[m.critical_point].max),
            "carbody_acceleration_point": m.critical_point}


def uic518_limits(speed_kmh: float) -> dict[str, float]:
    return {q: alignment_limit_mm(q, speed_kmh, UIC518_ALIGNMENT_LIMITS_MM) for q in ("QN1", "QN2")}


def limit_context(scenario: Scenario | None, model: str, lo: dict[str, Any], row: dict[str, Any]) -> dict[str, Any]:
    """The physical quantities at the limit amplitude and the UIC 518 comparison of a harmonic / isolated row.

    ``scenario`` is the run at the limit amplitude (None when that amplitude is 0); ``lo`` the search's record
    there; ``row`` the row so far (speed, wavelength, limit amplitude, limited_by).
    """
    out: dict[str, Any] = {"carbody_acceleration_at_limit_ms2": lo.get("carbody_acceleration_max_ms2"),
                           "carbody_acceleration_point": lo.get("carbody_acceleration_point"),
                           "secondary_stroke_at_limit_mm": None}
    if scenario is not None:
        try:
            out["secondary_stroke_at_limit_mm"] = secondary_stroke_max_mm(scenario, model)
        except SimulationError as exc:  # it ran in the search: a failure now would be a surprise, say so
            out["secondary_stroke_note"] = f"the run at the limit failed when repeated for its states: {exc}"
    elif row.get("limited_by") != "instability":
        out.update(carbody_acceleration_at_limit_ms2=0.0, secondary_stroke_at_limit_mm=0.0)
    out.update(uic518_comparison(row))
    return out


def uic518_comparison(row: dict[str, Any]) -> dict[str, Any]:
    v, a = row["speed_kmh"], row.get("max_valid_amplitude_mm") or 0.0
    lim = uic518_limits(v)
    lam = row.get("wavelength_m")
    in_band = bool(lam is not None and UIC518_BAND_M[0] <= lam <= UIC518_BAND_M[1])
    unstable = row.get("limited_by") == "instability"
    ok = {q: bool(not unstable and a >= lim[q]) for q in lim}
    shape = (f"an isolated defect of length {row['length_m']:g} m" if row.get("length_m") is not None
             else f"a harmonic alignment of wavelength {lam:.3g} m")
    if unstable:
        verdict = "above the linear critical speed: the linear model is valid for no track"
    elif ok["QN2"]:
        verdict = (f"limit {a:.3g} mm >= the UIC 518 QN2 limit {lim['QN2']:g} mm at {v:g} km/h: the linear model "
                   f"holds for {shape} up to the worst a QN1 or QN2 track may contain")
    elif ok["QN1"]:
        verdict = (f"limit {a:.3g} mm >= the UIC 518 QN1 limit {lim['QN1']:g} mm but < QN2 {lim['QN2']:g} mm at "
                   f"{v:g} km/h: valid on QN1 track for {shape}, not on every QN2 track")
    else:
        verdict = (f"limit {a:.3g} mm < the UIC 518 QN1 limit {lim['QN1']:g} mm at {v:g} km/h: even a QN1 track "
                   f"may hold {shape} beyond the linear model's domain")
    if not unstable and not in_band:
        verdict += " (the leaflet judges 3-25 m; outside that band the comparison is indicative)"
    return {"uic518_qn1_limit_mm": lim["QN1"], "uic518_qn2_limit_mm": lim["QN2"],
            "valid_for_qn1": ok["QN1"], "valid_for_qn2": ok["QN2"], "in_uic518_band": in_band,
            "uic518_verdict": verdict}


def random_context(scenario: Scenario | None, result: Any | None, row: dict[str, Any]) -> dict[str, Any]:
    """The same quantities for a random-track row, on its non-linear run at the row's amplitude."""
    lim = uic518_limits(row["speed_kmh"])[row["quality"]]
    covers = bool(row["amplitude_limit_mm"] >= lim - 1e-12)
    q, v, a = row["quality"], row["speed_kmh"], row["amplitude_limit_mm"]
    if not covers:
        verdict = (f"run at {a:g} mm, below the UIC 518 {q} limit {lim:g} mm at {v:g} km/h: says nothing about "
                   f"the worst {q} track (use amplitude_table 'uic518')")
    elif row.get("linear_model_valid"):
        verdict = (f"valid on this {q} sample scaled to the UIC 518 limit {lim:g} mm at {v:g} km/h (one seed: "
                   "repeat with other seeds before relying on it for every such track)")
    else:
        verdict = f"not valid on a {q} track at the UIC 518 limit {lim:g} mm at {v:g} km/h"
    out: dict[str, Any] = {"carbody_acceleration_ms2": None, "carbody_acceleration_point": None,
                           "secondary_stroke_mm": None, "uic518_limit_mm": lim, "covers_uic518_limit": covers,
                           "uic518_verdict": verdict}
    if result is not None and scenario is not None:
        s = run_summary(result, "nonlinear")
        out.update(carbody_acceleration_ms2=s["carbody_acceleration_max_ms2"],
                   carbody_acceleration_point=s["carbody_acceleration_point"])
        out["secondary_stroke_mm"] = secondary_stroke_max_mm(scenario, "nonlinear")
    return out


def uic518_table() -> dict[str, Any]:
    return {"limits_mm_by_speed_band": {f"<= {k:g} km/h": v for k, v in sorted(UIC518_ALIGNMENT_LIMITS_MM.items())},
            "band_m": list(UIC518_BAND_M),
            "source": "UIC Code 518, track geometric quality QN1 / QN2: maximum mean-to-peak alignment of "
                      "isolated defects, 3-25 m; above 300 km/h the last band"}


__all__ = ["limit_context", "random_context", "secondary_stroke_m", "secondary_stroke_max_mm", "uic518_comparison",
           "uic518_table", "run_summary"]
