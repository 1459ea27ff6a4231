"""Elasticities of the linear critical speed and of the carbody ride comfort to every vehicle parameter.

Elasticity: e_p = d ln y / d ln p = (p / y) dy/dp, so e_p = 0.1 means +1 % of p gives +0.1 % of y.

Critical speed (method: analytic eigenvalue derivative and the implicit function theorem)
--------------------------------------------------------------------------------------------
At the linear critical speed V_cr (``critical_speed.critical_speed``) the critical mode lambda has
Re lambda(p, V_cr(p)) = 0. With w, v its left and right eigenvectors (w^H A = lambda w^H, A v = lambda v),
first-order perturbation theory gives dlambda/dp = w^H (dA/dp) v / (w^H v) for a simple eigenvalue, and
the implicit function theorem gives

    dV_cr/dp = -(d Re lambda / dp) / (d Re lambda / dV).

dA/dp and dA/dV are central differences of the state matrix (``models.linear.state_space`` through
``models.params.pack``, so the contact constants derived from a parameter follow it), relative step
1e-5: A is a smooth function of each parameter (Kalker's coefficients are linear interpolation in the
ellipse ratio, smooth between table rows), the O(h^2) truncation is ~1e-10 relative and the round-off
~1e-16 / 1e-5 = 1e-11 relative. No eigenvalue problem is solved per parameter, so every parameter costs
two matrix builds (~1.5 ms each). The derivative holds while the critical mode is simple and stays the
first to cross: ``critical_mode_gap`` reports how far the next oscillatory mode is from the axis (for the
paper's vehicle the two bogies' hunting modes are 0.005 1/s apart, yet the derivatives agree with 1 %
central differences of the critical-speed search to 0.1 %, tests/test_sensitivity.py).

Ride comfort (method: exact spectral response of the linear model, central differences)
--------------------------------------------------------------------------------------------
The comfort index is the expected Wd-weighted r.m.s. lateral floor acceleration a_y^Wd (EN 12299's
continuous-comfort quantity: for a stationary input each 5 s r.m.s. value scatters about it) at the
reference point where it is largest for the nominal vehicle, and Sperling's Wz (energy form, as
``comfort.sperling_wz``) at the same point, on a QN1 random track at ``speed_kmh``. The track is the one
a scenario ``{"type": "random", "quality": "QN1", "seed": seed}`` runs on: its components sample the ORE
B176 low-level spectrum S(Omega) over 3-150 m, scaled by the K of eq. (61) for that seed. Instead of a
time-domain run, the exact response is integrated over the spectrum,

    a_rms^2 = K^2 int |W_d(f)|^2 |H(Omega)|^2 S(Omega) dOmega,  f = V Omega / (2 pi),

with H the acceleration per metre of alignment (as ``frequency_response``: (i omega I - A)^-1 B u with the
wheelset delays, evaluated in modal form) on a log grid of 800 wavenumbers (resolves the 0.46 Hz carbody mode, bandwidth
2 zeta f = 0.05 Hz, with ~10 points). The index is deterministic and smooth in every parameter, so its
derivative is a central difference with relative step 1e-3 (truncation ~1e-6, the spectral quadrature
is the same grid on both sides so its error cancels to first order). K does not depend on the vehicle,
so it cancels from the elasticity. Each parameter costs two spectral evaluations (~10 ms each).
The whole call takes about 2 s for the paper's vehicle on an idle core (about 200 builds of the state
matrix, the critical-speed search and 100 spectral evaluations), up to 4 s on a loaded one.

Profile contact geometries
--------------------------
With a profile ``contact_geometry`` the linear model runs on its contact table (linearised at its
amplitude, ``models.table_vehicle``): vehicle parameters are perturbed before the vehicle is put on the
table, the parameters the geometry gives have no row, and the geometry's track gauge, rail inclination,
flange-back spacing and wheel diameter get rows ``contact_geometry.<field>`` from tables rebuilt at
p +- h (``geometry_sensitivity``: the steps, why they are small, and the note a row gets where the
table's constants jump within the step).

Parameters with a zero nominal value
------------------------------------
``Q_w = 0`` means "(m_c + 2 m_b + 4 m_w) g / 8": its row is at that effective wheel load (the masses
held fixed). Any other parameter at zero (``k_phic``, ``h_b2``, ``h_ref`` or ``nu`` may be 0) has no
elasticity (d ln p is undefined there): its row gives ``null`` elasticities and the plain derivatives
``critical_speed_derivative`` (km/h per unit) and ``comfort_derivative`` (m/s^2 per unit), by a forward
difference (these parameters may not be negative) with step 1e-6 x the paper vehicle's value, and is
ranked after the parameters with an elasticity.
"""

