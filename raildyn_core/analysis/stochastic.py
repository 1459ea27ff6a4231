"""Exact stationary response of the linear model to a random alignment (ORE B176 PSD), in the frequency domain.

What it computes
----------------
The random track of a scenario (``RandomTrack``) is, with ``"scaling": "spectrum"``, a sample of a
stationary Gaussian process zeta(s) whose one-sided PSD is the ORE B176 alignment spectrum S(Omega)
(m^2/(rad/m)) over the wavelength band [lambda_min, lambda_max] and zero outside it. At speed V the
wheelset j (x_j ahead of the vehicle centre) sees zeta(V t + x_j): the four inputs are one signal with
delays, so their cross-spectra are S e^{i omega (x_j - x_k) / V}. The linear model maps the harmonic
zeta = Re(e^{i omega t}) at the centre to a phasor G_r(omega) of every output r, delays included
(``frequency_response.steady_states``, the exact steady state (i omega I - A)^-1 B u). Hence, with
omega = V Omega:

- variance: sigma_r^2 = K^2 int S(Omega) |G_r(V Omega)|^2 dOmega over the band;
- one-sided PSD in time: S_r(f) = K^2 S(2 pi f / V) |G_r(2 pi f)|^2 2 pi / V, per Hz;
- spectral moment m2 (for Rice): int omega^2 S |G_r|^2 dOmega, the variance of dr/dt.

The integral is a trapezoidal sum on a log-spaced grid of Omega refined around every lightly damped
eigenvalue of A inside the band (``grid``), so a resonance as narrow as its half-power width is resolved.

Outputs (the reference points and contacts are the time domain's)
- ``acceleration_rms``: carbody lateral acceleration at centre / front / rear, m/s^2.
- ``creepage_rms``: per contact, sqrt(E[nu_x^2] + E[nu_y^2]), the RMS of the creepage magnitude
  sqrt(nu_x^2 + nu_y^2) (eq. 55, no spin), which is exactly what a time-domain run's RMS of its
  creepage series estimates; ``creepage_components_rms`` gives nu_x and nu_y apart.
- ``displacement_rms_mm``: RMS of y_w - zeta per wheelset (for a zero-mean process the RMS of
  |y_w - zeta| is the same number).
- ``comfort``: the EN 12299 Wd-weighted RMS, sqrt(int |Wd(f)|^2 S_a(f) df) with the analog Wd of
  ``comfort.wd_gain`` (the expected value of every 5 s continuous-comfort value C_Cy of a stationary run;
  the 95th percentile over 5 s windows needs their spread and is not given), and Sperling's Wz by the
  ``"energy"`` rule of ``comfort.sperling_wz``, (2 x 10^4 int_{0.5-30 Hz} B(f)^2 S_a df)^0.15.
- ``psd``: acceleration PSD at the three points on a log frequency grid, with the modes in the band.

Scaling
-------
``"spectrum"``: K = 1. ``"paper"``: each time-domain realisation is scaled by K = zeta_adm / max|zeta|
(eq. 61), which depends on the seed. The spectral method then uses K = zeta_adm sqrt(E[1/peak^2]),
the root-mean-square of eq. (61)'s factor, because the ensemble mean of a squared RMS is linear in K^2.
E[1/peak^2] is a Monte Carlo mean over ``K_SEEDS`` seeds of the very generator of ``track.random`` at
unit level for the band, length and fade-in (cached per those; the level only scales it), for tracks up
to ``K_MC_MAX_LENGTH_M``. The Gaussian extreme-value estimate E[max|zeta|] ~ sigma (sqrt(2 ln N) +
0.5772 / sqrt(2 ln N)), N the expected zero crossings over the length, is reported beside it and used
for longer tracks.

Validity (Rice)
---------------
The project's rule (``results.linear_model_valid``) is "creepage below the limit AND no flange
contact". On a random track both are events over the whole run, and the verdict is a probability:

    P(valid) = P(no contact's creepage magnitude reaches the limit a, and no wheelset's |y_w - zeta|
               reaches sigma / 2, over the run time T = L / V),

and ``linear_model_valid`` is P(valid) >= ``confidence`` (0.95 by default; a request field, 0 < c < 1).

Each part from Rice's formula. For a zero-mean Gaussian X with mean square m0 and derivative mean
square m2 the expected number of out-crossings of |X| = a (up through +a and down through -a) over T is
N = (T / pi) sqrt(m2 / m0) exp(-a^2 / (2 m0)). For each contact the creepage magnitude
sqrt(nu_x^2 + nu_y^2) is treated as a scalar Gaussian of m0 = E[nu_x^2] + E[nu_y^2] and
m2 = E[nu_x'^2] + E[nu_y'^2]; for each wheelset X = y_w - zeta is Gaussian exactly, level sigma / 2.

The combination (``results.stochastic_verdict``): the crossings of each family are taken as Poisson,
P(none) = exp(-N), with N summed over the 8 contacts (N_c) and the 4 wheelsets (N_f), and the two
families as independent, P(valid) = exp(-N_c) exp(-N_f). This errs toward "not valid":

- treating correlated contacts, wheelsets and the two families as independent can only lower P(valid)
  for a Gaussian response: each event "every |X_i(t)| <= a_i" (t on any grid; for the creepage
  magnitude a disc in (nu_x, nu_y)) is a symmetric convex set, and the Gaussian correlation inequality
  (T. Royen, 2014, Far East J. Theor. Stat. 48: P(K and L) >= P(K) P(L)) bounds the joint probability
  from below by the product. So P(valid) <= 1 - P(flange contact) and <= 1 - P(creepage exceedance);
- a Gaussian of the magnitude's whole mean square m0 has a heavier tail than the magnitude itself (its
  larger principal variance is <= m0): over-predicted creepage crossings (measured against seeded
  time-domain runs in docs/random-tracks.md);
- not conservative: the Poisson form (crossings of a narrow-band response come in clusters, which
  makes it conservative in practice) and the omitted chance of starting above the level (the
  Gaussian tail 2 Q(a / sqrt(m0)), small next to N at the levels that matter over a run of T).
"""

