"""Linear critical speed (bracketing root search on the least-damped eigenvalue), non-linear one (ramp).

The linear critical speed is the lowest speed at which an oscillatory eigenvalue of the linear model
crosses into the right half-plane. ``g(V) = max Re(lambda)`` over the oscillatory eigenvalues
(|Im lambda| > 1e-3 |lambda|, see ``models.modal.REAL_TOL``) is continuous in V; a scan from ``v_min_kmh``
in steps of at most ``scan_step_kmh`` finds the first interval on which it changes sign, and
``scipy.optimize.brentq`` solves g(V) = 0 inside it. The result is then checked on both sides: the
least damping ratio is evaluated ``check_offset_kmh`` below and above the root and must be positive
below and negative above (``sign_change_verified``).

Real eigenvalues that turn positive (a divergence, not a flutter) are reported separately as
``real_instability_kmh`` (the first scanned speed with one, or None).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator

from raildyn_core.analysis.modes import linearisation_of, resolve_vehicle, vehicle_on
from raildyn_core.models.linear import state_space
from raildyn_core.models.modal import describe
from raildyn_core.models.params import N_STATE, pack, wheelset_index
from raildyn_core.models.stability import eigensystem, first_crossing, oscillatory
from raildyn_core.request_base import Request
from raildyn_core.schema.contact_geometry import ContactGeometry
from raildyn_core.vehicle import Vehicle


class CriticalSpeedRequest(Request):
    """``raildyn critical-speed FILE``: the vehicle's overrides, the contact geometry, the non-linear ramp."""

    vehicle: dict[str, float] = Field(default_factory=dict, description="parameter overrides by symbol, SI units")
    contact_geometry: Literal["paper"] | ContactGeometry = Field(
        default="paper", description='"paper" (the constant cone) or a profile pair (docs/contact-geometry.md)')
    nonlinear: bool = Field(default=False, description="also the non-linear model's hunting: where it stops on a "
                                  "ramp down and where a small disturbance starts it (the hysteresis)")

    @field_validator("vehicle")
    @classmethod
    def _known(cls, v: dict[str, float]) -> dict[str, float]:
        from raildyn_core.vehicle import validate_overrides

        validate_overrides(v)
        return v

    def run(self) -> dict[str, Any]:
        return critical_speed(self.vehicle or None, include_nonlinear=self.nonlinear,
                              contact_geometry=self.contact_geometry)


def least_damped(vehicle: Vehicle | dict | None, speed_kmh: float) -> dict[str, Any]:
    """The oscillatory mode with the largest real part at a speed.

    Returns ``{"speed_kmh", "eigenvalue_re", "eigenvalue_im", "frequency_hz", "damping_ratio",
    "label", "max_real_part_real_modes"}``.
    """
    v = resolve_vehicle(vehicle)
    P, lam, vec = eigensystem(v, float(speed_kmh))
    osc = np.flatnonzero(oscillatory(lam))
    k = osc[np.argmax(lam[osc].real)]
    e = lam[k]
    real = lam[~oscillatory(lam)].real
    return {
        "speed_kmh": float(speed_kmh),
        "eigenvalue_re": float(e.real),
        "eigenvalue_im": float(abs(e.imag)),
        "frequency_hz": float(abs(e.imag) / (2 * np.pi)),
        "damping_ratio": float(-e.real / abs(e)),
        "label": describe(P, e, vec[:, k])["label"],
        "max_real_part_real_modes": float(real.max()) if real.size else None,
    }


