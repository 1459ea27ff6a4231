"""Automatic fidelity, ``"models": ["auto"]``: the linear model where it is valid, the non-linear one
where it may not be.

The linear model is valid while the non-linear run's creepage stays below the creepage limit and no
wheelset uses up half the flange clearance sigma (``results.validity``). ``auto`` runs the linear model,
predicts that verdict from the linear run alone, and runs the non-linear model when the prediction
says the linear result may be invalid, or when the scenario lies outside the region the prediction
was calibrated on (``outside_region``).

The predictor (docs/safety-and-fidelity.md#automatic-fidelity-models-auto)
------------------------------------------------------------------------
The linear model does not know the friction coefficient: Kalker's forces (39)-(41) grow without bound
with the creepage. Polach's law, eq. (17) without spin, is

    T / (mu N) = phi(kappa) = (2 / pi) (kappa / (1 + kappa^2) + arctan kappa),
    kappa = G pi a b c11,22 nu / (4 mu N),

whose slope at kappa = 0 is Kalker's: mu N phi(kappa) ~ G a b c nu for small creepage. Per contact and
sample, the linear run's own creep force T_lin = |(T_x, T_y)| (Kalker at the static load, spin
included) against mu N gives its **adhesion use** u = T_lin / (mu N), N the linear run's wheel load
(load transfer (47) included, so the unloaded wheel counts). Where the creep force the wheelset needs
is set by the rest of the vehicle (inertia, suspension), the non-linear wheelset must develop the
same force with Polach's law: phi(kappa_nl) = u, and its creepage is that of the linear run times

    R(u) = kappa_nl / kappa_lin = (4 / pi) phi^-1(u) / u,

1 at u = 0, growing with u (1.12 at u = 0.5, 1.31 at 0.7, 1.9 at 0.9) and without bound as u -> 1
(the law saturates: no creepage delivers mu N). At low friction the same linear creepage means a
larger u, hence a larger non-linear creepage: the friction dependence the linear model lacks. The
**predicted non-linear creepage** is max over contacts and the evaluation window of c_lin R(u). Load
transfer, the flange and the wheelset's own dynamics (a wheelset partly guided by the geometry, whose
creepage is kinematic) make the real ratio differ from R: the margins below cover that, calibrated
on a sweep. The rule, all on the linear run's evaluation window (that of the verdict):

    keep the linear result  iff  the scenario lies inside the calibrated region
                            and  max u                           <  ADHESION_LIMIT
                            and  CREEPAGE_MARGIN * max c_lin R(u) <  creepage_limit
                            and  DISPLACEMENT_MARGIN * max |y_w - zeta|_lin  <  sigma / 2

Calibration (bench/auto_fidelity_sweep.py): random draws over the region (``random_case``), both
models each; each margin is the largest ratio non-linear / predicted of its indicator over the cases
where that indicator matters (the non-linear value at least half its smallest threshold, no failure),
times 1.1 and rounded up; ADHESION_LIMIT the adhesion use beyond which the ratio could no longer be
bounded. The script prints the table and fails on any miss; ``tests/test_fidelity.py`` repeats the
check on cases drawn with another seed (the slow test).

When ``auto`` runs the non-linear model it runs both (the linear run is cheap and the comparison is
informative) and ``fidelity.used`` names the non-linear one. A speed above the linear critical speed
(the linear run is refused) goes straight to the non-linear model.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from raildyn_core.errors import SimulationError
from raildyn_core.post.spectra import window_indices
from raildyn_core.schema.scenario import Fidelity, HarmonicTrack, IsolatedTrack, MeasuredTrack, RandomTrack, Scenario

if TYPE_CHECKING:
    from raildyn_core.post.timeseries import TimeSeries
    from raildyn_core.simulation.simulate import Simulation

# ------------------------------------------------------------------ the calibrated region
#: friction coefficients swept (dry rail 0.4-0.5 down to wet leaves ~0.1)
MU_RANGE = (0.1, 0.5)
#: lowest speed swept, km/h; the highest is SPEED_MAX_FRACTION of the linear critical speed
SPEED_MIN_KMH = 30.0
SPEED_MAX_FRACTION = 0.95
#: harmonic wavelength and isolated-defect length swept, m (the carbody modes 0.46-1.21 Hz lie in it
#: from 30 km/h up)
WAVELENGTH_RANGE_M = (10.0, 200.0)
#: random tracks: the band's shortest wavelength swept from 3 to 10 m, its longest from 100 to 200 m
RANDOM_BAND_RANGE_M = (3.0, 200.0)
#: largest amplitude (harmonic, isolated), zeta_adm (random, "paper" scaling) or peak |zeta| (measured)
#: swept, mm: beyond flange contact everywhere in the region
MAX_AMPLITUDE_MM = {"harmonic": 40.0, "isolated": 40.0, "random": 20.0, "measured": 20.0}
#: creepage limits the verdicts were checked at (the sweep re-judges every case at each)
CREEPAGE_LIMIT_RANGE = (0.001, 0.003)
#: shortest simulated time swept, s (the evaluation window rules of scenario/simulate apply)
MIN_DURATION_S = 2.0
#: output rates swept, Hz (half the draws at the default 200): a lower rate samples the peaks of both
#: models more coarsely
RATE_RANGE_HZ = (50.0, 400.0)
REGION = ("paper vehicle with mu 0.1-0.5 (no other override), 30 km/h to 0.95 V_cr, harmonic wavelengths "
          "and isolated lengths 10-200 m, random bands within 3-200 m, amplitudes up to 40 mm (random and "
          "measured 20 mm), creepage_limit 0.001-0.003, duration >= 2 s, sample_rate_hz 50-400, default "
          "step and evaluation window; a measured record's wavelengths are not checked")

# ------------------------------------------------------------------ the margins
#: Calibrated by ``bench/auto_fidelity_sweep.py --calibrate`` (1014 cases, seed 101; see ``calibrate`` there
#: and docs/safety-and-fidelity.md#automatic-fidelity-models-auto). Below u = 0.7 the non-linear creepage
#: reached at most 1.172 times the predicted one (136 cases with a non-linear creepage of at least 5e-4;
#: against the linear creepage itself the ratio reached 1.45 there): 1.1 x 1.172 rounded up to 0.05.
CREEPAGE_MARGIN = 1.30
#: Same cases: the non-linear |y_w - zeta| reached at most 1.158 times the linear one (125 cases with at
#: least 3 mm): 1.1 x 1.158 rounded up to 0.05.
DISPLACEMENT_MARGIN = 1.30
#: Largest adhesion use of a kept linear result: no adhesion limit up to 1.0 gave a miss; 0.7 is the
#: smallest that keeps 98 % of the most any limit keeps (626 against 632 confirmed-valid cases), which keeps
#: the rule off the steep part of R(u) (R(0.7) = 1.31, R(0.9) = 1.9) where the sweep is thin.
ADHESION_LIMIT = 0.70
#: adhesion use at which R(u) is evaluated for a saturated contact (R(0.99) = 4.34): see ``indicators``
U_CLIP = 0.99


# ------------------------------------------------------------------ Polach's curve
def polach_phi(kappa: np.ndarray | float) -> np.ndarray:
    """phi(kappa) = (2 / pi) (kappa / (1 + kappa^2) + arctan kappa): Polach's T / (mu N) without spin (17)."""
    k = np.asarray(kappa, dtype=float)
    return 2.0 / math.pi * (k / (1.0 + k * k) + np.arctan(k))