from __future__ import annotations

import math
import time
from functools import lru_cache
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, model_validator
from pydantic_core import PydanticCustomError

from raildyn_core.analysis.frequency_response import creepage_components, steady_states
from raildyn_core.analysis.modes import linear_system, linearisation_of, vehicle_on
from raildyn_core.errors import SimulationError
from raildyn_core.models.linear import acceleration_rows
from raildyn_core.models.modal import vehicle_modes
from raildyn_core.models.params import WHEELSET_LATERAL
from raildyn_core.post.comfort import SPERLING_BAND_HZ, sperling_weighting_lateral, sperling_wz_of_mean_square, wd_gain
from raildyn_core.post.timeseries import CONTACT_LABELS, POINTS
from raildyn_core.schema.scenario import RandomTrack, Scenario
from raildyn_core.track import random as rt
from raildyn_core.track import spectrum
from raildyn_core.verdict import stochastic_verdict

#: log-spaced base grid points over the band (the band spans a factor 50 by default: 0.2 % spacing)
N_BASE = 2000
#: points added around each lightly damped mode, spread over +-MODE_SPAN half-power widths
N_MODE = 241
MODE_SPAN = 12.0
#: modes with damping ratio above this are smooth enough for the base grid
MODE_REFINE_DAMPING = 0.3
#: points of the reported PSD
N_PSD = 400
#: seeds of the Monte Carlo mean of eq. (61)'s factor K for "paper" scaling
K_SEEDS = 32
#: longest track for that Monte Carlo (32 generator builds take about 0.2 s at 4.5 km on an idle core and
#: grow with the length); beyond it the Gaussian extreme-value estimate is used. The two agree within 1 %
#: at 2-4.5 km and 3 % at 1 km (the Monte Carlo's own standard error is 1.7 %; zeta_adm / E[max] is below
#: sqrt(E[1 / max^2]) by Jensen's inequality, about 1 %)
K_MC_MAX_LENGTH_M = 5000.0
EULER_GAMMA = 0.5772156649015329  # Euler-Mascheroni constant (Gumbel mean)
#: default confidence of the stochastic verdict: valid when P(valid) >= 0.95 (issue #20)
DEFAULT_CONFIDENCE = 0.95