from __future__ import annotations

import math
import time
from dataclasses import fields
from typing import Any

import numpy as np
import scipy.linalg

from raildyn_core.analysis.critical_speed import critical_speed
from raildyn_core.analysis.frequency_response import wheelset_positions
from raildyn_core.analysis.geometry_sensitivity import (
    GEOMETRY_UNITS,
    PREFIX,
    OnGeometry,
    describe_steps,
    one_sided_note,
)
from raildyn_core.analysis.modes import linearisation_of, resolve_vehicle, vehicle_on
from raildyn_core.models.linear import acceleration_rows, state_space
from raildyn_core.models.modal import REAL_TOL
from raildyn_core.models.params import pack
from raildyn_core.models.phasor import output_phasors
from raildyn_core.post.comfort import SPERLING_BAND_HZ, sperling_weighting_lateral, sperling_wz_of_mean_square, wd_gain
from raildyn_core.post.timeseries import POINTS
from raildyn_core.schema.contact_geometry import ContactGeometry
from raildyn_core.schema.scenario import MAX_SPEED_KMH, RandomTrack
from raildyn_core.simulation.linear_response import few_blas_threads
from raildyn_core.track import build_irregularity
from raildyn_core.track.random import DEFAULT_WAVELENGTH_BAND_M, RandomIrregularity
from raildyn_core.track.spectrum import QUALITY_SPECTRUM_LEVEL, ore_b176_alignment_psd
from raildyn_core.vehicle import DEFAULT_VEHICLE, UNITS, Vehicle

#: relative step of the central differences of the state matrix (see the module docstring)
MATRIX_REL_STEP = 1e-5
#: relative step of the central differences of the spectral comfort index
COMFORT_REL_STEP = 1e-3
#: step for a parameter at zero, relative to the paper vehicle's value (forward difference)
ZERO_REL_STEP = 1e-6
#: wavenumbers of the spectral comfort integral (log grid over the track's wavelength band)
N_WAVENUMBERS = 800
#: default speed of the comfort evaluation, km/h (the paper's higher QN1 case, below V_cr = 254 km/h)
DEFAULT_SPEED_KMH = 200.0
#: default duration of a random-track scenario, s (scenario.Scenario.resolved_duration_s): sets K
RANDOM_DURATION_S = 60.0

PARAMETERS = tuple(f.name for f in fields(Vehicle))


# ---------------------------------------------------------------- helpers


def _nominal(v: Vehicle, name: str) -> tuple[float, str]:
    """(value the derivative is taken at, note): Q_w = 0 stands for the derived wheel load."""
    if name == "Q_w" and v.Q_w == 0:
        return v.wheel_load, "Q_w = 0 means (m_c + 2 m_b + 4 m_w) g / 8: taken at that wheel load, masses fixed"
    return float(getattr(v, name)), ""


def _steps(v: Vehicle, name: str, p0: float, rel: float) -> tuple[list[float], float]:
    """Perturbed values and the divisor of the difference: central around p0, forward from zero."""
    if p0 != 0:
        h = rel * abs(p0)
        if h == 0 or p0 + h == p0 or p0 - h == p0:  # denormal values: the step vanishes in rounding
            raise ValueError(f"vehicle.{name} = {p0:g} is too small for a relative step of {rel:g}: give a "
                             "physical value or 0")
        return [p0 + h, p0 - h], 2 * h
    scale = abs(getattr(DEFAULT_VEHICLE, name)) or 1.0
    h = ZERO_REL_STEP * scale
    return [h, 0.0], h


def _A(v: Vehicle, speed_ms: float) -> np.ndarray:
    return state_space(pack(v, speed_ms))[0]


# ---------------------------------------------------------------- critical speed


def _critical_mode(A: np.ndarray) -> tuple[complex, np.ndarray, np.ndarray, float | None]:
    """(lambda, w, v, gap): the oscillatory eigenvalue with the largest real part (Im > 0 member), its left
    and right eigenvectors, and the distance (1/s) of the next other oscillatory mode's real part (None if
    there is no other)."""
    lam, wl, vr = scipy.linalg.eig(A, left=True, right=True)
    osc = np.flatnonzero((np.abs(lam.imag) > REAL_TOL * np.abs(lam)) & (lam.imag > 0))
    order = osc[np.argsort(-lam[osc].real)]
    k = order[0]
    gap = float(lam[k].real - lam[order[1]].real) if order.size > 1 else None
    return complex(lam[k]), wl[:, k], vr[:, k], gap