def critical_speed(vehicle: Vehicle | dict | None = None, v_min_kmh: float = 20.0, v_max_kmh: float = 600.0,
                   *, scan_step_kmh: float = 10.0, xtol_kmh: float = 1e-3,
                   check_offset_kmh: float = 0.5, include_nonlinear: bool = False,
                   contact_geometry: ContactGeometry | dict | str | None = None) -> dict[str, Any]:
    """Lowest speed at which the least damping ratio of the linear model turns negative.

    Parameters
    ----------
    vehicle : Vehicle, dict of overrides, or None (the paper's vehicle)
    v_min_kmh, v_max_kmh : float
        Speed range searched, km/h.
    scan_step_kmh : float
        Largest step of the bracketing scan, km/h.
    xtol_kmh : float
        Absolute tolerance of the root, km/h.
    check_offset_kmh : float
        Offset of the two-sided check of the sign change, km/h.
    include_nonlinear : bool
        Also run :func:`nonlinear_critical_speed` (about a second) and report it under ``"nonlinear"``.
    contact_geometry : "paper" / None (the paper's cone) or a profile geometry; on one, the answer adds
        ``"linearisation"`` (the amplitude and constants of the linear model on its table)

    Returns
    -------
    dict
        ``{"critical_speed_kmh", "frequency_hz", "label", "bracket_kmh": [lo, hi], "eigenvalue_im",
        "below": {...least-damped mode at V - offset}, "above": {...at V + offset},
        "sign_change_verified", "real_instability_kmh", "note", "nonlinear" (if asked)}``.
        ``critical_speed_kmh`` is None
        when no oscillatory mode is unstable in the range (or already at ``v_min_kmh``: see ``note``).
    """
    v = vehicle_on(vehicle, contact_geometry)
    lin = linearisation_of(v)
    found = _critical_speed(v, v_min_kmh, v_max_kmh, scan_step_kmh=scan_step_kmh, xtol_kmh=xtol_kmh,
                            check_offset_kmh=check_offset_kmh, include_nonlinear=include_nonlinear)
    if lin is not None:
        found["linearisation"] = lin
    return found


def _critical_speed(v: Vehicle, v_min_kmh: float, v_max_kmh: float, *, scan_step_kmh: float, xtol_kmh: float,
                    check_offset_kmh: float, include_nonlinear: bool) -> dict[str, Any]:
    if include_nonlinear:
        both = _critical_speed(v, v_min_kmh, v_max_kmh, scan_step_kmh=scan_step_kmh, xtol_kmh=xtol_kmh,
                               check_offset_kmh=check_offset_kmh, include_nonlinear=False)
        both["nonlinear"] = nonlinear_critical_speed(v)
        return both
    found = first_crossing(v, v_min_kmh, v_max_kmh, scan_step_kmh=scan_step_kmh, xtol_kmh=xtol_kmh)
    out: dict[str, Any] = {"critical_speed_kmh": None, "frequency_hz": None, "label": None,
                           "bracket_kmh": None, "v_min_kmh": float(v_min_kmh), "v_max_kmh": float(v_max_kmh),
                           "real_instability_kmh": found.real_instability_kmh, "sign_change_verified": False,
                           "note": ""}
    if found.unstable_at_v_min:
        out["note"] = f"an oscillatory mode is already unstable at v_min_kmh = {v_min_kmh} km/h"
        out["least_damped_at_v_min"] = least_damped(v, float(v_min_kmh))
        return out
    if found.root_kmh is None or found.bracket_kmh is None:
        out["note"] = f"every oscillatory mode is damped up to v_max_kmh = {v_max_kmh} km/h"
        out["least_damped_at_v_max"] = least_damped(v, float(v_max_kmh))
        return out
    root, bracket = found.root_kmh, found.bracket_kmh
    at = least_damped(v, root)
    off = min(check_offset_kmh, 0.5 * (root - v_min_kmh)) if root > v_min_kmh else check_offset_kmh
    below, above = least_damped(v, root - off), least_damped(v, root + off)
    out.update({
        "critical_speed_kmh": float(root),
        "frequency_hz": at["frequency_hz"],
        "label": above["label"],
        "eigenvalue_im": at["eigenvalue_im"],
        "bracket_kmh": [bracket[0], bracket[1]],
        "below": below,
        "above": above,
        "sign_change_verified": bool(below["damping_ratio"] > 0 > above["damping_ratio"]),
        "note": f"brentq on max Re(lambda) of the oscillatory modes, xtol {xtol_kmh} km/h; least damping "
                f"checked at {root - off:.3f} and {root + off:.3f} km/h",
    })
    return out


# ---------------------------------------------------------------- non-linear critical speed


def _hunting_run(v: Vehicle, speed_kmh: float, x: np.ndarray, duration_s: float,
                 dt_out: float) -> tuple[np.ndarray, int]:
    """Integrate the non-linear model of v (on its contact geometry) on ideal track from state x (updated
    in place); y_w - zeta samples (4, n) m."""
    from raildyn_core.models.geometries import geometry_of
    from raildyn_core.simulation.integrate import choose_step
    from raildyn_core.simulation.rk4_driver import rk4_chunks

    P = pack(v, speed_kmh / 3.6)
    A, _ = state_space(P)
    P, T = geometry_of(v).nonlinear(v, P)
    h, n_sub = choose_step(A, P, dt_out, None, T=T)
    n = int(round(duration_s / dt_out))
    yrel = np.empty((4, n))
    for c in rk4_chunks(x, h, n_sub, n, dt_out, P, chunk=400, T=T):
        if c.status != 0:
            return yrel[:, :c.start], c.status
        yrel[:, c.samples] = c.yrel
    return yrel, 0