class StochasticRequest(Scenario):
    """A random-track scenario and the confidence of the verdict: the request of ``raildyn stochastic``
    and ``POST /analysis/stochastic``. The answer is exact in frequency: nothing is sampled, so
    ``sample_rate_hz``, ``step_s`` and ``evaluation_start_s`` play no part and the time-domain run's window
    checks are not applied (a scenario refused for too few window samples was refused here too)."""

    records_samples: ClassVar[bool] = False

    confidence: float = Field(
        default=DEFAULT_CONFIDENCE, gt=0, lt=1,
        description="the linear model is valid when P(no creepage exceedance and no flange contact over the "
                    "track) >= confidence; strictly between 0 and 1")

    @model_validator(mode="after")
    def _stationary_stretch(self) -> StochasticRequest:
        # at validation, so that the service refuses it with its field before any job is queued
        if (why := inside_fade_in(self)) is not None:
            raise PydanticCustomError("value_error", "{why}", {"why": why, "field": "track.fade_in_m"})
        return self


def _spectral_grid(omega_lo: float, omega_hi: float, V: float, eig: np.ndarray, extra: list[float]) -> np.ndarray:
    """Omega grid (rad/m): log-spaced base, refined around each lightly damped eigenvalue in the band."""
    parts = [np.geomspace(omega_lo, omega_hi, N_BASE), np.array(extra)]
    for lam in eig:
        w = abs(lam.imag)
        if w == 0.0 or -lam.real / abs(lam) > MODE_REFINE_DAMPING:
            continue
        half = max(-lam.real, 1e-6 * w) / V  # half-power half width in Omega
        centre = w / V
        pts = centre + half * np.linspace(-MODE_SPAN, MODE_SPAN, N_MODE)
        parts.append(pts)
    g = np.unique(np.concatenate(parts))
    return g[(g >= omega_lo) & (g <= omega_hi)]