def _dre(w: np.ndarray, v: np.ndarray, dA: np.ndarray) -> float:
    return float((w.conj() @ dA @ v / (w.conj() @ v)).real)


def critical_speed_derivatives(vehicle: Vehicle, v_cr_kmh: float, on: OnGeometry | None = None) -> dict[str, Any]:
    """d V_cr / d p (km/h per unit) for every parameter, by the eigenvalue derivative (module docstring);
    with ``on`` (the vehicle on a profile geometry), of its parameters and the geometry's
    (``contact_geometry.<field>``, with a note where the one-sided differences disagree)."""
    on = on or OnGeometry(vehicle, None)
    V = v_cr_kmh / 3.6
    lam, w, vr, gap = _critical_mode(_A(vehicle, V))
    hV = MATRIX_REL_STEP * V
    dre_dV = _dre(w, vr, (_A(vehicle, V + hV) - _A(vehicle, V - hV)) / (2 * hV))  # 1/s per m/s
    if not dre_dV > 0:
        raise ValueError(f"the critical mode does not cross the axis at {v_cr_kmh:.3f} km/h "
                         f"(d Re lambda / dV = {dre_dV:.3g}): no derivative of the critical speed")
    out, notes = {}, {}
    for name in on.parameters(PARAMETERS):
        p0, _ = _nominal(vehicle, name)
        (pa, pb), div = _steps(vehicle, name, p0, MATRIX_REL_STEP)
        dA = (_A(on.with_vehicle(name, pa), V) - _A(on.with_vehicle(name, pb), V)) / div
        out[name] = -_dre(w, vr, dA) / dre_dV * 3.6  # km/h per unit
    if on.geometry_parameters():
        A0 = _A(vehicle, V)
        for name in on.geometry_parameters():
            va, vb, h = on.geometry_triple(name)
            Aa, Ab = _A(va, V), _A(vb, V)
            out[PREFIX + name] = -_dre(w, vr, (Aa - Ab) / (2 * h)) / dre_dV * 3.6
            notes[PREFIX + name] = one_sided_note(-_dre(w, vr, (Aa - A0) / h) / dre_dV * 3.6,
                                                  -_dre(w, vr, (A0 - Ab) / h) / dre_dV * 3.6, name)
    return {"derivatives": out, "notes": notes, "eigenvalue": lam, "d_re_lambda_d_speed": dre_dV / 3.6, "gap": gap}


# ---------------------------------------------------------------- comfort (spectral)


def _wavenumbers() -> np.ndarray:
    lo, hi = DEFAULT_WAVELENGTH_BAND_M
    return np.geomspace(2 * math.pi / hi, 2 * math.pi / lo, N_WAVENUMBERS)


def spectral_comfort(vehicle: Vehicle, speed_kmh: float, K: float, level: str = "low") -> dict[str, np.ndarray]:
    """Expected Wd-weighted r.m.s. acceleration (m/s^2) and Sperling Wz per reference point, exact spectral
    response of the linear model to the ORE B176 alignment spectrum of ``level`` scaled by K."""
    P = pack(vehicle, speed_kmh / 3.6)
    A, B = state_space(P)
    C, D = acceleration_rows(P, A, B)
    V = P.V
    Om = _wavenumbers()
    om = V * Om
    z = np.exp(1j * om[:, None] * wheelset_positions(P)[None, :] / V)  # per metre of alignment
    u = np.concatenate([z, 1j * om[:, None] * z], axis=1)  # (n, 8)
    H = output_phasors(A, B, C, u, om) + u @ D.T
    H2 = np.abs(H) ** 2  # (n, 3), (m/s^2 per m)^2
    S = K * K * ore_b176_alignment_psd(Om, level)
    f = om / (2 * math.pi)
    rms = np.sqrt(np.trapezoid(H2 * (wd_gain(f) ** 2 * S)[:, None], Om, axis=0))
    band = (f >= SPERLING_BAND_HZ[0]) & (f <= SPERLING_BAND_HZ[1])
    b2 = np.where(band, sperling_weighting_lateral(f) ** 2, 0.0)
    wz = sperling_wz_of_mean_square(np.trapezoid(H2 * (b2 * S)[:, None], Om, axis=0))
    return {"rms": rms, "wz": wz}


def qn1_scale(speed_kmh: float, seed: int) -> float:
    """K of eq. (61) of the QN1 track a default random scenario at this speed runs on."""
    spec = RandomTrack(type="random", quality="QN1", seed=seed)
    irr = build_irregularity(spec, speed_kmh / 3.6, RANDOM_DURATION_S)
    assert isinstance(irr, RandomIrregularity)
    return float(irr.K)