def _wheelsets_displaced(d_mm: float) -> np.ndarray:
    """The state at rest but for every wheelset displaced laterally by d_mm."""
    x = np.zeros(N_STATE)
    x[[wheelset_index(j) for j in range(4)]] = d_mm * 1e-3
    return x


def _cycle_frequency(y: np.ndarray, dt: float) -> float | None:
    s = np.signbit(y - y.mean())
    crossings = np.flatnonzero(s[1:] != s[:-1])
    if crossings.size < 3:
        return None
    return float((crossings.size - 1) / (2 * (crossings[-1] - crossings[0]) * dt))


def nonlinear_critical_speed(vehicle: Vehicle | dict | None = None, v_start_kmh: float | None = None,
                             v_stop_kmh: float = 60.0, step_kmh: float = 5.0, *, disturbance_mm: float = 5.0,
                             settle_s: float = 20.0, dwell_s: float = 8.0, max_dwell_s: float = 64.0,
                             dead_amplitude_mm: float = 0.02, onset: bool = True,
                             small_disturbance_mm: float = 0.01, onset_window_s: float = 12.0,
                             onset_tol_kmh: float = 1.0) -> dict[str, Any]:
    """Speed below which a large initial disturbance dies out: a decreasing-speed sweep (ramp method).

    The non-linear model runs on ideal track at ``v_start_kmh`` (default: the linear critical speed +
    40 km/h, capped at 400 km/h) from a lateral displacement of every wheelset by ``disturbance_mm``
    for ``settle_s``: a limit cycle (hunting) forms. The speed is then lowered by ``step_kmh`` and the
    state carried over (a staircase ramp). Each speed is held in blocks of ``dwell_s`` until the
    oscillation is

    - dead: the largest |y_w| over the last second is below ``dead_amplitude_mm``;
    - steady or growing: that amplitude changed by less than 5 % (or grew) over the block's second
      half: a limit cycle, hunting persists;
    - or ``max_dwell_s`` is used up while it still decays: counted as dying out (not a limit cycle).

    ``nonlinear_critical_speed_kmh`` is the lowest speed at which hunting persisted; ``bracket_kmh`` is
    [the first speed where it died out, that speed]. A run that fails (wheel lift, divergence) stops the
    sweep and is reported in ``note``.

    With ``onset=True`` the speed at which a small disturbance (``small_disturbance_mm``) starts to grow
    on the non-linear model is bracketed too (bisection to ``onset_tol_kmh``; growth judged over
    ``onset_window_s``): ``small_disturbance_onset_kmh``. It need not equal the linear critical speed:
    near rest, Polach's creep law is not Kalker's linear law (the coefficient C_ii of (28) depends on
    the direction of (nu_x, nu_y), and the static spin enters nu_c), so the non-linear model's
    small-amplitude dynamics are not those of the linear model. A ramp value below the onset means a
    large disturbance keeps hunting where small ones decay (subcritical bifurcation).

    Returns
    -------
    dict
        ``{"nonlinear_critical_speed_kmh", "bracket_kmh", "linear_critical_speed_kmh", "frequency_hz",
        "small_disturbance_onset_kmh", "onset_bracket_kmh", "sweep": [{"speed_kmh", "amplitude_mm",
        "state": "hunting"|"dead"|"decaying", "dwell_s", "frequency_hz"}], "note"}``.
    """
    from raildyn_core.simulation.integrate import failure_message

    v = resolve_vehicle(vehicle)
    lin = critical_speed(v, v_min_kmh=20.0, v_max_kmh=600.0)
    if v_start_kmh is None:
        base = lin["critical_speed_kmh"] if lin["critical_speed_kmh"] is not None else 360.0
        v_start_kmh = min(base + 40.0, 400.0)
    dt = 0.005
    n1 = int(round(1.0 / dt))
    x = _wheelsets_displaced(disturbance_mm)
    sweep: list[dict[str, Any]] = []
    out: dict[str, Any] = {"nonlinear_critical_speed_kmh": None, "bracket_kmh": None,
                           "linear_critical_speed_kmh": lin["critical_speed_kmh"], "frequency_hz": None,
                           "v_start_kmh": float(v_start_kmh), "sweep": sweep, "note": ""}
    speeds = np.arange(v_start_kmh, v_stop_kmh - 1e-9, -step_kmh)
    last_alive = None
    failed = False
    for i, s in enumerate(speeds):
        held, state, amp, freq = 0.0, "decaying", 0.0, None
        block = settle_s if i == 0 else dwell_s
        while True:
            y, st = _hunting_run(v, float(s), x, block, dt)
            held += block
            if st != 0:
                out["note"] = f"the non-linear run failed at {s:.1f} km/h: {failure_message(st, held)}"
                failed = True
                break
            amp = float(np.abs(y[:, -n1:]).max() * 1e3)
            half = y.shape[1] // 2
            prev = float(np.abs(y[:, half - n1:half]).max() * 1e3)
            if amp < dead_amplitude_mm:
                state = "dead"
                break
            if amp >= 0.95 * prev:
                state = "hunting"
                freq = _cycle_frequency(y[0, half:], dt)
                break
            if held >= max_dwell_s:
                break
            block = dwell_s
        if failed:
            break
        sweep.append({"speed_kmh": float(s), "amplitude_mm": amp, "state": state, "dwell_s": held,
                      "frequency_hz": freq})
        if state != "hunting":
            if last_alive is None:
                out["note"] = (f"no limit cycle at the start speed {s:.1f} km/h: the disturbance died out; "
                               "start higher")
            else:
                out["bracket_kmh"] = [float(s), last_alive["speed_kmh"]]
                out["nonlinear_critical_speed_kmh"] = last_alive["speed_kmh"]
                out["frequency_hz"] = last_alive["frequency_hz"]
                out["note"] = (f"staircase ramp from {v_start_kmh:.1f} km/h in steps of {step_kmh} km/h after a "
                               f"{disturbance_mm} mm wheelset disturbance; hunting stops between "
                               f"{s:.1f} and {last_alive['speed_kmh']:.1f} km/h")
            break
        last_alive = sweep[-1]
    else:
        out["note"] = f"hunting persisted down to {v_stop_kmh} km/h"
    if onset and out["bracket_kmh"] is not None:
        out.update(_small_disturbance_onset(v, out["bracket_kmh"][0], float(v_start_kmh), small_disturbance_mm,
                                            onset_window_s, onset_tol_kmh, dt))
    return out