def _integral(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.trapezoid(y, x, axis=-1)


@lru_cache(maxsize=64)
def unit_k_statistics(band: tuple[float, float], length_m: float, fade_in_m: float, level: str,
                      n_seeds: int = K_SEEDS) -> dict[str, float]:
    """Monte Carlo of eq. (61) at zeta_adm = 1 m over seeds 0..n_seeds-1 of the track generator."""
    k = np.array([rt.RandomIrregularity(1.0, length_m, seed=s, fade_in_m=fade_in_m, level=level,
                                        wavelength_band_m=band).K for s in range(n_seeds)])
    k2 = k * k
    return {"k_rms": float(math.sqrt(k2.mean())), "k_mean": float(k.mean()), "k_sd": float(k.std(ddof=1)),
            "k_rms_rel_se": float(0.5 * k2.std(ddof=1) / math.sqrt(n_seeds) / k2.mean()), "n_seeds": n_seeds}


def _rice(m0: np.ndarray, m2: np.ndarray, level: float, duration_s: float) -> np.ndarray:
    """Expected crossings of |X| = level over duration_s for zero-mean Gaussian X of moments m0, m2."""
    m0 = np.asarray(m0, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        n = duration_s / math.pi * np.sqrt(m2 / m0) * np.exp(-level * level / (2.0 * m0))
    return np.where(m0 > 0, n, 0.0)


def _length_m(sc: Scenario, track: RandomTrack) -> float:
    return float(track.length_m) if track.length_m is not None else sc.speed_ms * sc.resolved_duration_s()


def inside_fade_in(sc: Scenario) -> str | None:
    """Why a random track with "paper" scaling has no stationary stretch (no longer than its fade-in), or None.
    Eq. (61) would scale a realisation that never leaves its fade-in (eq. 62) up to zeta_adm, and the
    stationary answer is the unfaded process at that K: a 20 m track in a 100 m fade-in gave K = 4040."""
    tr = sc.track
    if not isinstance(tr, RandomTrack) or tr.scaling != "paper":
        return None
    length_m = _length_m(sc, tr)
    if length_m > tr.fade_in_m:
        return None
    return (f"the fade-in ({tr.fade_in_m:g} m) covers the whole track ({length_m:.4g} m), which then has no "
            "stationary stretch for the spectral answer; shorten fade_in_m or lengthen the track")


def _spec(scenario: Scenario | dict) -> Scenario:
    """The request as a scenario this analysis can answer (refused before its linear system is built)."""
    sc = scenario if isinstance(scenario, Scenario) else StochasticRequest.model_validate(scenario)
    tr = sc.track
    if not isinstance(tr, RandomTrack):
        raise ValueError(f"track.type: the spectral response needs a random track, got {tr.type!r}")
    if (why := inside_fade_in(sc)) is not None:  # a plain Scenario: StochasticRequest refused it already
        raise ValueError(f"track.fade_in_m: {why}")
    return sc


def stochastic(scenario: Scenario | dict, confidence: float | None = None) -> dict[str, Any]:
    """Exact stationary response of the linear model to a scenario's random track (see the module doc).

    Parameters
    ----------
    scenario : Scenario or dict
        A scenario with a ``random`` track; uses its speed, vehicle, creepage limit, track quality,
        scaling, wavelength band, amplitude table and length (default: speed x duration). ``models``,
        ``seed`` and the sample rate do not enter. A dict is read as a ``StochasticRequest`` (a scenario
        with ``confidence``).
    confidence : float, optional
        Overrides the request's ``confidence`` (0.95 when a plain ``Scenario`` is given).

    Returns
    -------
    dict
        JSON-ready: ``{"acceleration_rms": {point}, "creepage_rms": [8], "creepage_components_rms":
        {"nu_x": [8], "nu_y": [8]}, "displacement_rms_mm": [4], "comfort": {point: {...}}, "psd": {...},
        "validity": {...}, "flange": {...}, "track": {...}, "modes": [...], "wall_time_s", "note"}``.

    Raises
    ------
    ValueError
        Not a random track, or a confidence outside (0, 1). SimulationError: the linear model is unstable at this speed.
    """
    t0 = time.perf_counter()
    sc = _spec(scenario)
    if confidence is None:
        confidence = float(getattr(sc, "confidence", DEFAULT_CONFIDENCE))
    tr = sc.track
    assert isinstance(tr, RandomTrack)  # _spec refused any other
    v = vehicle_on(sc.vehicle or None, sc.contact_geometry)  # the paper's cone, or the linear model on a table
    P, A, B = linear_system(sc.speed_kmh, v)
    V = P.V
    ms = vehicle_modes(P, A)
    eig = np.array([m["eigenvalue"] for m in ms])
    worst = eig[np.argmax(eig.real)]
    if worst.real > 0:
        raise SimulationError(f"the linear model is unstable at this speed (above the critical speed): eigenvalue "
                              f"{worst.real:.3g} {worst.imag:+.3g}j 1/s has no stationary response")

    level = spectrum.QUALITY_SPECTRUM_LEVEL[tr.quality]
    lam_min, lam_max = (float(v) for v in tr.wavelength_band_m)
    omega_lo, omega_hi = 2 * math.pi / lam_max, 2 * math.pi / lam_min
    length_m = _length_m(sc, tr)
    duration_s = length_m / V

    s_zeta = spectrum.ore_b176_alignment_psd  # m^2/(rad/m)
    sigma_unit = math.sqrt(float(spectrum.ore_b176_alignment_integral(omega_lo, omega_hi, level)))  # m, K = 1
    track_info: dict[str, Any] = {"quality": tr.quality, "spectrum_level": level, "scaling": tr.scaling,
                                  "wavelength_band_m": [lam_min, lam_max], "length_m": length_m,
                                  "frequency_band_hz": [float(V / lam_max), float(V / lam_min)]}
    if tr.scaling == "spectrum":
        K = 1.0
        track_info["K_method"] = "1 (ORE B176 level unscaled)"
    else:
        zadm = spectrum.zeta_adm_mm(tr, sc.speed_kmh) * 1e-3
        om = np.geomspace(omega_lo, omega_hi, 4001)
        sig2 = s_zeta(om, level)
        nu0 = math.sqrt(_integral(om * om * sig2, om) / _integral(sig2, om)) / math.pi  # zero crossings per m
        n_ext = max(length_m * nu0, 2.0)
        r = math.sqrt(2.0 * math.log(n_ext))
        k_gauss = zadm / (sigma_unit * (r + EULER_GAMMA / r))
        track_info.update({"zeta_adm_mm": zadm * 1e3, "amplitude_table": tr.amplitude_table,
                           "K_gaussian_extreme": k_gauss})
        if length_m <= K_MC_MAX_LENGTH_M:
            ks = unit_k_statistics((lam_min, lam_max), length_m, float(tr.fade_in_m), level)
            K = zadm * ks["k_rms"]
            track_info.update({
                "K_method": f"zeta_adm sqrt(E[1/max|zeta|^2]), Monte Carlo over seeds 0-{ks['n_seeds'] - 1} of the "
                            f"track generator (relative standard error {ks['k_rms_rel_se']:.1%})",
                "K_seed_mean": zadm * ks["k_mean"], "K_seed_sd": zadm * ks["k_sd"]})
        else:
            K = k_gauss
            track_info["K_method"] = (f"Gaussian extreme value zeta_adm / (sigma (sqrt(2 ln N) + 0.5772 / "
                                      f"sqrt(2 ln N))), N = {n_ext:.0f} zero crossings (track longer than "
                                      f"{K_MC_MAX_LENGTH_M:g} m: no Monte Carlo)")
    track_info["K"] = K
    track_info["zeta_rms_mm"] = K * sigma_unit * 1e3

    lo_s, hi_s = SPERLING_BAND_HZ
    edges = [2 * math.pi * f / V for f in (lo_s, hi_s)]
    om = _spectral_grid(omega_lo, omega_hi, V, eig, edges)
    w = V * om  # rad/s
    f = w / (2 * math.pi)
    x, u = steady_states(P, A, B, w)
    Ca, Da = acceleration_rows(P, A, B)
    acc = Ca @ x + Da @ u
    nx, ny = creepage_components(P, x, u)
    disp = x[WHEELSET_LATERAL] - u[:4]
    weight = K * K * s_zeta(om, level)  # m^2/(rad/m), times |G|^2 below

    def var(G: np.ndarray, extra: np.ndarray | float = 1.0) -> np.ndarray:
        return _integral(weight * extra * np.abs(G) ** 2, om)

    acc_var, nx_var, ny_var = var(acc), var(nx), var(ny)
    nx_d, ny_d = var(nx, w * w), var(ny, w * w)
    disp_var, disp_d = var(disp), var(disp, w * w)
    if not (np.all(np.isfinite(acc_var)) and np.all(np.isfinite(nx_var))):
        raise SimulationError("the spectral integral is not finite (a mode on the imaginary axis?)")

    wd2 = wd_gain(f) ** 2
    in_sp = (f >= lo_s) & (f <= hi_s)
    sp_b2 = np.where(in_sp, sperling_weighting_lateral(f) ** 2, 0.0)
    comfort = {}
    for i, p in enumerate(POINTS):
        wd_rms = math.sqrt(float(var(acc[i], wd2)))
        comfort[p] = {"en12299_weighted_rms_ms2": wd_rms, "en12299_cc_y_expected_ms2": wd_rms,
                      "sperling_wz": float(sperling_wz_of_mean_square(float(var(acc[i], sp_b2))))}

    limit = float(sc.creepage_limit)
    creep_m0 = nx_var + ny_var
    n_cross = _rice(creep_m0, nx_d + ny_d, limit, duration_s)
    clearance = 0.5 * P.sigma
    n_flange = _rice(disp_var, disp_d, clearance, duration_s)
    verdict = stochastic_verdict(float(n_cross.sum()), float(n_flange.sum()), confidence)
    p_exceed = float(verdict["creepage_exceedance_probability"])
    p_flange = float(verdict["flange_contact_probability"])
    # the parts that alone fail the confidence; when only their product does, every part that adds to it
    limited = [k for k, p in (("creepage", p_exceed), ("flange", p_flange)) if p > 1.0 - confidence]
    if not verdict["linear_model_valid"] and not limited:
        limited = [k for k, p in (("creepage", p_exceed), ("flange", p_flange)) if p > 0.0]

    # reported PSD: log grid plus the in-band mode frequencies, so every peak is drawn at its top
    band_modes = [m for m in ms if m["frequency_hz"] > 0 and V / lam_max <= m["frequency_hz"] <= V / lam_min]
    f_out = np.unique(np.concatenate([np.geomspace(V / lam_max, V / lam_min, N_PSD),
                                      [m["frequency_hz"] for m in band_modes]]))
    xo, uo = steady_states(P, A, B, 2 * math.pi * f_out)
    acc_o = Ca @ xo + Da @ uo
    s_f = K * K * s_zeta(2 * math.pi * f_out / V, level) * 2 * math.pi / V
    psd = {"frequency_hz": [float(f"{v:.6g}") for v in f_out],
           "psd": {p: [float(f"{v:.6g}") for v in s_f * np.abs(acc_o[i]) ** 2] for i, p in enumerate(POINTS)},
           "unit": "(m/s^2)^2/Hz, one-sided"}
    carbody = [m for m in band_modes if m["label"].startswith("carbody")]

    lin = linearisation_of(v)
    return {
        **({"linearisation": lin} if lin is not None else {}),
        "speed_kmh": float(sc.speed_kmh),
        "acceleration_rms": {p: float(math.sqrt(acc_var[i])) for i, p in enumerate(POINTS)},
        "creepage_rms": [float(v) for v in np.sqrt(creep_m0)],
        "creepage_components_rms": {"nu_x": [float(v) for v in np.sqrt(nx_var)],
                                    "nu_y": [float(v) for v in np.sqrt(ny_var)]},
        "displacement_rms_mm": [float(v) * 1e3 for v in np.sqrt(disp_var)],
        "comfort": comfort,
        "psd": psd,
        "validity": {
            "creepage_limit": limit,
            "duration_s": duration_s,
            "expected_exceedances": float(n_cross.sum()),
            "per_contact_expected_exceedances": [float(v) for v in n_cross],
            "exceedance_probability": p_exceed,
            "flange_contact_probability": p_flange,
            "expected_flange_contacts": float(n_flange.sum()),
            "linear_model_valid_probability": verdict["linear_model_valid_probability"],
            "confidence": confidence,
            "linear_model_valid": verdict["linear_model_valid"],
            "limited_by": limited,
            "method": "Rice: expected out-crossings of the limit by a Gaussian of the creepage magnitude's mean "
                      "square per contact (N_c, summed over all 8) and of sigma/2 by |y_w - zeta| per wheelset "
                      "(N_f, summed over all 4), N = T/pi sqrt(m2/m0) exp(-a^2/(2 m0)); Poisson in each, the two "
                      "combined as independent: P(valid) = exp(-N_c) exp(-N_f), a lower bound for a Gaussian "
                      "response (Gaussian correlation inequality); valid when P(valid) >= confidence",
        },
        "flange": {"clearance_mm": clearance * 1e3,
                   "per_wheelset_expected_contacts": [float(v) for v in n_flange],
                   "contact_probability": 1.0 - math.exp(-float(n_flange.sum()))},
        "track": track_info,
        "modes": [{"frequency_hz": float(m["frequency_hz"]), "damping_ratio": float(m["damping_ratio"]),
                   "label": m["label"]} for m in (carbody or band_modes)],
        "contact_labels": list(CONTACT_LABELS),
        "grid_points": int(om.size),
        "wall_time_s": time.perf_counter() - t0,
        "note": "linear model, exact stationary response to the ORE B176 alignment PSD over the band "
                "(all four wheelset delays); RMS values are ensemble expectations, not one seed's",
    }


__all__ = ["stochastic", "unit_k_statistics", "StochasticRequest", "DEFAULT_CONFIDENCE"]