# ---------------------------------------------------------------- public


def sensitivity(vehicle: Vehicle | dict | None = None, speed_kmh: float = DEFAULT_SPEED_KMH, *,
                seed: int = 0, contact_geometry: ContactGeometry | dict | str | None = None) -> dict[str, Any]:
    """Elasticities of the linear critical speed and of the ride comfort to every vehicle parameter.

    Parameters
    ----------
    vehicle : Vehicle, dict of overrides, or None (the paper's vehicle)
    speed_kmh : float
        Speed of the ride-comfort evaluation on a QN1 track, km/h (below the critical speed).
    seed : int
        Seed of the QN1 track (sets only the scale K of the comfort values, not their elasticities).
    contact_geometry : "paper" / None (the paper's cone) or a profile geometry; on one the answer adds
        ``"linearisation"`` and the geometry's rows ``contact_geometry.<field>`` (module docstring)

    Returns
    -------
    dict
        ``{"critical_speed_kmh", "speed_kmh", "comfort": {...nominal values}, "rows": [{"parameter",
        "value", "unit", "critical_speed_elasticity", "critical_speed_derivative", "comfort_elasticity",
        "sperling_wz_elasticity", "comfort_derivative", "note"}, ...] (ranked by |critical-speed
        elasticity|), "comfort_ranking": [parameter, ...], "method", "wall_time_s", ...}``.
    """
    # small matrix products: BLAS threads only contend (4x slower on a loaded 2-core host, measured)
    with few_blas_threads():
        return _sensitivity(vehicle, speed_kmh, seed, contact_geometry)