def _grows(v: Vehicle, speed_kmh: float, d_mm: float, window_s: float, dt: float) -> bool | None:
    x = _wheelsets_displaced(d_mm)
    y, st = _hunting_run(v, speed_kmh, x, window_s, dt)
    if st != 0:
        return None
    n1 = int(round(1.0 / dt))
    half = y.shape[1] // 2
    last = np.abs(y[:, -n1:]).max()
    # growing over the window's second half, or already grown far beyond the disturbance (limit cycle)
    return bool(last > np.abs(y[:, half - n1:half]).max() or last > 3.0 * d_mm * 1e-3)


#: Above the ramp's start, the small-disturbance onset is looked for in these steps up to this speed, km/h.
ONSET_STEP_KMH = 50.0
ONSET_MAX_KMH = 500.0


def _small_disturbance_onset(v: Vehicle, lo: float, hi: float, d_mm: float, window_s: float, tol: float,
                             dt: float) -> dict[str, Any]:
    """Bracket the lowest speed at which a small disturbance grows on the non-linear model."""
    if _grows(v, lo, d_mm, window_s, dt):
        return {"small_disturbance_onset_kmh": None, "onset_bracket_kmh": None,
                "onset_note": f"a {d_mm} mm disturbance already grows at {lo:.1f} km/h"}
    # on profiles a small disturbance may decay far above the ramp's start (a subcritical loop): look
    # higher, in steps, before giving up
    while _grows(v, hi, d_mm, window_s, dt) is False:
        if hi >= ONSET_MAX_KMH:
            return {"small_disturbance_onset_kmh": None, "onset_bracket_kmh": None,
                    "onset_note": f"a {d_mm} mm disturbance still decays at {hi:.1f} km/h"}
        lo, hi = hi, min(hi + ONSET_STEP_KMH, ONSET_MAX_KMH)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        g = _grows(v, mid, d_mm, window_s, dt)
        if g is None or g:
            hi = mid
        else:
            lo = mid
    return {"small_disturbance_onset_kmh": 0.5 * (lo + hi), "onset_bracket_kmh": [lo, hi],
            "onset_note": f"a {d_mm} mm wheelset disturbance decays at {lo:.1f} km/h and grows at {hi:.1f} km/h "
                          f"(judged over {window_s} s)"}


__all__ = ["CriticalSpeedRequest", "critical_speed", "eigensystem", "least_damped", "nonlinear_critical_speed"]