# phi is increasing (phi' = (4 / pi) / (1 + kappa^2)^2 > 0): its inverse by interpolation on a table
_KAPPA = np.concatenate([[0.0], np.geomspace(1e-6, 1e4, 4000)])
_PHI = polach_phi(_KAPPA)


def creepage_ratio(u: np.ndarray | float) -> np.ndarray:
    """R(u) = (4 / pi) phi^-1(u) / u: non-linear over linear creepage at the same creep force, u = T / (mu N)
    (1 at u = 0; inf at u >= 1, where Polach's law cannot deliver the force)."""
    u = np.asarray(u, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = 4.0 / math.pi * np.interp(u, _PHI, _KAPPA) / u
    r = np.where(u < 1e-6, 1.0, r)
    return np.where(u >= _PHI[-1], np.inf, r)


# ------------------------------------------------------------------ the linear run's indicators
def kalker_forces(ts: TimeSeries, P: Any) -> np.ndarray:
    """|T| (8, n), N: the linear run's creep force per contact, Kalker (39)-(41) at the static load as the
    linear model applies it (``models.linear``, ``safety._linear_forces``), rebuilt from its creepage
    rows: T_x = -Q_w chi_x nu_x, T_y = -Q_w (chi_y nu_y + chi_s r_w nu_s), with the spin
    nu_s = alpha_w' / V - eps_w d / (e_w r_w) -+ gamma_w / r_w (the linearised (25)) and alpha_w' / V
    recovered from nu_x1 - nu_x2 = -2 (gamma_e d / r_w + e_w alpha_w' / V) (19)."""
    from raildyn_core.models.linear import kalker_constants

    nu = ts.creepage_components
    if nu is None:
        raise ValueError("kalker_forces needs a linear run's time series (creepage_components)")
    chi_x, chi_y, chi_s = kalker_constants(P)
    r, e = P.r_w, P.e_w
    out = np.empty((8, nu.shape[1]))
    tx, base, ty = (np.empty(nu.shape[1]) for _ in range(3))
    for j in range(4):
        nx1, nx2, ny = nu[3 * j], nu[3 * j + 1], nu[3 * j + 2]
        # chi_s r s_dyn with s_dyn = alpha_w' / V - eps_w d / (e_w r_w), d in mm, alpha_w' / V from (19):
        # a linear combination of nu_x1 - nu_x2 and d, then chi_y nu_y added; in place (no temporaries)
        np.subtract(nx1, nx2, out=base)
        base *= -0.5 * chi_s * r / e
        base += (-chi_s * r * 1e-3 * (P.gamma_e / (r * e) + P.eps_w / (e * r))) * ts.y_rel_mm[j]
        base += chi_y * ny
        for k, (nx, sign) in enumerate(((nx1, -1.0), (nx2, 1.0))):
            np.multiply(nx, chi_x, out=tx)
            np.add(base, sign * chi_s * P.gamma_w, out=ty)
            row = out[2 * j + k]
            np.hypot(tx, ty, out=row)
            row *= P.Q_w
    return out


def indicators(ts: TimeSeries, P: Any, start_s: float, creepage_limit: float) -> dict[str, float]:
    """The linear run's indicators over the evaluation window from ``start_s`` (see the module docstring)."""
    w = window_indices(ts.t_s, start_s)
    u = kalker_forces(ts, P)[:, w]
    if ts.wheel_q_n is not None:  # the linear run's loads, load transfer included; a lifted wheel: 1 % Q_w
        u /= np.maximum(ts.wheel_q_n[:, w], 0.01 * P.Q_w)
        u *= 1.0 / P.mu
    else:
        u *= 1.0 / (P.mu * P.Q_w)
    c = ts.creepage[:, w]
    c_max, u_max = float(c.max()), float(u.max())
    # max of c R(u), R evaluated only where it can matter: R >= 1 and increasing, so a sample with
    # c R(u_max) < c_max cannot beat the sample of c_max (the interpolation was 60 % of the predictor's
    # cost on a 300 s run). R is unbounded at u >= 1 (saturation): clipped at U_CLIP so that the
    # indicator stays finite (JSON has no infinity); any u beyond ADHESION_LIMIT < U_CLIP is refused anyway
    r_hi = float(creepage_ratio(min(u_max, U_CLIP)))
    cand = c * r_hi >= c_max
    p_max = float((c[cand] * creepage_ratio(np.minimum(u[cand], U_CLIP))).max())
    y = float(np.abs(ts.y_rel_mm[:, w]).max())
    half_mm = 0.5 * P.sigma * 1e3
    return {"creepage": c_max, "adhesion_use": u_max, "predicted_creepage": p_max,
            "creepage_limit": creepage_limit, "displacement_mm": y, "half_clearance_mm": half_mm,
            "adhesion_ratio": u_max / ADHESION_LIMIT,
            "creepage_ratio": CREEPAGE_MARGIN * p_max / creepage_limit,
            "displacement_ratio": DISPLACEMENT_MARGIN * y / half_mm}


def decide(ind: dict[str, float]) -> tuple[bool, str]:
    """(keep the linear result, reason) from ``indicators``."""
    over = []
    if ind["adhesion_ratio"] >= 1.0:
        over.append(f"its creep forces use {ind['adhesion_use']:.2f} of the adhesion mu N, at or beyond "
                    f"{ADHESION_LIMIT:g} where Polach's law saturates")
    if ind["creepage_ratio"] >= 1.0:
        over.append(f"its max creepage {ind['creepage']:.3g}, scaled by Polach's curve to "
                    f"{ind['predicted_creepage']:.3g}, times the margin {CREEPAGE_MARGIN:g} reaches the limit "
                    f"{ind['creepage_limit']:g}")
    if ind["displacement_ratio"] >= 1.0:
        over.append(f"its max |y_w - zeta| {ind['displacement_mm']:.2f} mm times the margin "
                    f"{DISPLACEMENT_MARGIN:g} reaches half the clearance, {ind['half_clearance_mm']:.1f} mm")
    if over:
        return False, "the linear result may be invalid: " + "; ".join(over)
    return True, (f"the linear result is valid with margin: adhesion use {ind['adhesion_use']:.2f} "
                  f"(< {ADHESION_LIMIT:g}), max creepage {ind['creepage']:.3g}, non-linear predicted "
                  f"{ind['predicted_creepage']:.3g} (x {CREEPAGE_MARGIN:g} < {ind['creepage_limit']:g}), "
                  f"max |y_w - zeta| {ind['displacement_mm']:.2f} mm (x {DISPLACEMENT_MARGIN:g} < "
                  f"{ind['half_clearance_mm']:.1f} mm)")


# ------------------------------------------------------------------ the region
@lru_cache(maxsize=1)
def default_critical_speed_kmh() -> float:
    """The paper vehicle's linear critical speed (it does not depend on mu: the linear model lacks it)."""
    from raildyn_core.models.stability import first_crossing
    from raildyn_core.vehicle import DEFAULT_VEHICLE

    # the range and tolerances of analysis.critical_speed's defaults: the same root
    v = first_crossing(DEFAULT_VEHICLE, 20.0, 600.0).root_kmh
    return float(v) if v is not None else math.inf


def outside_region(scenario: Scenario) -> list[str]:
    """Why the scenario lies outside the calibrated region ``REGION``; empty when inside."""
    why = []
    other = sorted(k for k in scenario.vehicle if k != "mu")
    if other:
        why.append(f"vehicle overrides {', '.join(other)} (calibrated on the paper vehicle, mu only)")
    mu = scenario.vehicle.get("mu", 0.36)
    if not MU_RANGE[0] <= mu <= MU_RANGE[1]:
        why.append(f"mu = {mu:g} outside {MU_RANGE[0]:g}-{MU_RANGE[1]:g}")
    v_hi = SPEED_MAX_FRACTION * default_critical_speed_kmh()
    if not SPEED_MIN_KMH <= scenario.speed_kmh <= v_hi:
        why.append(f"speed {scenario.speed_kmh:g} km/h outside {SPEED_MIN_KMH:g}-{v_hi:.0f} km/h "
                   f"(0.95 V_cr)")
    t = scenario.track
    lo, hi = WAVELENGTH_RANGE_M
    amp: float
    if isinstance(t, HarmonicTrack):
        lam = t.wavelength_at(scenario.speed_ms)
        if not lo <= lam <= hi:
            why.append(f"wavelength {lam:.3g} m outside {lo:g}-{hi:g} m")
        amp = t.amplitude_mm
    elif isinstance(t, IsolatedTrack):
        if not lo <= t.length_m <= hi:
            why.append(f"defect length {t.length_m:g} m outside {lo:g}-{hi:g} m")
        amp = t.amplitude_mm
    elif isinstance(t, RandomTrack):
        b_lo, b_hi = t.wavelength_band_m
        if b_lo < RANDOM_BAND_RANGE_M[0] or b_hi > RANDOM_BAND_RANGE_M[1] or b_lo > 10.0 or b_hi < 100.0:
            why.append(f"wavelength band [{b_lo:g}, {b_hi:g}] m not within the swept bands (shortest 3-10 m, "
                       f"longest 100-200 m)")
        amp = (t.amplitude_limit_mm or 0.0) if t.scaling == "paper" else 0.0
    else:
        assert isinstance(t, MeasuredTrack)
        amp = max(abs(z) for z in t.zeta_mm)
    if amp > MAX_AMPLITUDE_MM[t.type]:
        why.append(f"amplitude {amp:g} mm above the {MAX_AMPLITUDE_MM[t.type]:g} mm swept for {t.type} tracks")
    if not CREEPAGE_LIMIT_RANGE[0] <= scenario.creepage_limit <= CREEPAGE_LIMIT_RANGE[1]:
        why.append(f"creepage_limit {scenario.creepage_limit:g} outside {CREEPAGE_LIMIT_RANGE[0]:g}-"
                   f"{CREEPAGE_LIMIT_RANGE[1]:g}")
    if scenario.resolved_duration_s() < MIN_DURATION_S:
        why.append(f"duration {scenario.resolved_duration_s():g} s below {MIN_DURATION_S:g} s")
    if not RATE_RANGE_HZ[0] <= scenario.sample_rate_hz <= RATE_RANGE_HZ[1]:
        why.append(f"sample_rate_hz {scenario.sample_rate_hz:g} outside {RATE_RANGE_HZ[0]:g}-{RATE_RANGE_HZ[1]:g}")
    if scenario.step_s is not None:
        why.append("step_s set (calibrated with the default step)")
    if scenario.evaluation_start_s is not None:
        why.append("evaluation_start_s set (calibrated on the default window)")
    return why


def linear_params(scenario: Scenario) -> Any:
    """The packed parameters of the scenario's vehicle at its speed (``models.params.pack``)."""
    from raildyn_core.models.params import pack
    from raildyn_core.vehicle import DEFAULT_VEHICLE, contact_constants

    v = DEFAULT_VEHICLE.with_overrides(scenario.vehicle)
    return pack(v, scenario.speed_ms, contact_constants(v))


def predict_run(scenario: Scenario, lin: Simulation) -> tuple[bool, str, dict[str, float]]:
    """(keep the linear result, reason, indicators) from a finished linear run of the scenario: what
    ``auto`` decides (the sweep and the tests call this same function)."""
    ind = indicators(lin.timeseries["linear"], linear_params(scenario), lin.result.evaluation_window_s[0],
                     scenario.creepage_limit)
    outside = outside_region(scenario)
    if outside:
        return False, ("outside the region the prediction was calibrated on (" + "; ".join(outside)
                       + "): the non-linear model decides"), ind
    keep, reason = decide(ind)
    return keep, reason, ind


def simulate_auto(scenario: Scenario, simulate: Callable[..., Simulation],
                  progress: Callable[[float], None] | None = None) -> Simulation:
    """``simulate`` for ``"models": ["auto"]``: see the module docstring. ``simulate`` is
    ``raildyn_core.simulation.simulate.simulate``, passed in so that this module does not import it back."""

    def part(lo: float, hi: float) -> Callable[[float], None] | None:
        return (lambda f: progress(lo + (hi - lo) * f)) if progress else None

    outside = outside_region(scenario)
    region = {"region": REGION, "in_region": not outside}
    try:
        lin = simulate(scenario.model_copy(update={"models": ["linear"]}), part(0.0, 0.1))
    except SimulationError as e:
        if "unstable" not in str(e):
            raise
        sim = simulate(scenario.model_copy(update={"models": ["nonlinear"]}), part(0.1, 1.0))
        sim.result.fidelity = Fidelity(used="nonlinear", reason=f"the linear run was refused: {e}", **region)
        return sim
    keep, reason, ind = predict_run(scenario, lin)
    if keep:
        lin.result.fidelity = Fidelity(used="linear", reason=reason, predicted=ind, **region)
        if progress:
            progress(1.0)
        return lin
    sim = simulate(scenario.model_copy(update={"models": ["linear", "nonlinear"]}), part(0.1, 1.0))
    sim.result.fidelity = Fidelity(used="nonlinear", reason=reason, predicted=ind, **region)
    return sim


# ------------------------------------------------------------------ random cases over the region
def _measured(rng: np.random.Generator, speed_ms: float, duration_s: float, peak_mm: float) -> dict:
    """A stand-in for a measured record: white noise smoothed over 5-60 m (a moving average, which keeps
    wavelengths above about its width), scaled to the peak."""
    length = speed_ms * duration_s + 60.0
    x = np.arange(0.0, length, 0.5)
    width = int(rng.uniform(10, 120))  # samples of 0.5 m
    z = np.convolve(rng.normal(size=x.size + width), np.ones(width) / width, mode="same")[:x.size]
    z *= peak_mm / np.abs(z).max()
    return {"type": "measured", "x_m": x.round(3).tolist(), "zeta_mm": z.round(4).tolist()}


#: the paper's three carbody modes, Hz (Table 4's frequencies): half the harmonic draws sit near one
CARBODY_MODES_HZ = (0.46, 0.78, 1.21)


def random_case(rng: np.random.Generator) -> dict:
    """One scenario (dict, without ``models``) drawn over the calibrated region: mu, speed and track type
    uniform, amplitudes log-uniform up to beyond flange contact, half the harmonic wavelengths near a
    carbody mode's resonance V / f."""
    v_hi = SPEED_MAX_FRACTION * default_critical_speed_kmh()
    mu = float(rng.uniform(*MU_RANGE))
    v = float(rng.uniform(SPEED_MIN_KMH, v_hi))
    kind = ("harmonic", "isolated", "random", "measured")[int(rng.integers(4))]
    lo, hi = WAVELENGTH_RANGE_M
    case: dict[str, Any] = {"speed_kmh": round(v, 2), "vehicle": {"mu": round(mu, 4)}}
    if rng.random() < 0.5:
        case["sample_rate_hz"] = round(math.exp(rng.uniform(math.log(RATE_RANGE_HZ[0]), math.log(RATE_RANGE_HZ[1]))), 1)
    if kind == "harmonic":
        lam = 0.0
        if rng.random() < 0.5:
            lam = v / 3.6 / (CARBODY_MODES_HZ[int(rng.integers(3))] * rng.uniform(0.93, 1.07))
        if not lo <= lam <= hi:
            lam = math.exp(rng.uniform(math.log(lo), math.log(hi)))
        amp = math.exp(rng.uniform(math.log(0.3), math.log(MAX_AMPLITUDE_MM[kind])))
        case["track"] = {"type": "harmonic", "amplitude_mm": round(amp, 3), "wavelength_m": round(lam, 3)}
        case["duration_s"] = round(float(rng.uniform(MIN_DURATION_S, 20.0)), 2)
    elif kind == "isolated":
        amp = math.exp(rng.uniform(math.log(0.5), math.log(MAX_AMPLITUDE_MM[kind])))
        length = math.exp(rng.uniform(math.log(lo), math.log(hi)))
        case["track"] = {"type": "isolated", "amplitude_mm": round(amp, 3), "length_m": round(length, 2)}
    elif kind == "random":
        track: dict[str, Any] = {"type": "random", "quality": ("QN1", "QN2")[int(rng.integers(2))],
                                 "seed": int(rng.integers(1000)),
                                 "wavelength_band_m": [round(float(rng.uniform(3.0, 10.0)), 2),
                                                       round(float(rng.uniform(100.0, 200.0)), 1)]}
        if rng.random() < 0.2:
            track["scaling"] = "spectrum"
        else:
            track["amplitude_limit_mm"] = round(math.exp(rng.uniform(math.log(1.0), math.log(20.0))), 3)
        case["track"] = track
        case["duration_s"] = round(float(rng.uniform(MIN_DURATION_S, 20.0)), 2)
    else:
        dur = float(rng.uniform(MIN_DURATION_S, 20.0))
        peak = math.exp(rng.uniform(math.log(1.0), math.log(MAX_AMPLITUDE_MM[kind])))
        case["track"] = _measured(rng, v / 3.6, dur, peak)
        case["duration_s"] = round(dur, 2)
    return case