def _sensitivity(vehicle: Vehicle | dict | None, speed_kmh: float, seed: int,
                 contact_geometry: ContactGeometry | dict | str | None) -> dict[str, Any]:
    t0 = time.perf_counter()
    speed_kmh = float(speed_kmh)
    if not (math.isfinite(speed_kmh) and 0 < speed_kmh <= MAX_SPEED_KMH):
        raise ValueError(f"speed_kmh: must be in (0, {MAX_SPEED_KMH}] km/h, got {speed_kmh}")
    v = vehicle_on(vehicle, contact_geometry)  # refuses the overrides a profile geometry replaces
    lg = getattr(v, "linearisation", None)
    on = OnGeometry(resolve_vehicle(vehicle), None if lg is None else _geometry(contact_geometry))
    names = on.parameters(PARAMETERS) + tuple(PREFIX + n for n in on.geometry_parameters())
    cs = critical_speed(v)
    v_cr = cs["critical_speed_kmh"]
    notes: list[str] = []
    cs_der: dict[str, float] = {}
    row_notes: dict[str, str] = {}
    gap = None
    if v_cr is None:
        notes.append(f"no linear critical speed: {cs['note']}; critical-speed elasticities are null")
    else:
        d = critical_speed_derivatives(v, v_cr, on)
        cs_der, gap, row_notes = d["derivatives"], d["gap"], d["notes"]

    comfort_ok = v_cr is None or speed_kmh < v_cr
    c_der: dict[str, tuple[float, float]] = {}
    comfort_doc: dict[str, Any] | None = None
    if not comfort_ok:
        notes.append(f"speed_kmh = {speed_kmh:g} km/h is at or above the critical speed {v_cr:.1f} km/h: the "
                     "linear model has no steady response there, comfort elasticities are null")
    else:
        K = qn1_scale(speed_kmh, seed)
        level = QUALITY_SPECTRUM_LEVEL["QN1"]
        base = spectral_comfort(v, speed_kmh, K, level)
        ip = int(np.argmax(base["rms"]))
        c0, w0 = float(base["rms"][ip]), float(base["wz"][ip])
        if w0 == 0:  # below 5.4 km/h even 3 m waves pass under 0.5 Hz, where Sperling's band starts
            notes.append(f"no track wave reaches Sperling's band ({SPERLING_BAND_HZ[0]:g}-{SPERLING_BAND_HZ[1]:g} "
                         f"Hz) at {speed_kmh:g} km/h: Wz = 0 and its elasticities are null")
        comfort_doc = {"point": POINTS[ip], "a_wd_rms_ms2": c0, "sperling_wz": w0,
                       "a_wd_rms_ms2_by_point": dict(zip(POINTS, map(float, base["rms"]), strict=True)),
                       "track": {"type": "random", "quality": "QN1", "seed": seed, "K": K}}
        for name in on.parameters(PARAMETERS):
            p0, _ = _nominal(v, name)
            (pa, pb), div = _steps(v, name, p0, COMFORT_REL_STEP)
            ra = spectral_comfort(on.with_vehicle(name, pa), speed_kmh, K, level)
            rb = spectral_comfort(on.with_vehicle(name, pb), speed_kmh, K, level)
            c_der[name] = (float(ra["rms"][ip] - rb["rms"][ip]) / div, float(ra["wz"][ip] - rb["wz"][ip]) / div)
        for name in on.geometry_parameters():
            va, vb, h = on.geometry_triple(name)  # the tables are cached (table_vehicle.linearise)
            ra, rb = spectral_comfort(va, speed_kmh, K, level), spectral_comfort(vb, speed_kmh, K, level)
            c_der[PREFIX + name] = (float(ra["rms"][ip] - rb["rms"][ip]) / (2 * h),
                                    float(ra["wz"][ip] - rb["wz"][ip]) / (2 * h))

    rows = []
    for name in names:
        geo = name.removeprefix(PREFIX) if name.startswith(PREFIX) else None
        p0, note = (on.geometry_value(geo), row_notes.get(name, "")) if geo else _nominal(v, name)
        row: dict[str, Any] = {"parameter": name, "value": p0,
                               "unit": GEOMETRY_UNITS[geo] if geo else UNITS.get(name, ""),
                               "critical_speed_elasticity": None, "critical_speed_derivative": None,
                               "comfort_elasticity": None, "sperling_wz_elasticity": None,
                               "comfort_derivative": None, "note": note}
        if name in cs_der:
            row["critical_speed_derivative"] = cs_der[name]
            if p0 != 0:
                row["critical_speed_elasticity"] = cs_der[name] * p0 / v_cr
        if name in c_der and comfort_doc is not None:  # c_der is filled with comfort_doc
            dc, dw = c_der[name]
            row["comfort_derivative"] = dc
            if p0 != 0 and comfort_doc["a_wd_rms_ms2"] > 0:
                row["comfort_elasticity"] = dc * p0 / comfort_doc["a_wd_rms_ms2"]
            if p0 != 0 and comfort_doc["sperling_wz"] > 0:
                row["sperling_wz_elasticity"] = dw * p0 / comfort_doc["sperling_wz"]
        if p0 == 0:
            row["note"] = ("zero nominal value: no elasticity; derivatives per unit by a forward difference "
                           f"of step {ZERO_REL_STEP:g} x the paper vehicle's value")
        rows.append(row)

    for row in rows:
        for key, val in row.items():
            if isinstance(val, float) and not math.isfinite(val):
                raise ValueError(f"vehicle: the {key} of {row['parameter']} is not finite ({val}): the linear "
                                 "model cannot be differentiated for these parameters")

    def rank(key: str):
        return lambda r: (r[key] is None, -abs(r[key] or 0.0))
    rows.sort(key=rank("critical_speed_elasticity"))
    comfort_ranking = [r["parameter"] for r in sorted(rows, key=rank("comfort_elasticity"))]
    lin = linearisation_of(v)
    return {
        **({"linearisation": lin} if lin is not None else {}),
        "critical_speed_kmh": v_cr,
        "critical_frequency_hz": cs.get("frequency_hz"),
        "critical_mode": cs.get("label"),
        "critical_mode_gap": gap,
        "speed_kmh": speed_kmh,
        "comfort": comfort_doc,
        "rows": rows,
        "comfort_ranking": comfort_ranking,
        "note": "; ".join(notes),
        "method": {
            "critical_speed": "analytic eigenvalue derivative w^H (dA/dp) v / w^H v of the critical mode and the "
                              "implicit function theorem dV/dp = -(d Re lambda/dp)/(d Re lambda/dV); dA/dp by "
                              f"central differences of the state matrix, relative step {MATRIX_REL_STEP:g}",
            "comfort": "exact spectral response of the linear model to the ORE B176 low-level (QN1) spectrum, "
                       f"3-150 m, scaled by the seeded track's K; {N_WAVENUMBERS} wavenumbers; central "
                       f"differences, relative step {COMFORT_REL_STEP:g}",
            "zero_values": "Q_w = 0 is taken at the derived wheel load; other zero parameters get derivatives, "
                           "no elasticity",
            **({"contact_geometry": describe_steps()} if lin is not None else {}),
        },
        "wall_time_s": time.perf_counter() - t0,
    }


def _geometry(spec: ContactGeometry | dict | str | None) -> ContactGeometry:
    return spec if isinstance(spec, ContactGeometry) else ContactGeometry.model_validate(spec)


__all__ = ["sensitivity", "critical_speed_derivatives", "spectral_comfort", "qn1_scale", "PARAMETERS"]
