"""Typed results of the linear-model analyses: the documents ``modes``, ``critical_speed``, ``stochastic``,
``sensitivity`` and ``domain`` return, key by key.

The analyses return these documents as plain dicts (JSON-ready, what the CLI prints and the tests read);
the models here are their contract: every key is declared (``extra="forbid"``: a key an analysis adds
without declaring it here fails validation, and tests/test_analysis_results.py validates each analysis's
output), with its unit. The service answers them as its response models (app/models.py names them for the
API), so the core and the API share one definition.

A key that an analysis gives only in some cases is declared ``exclude_if None``: absent, not null, when
it does not apply, as the document has it.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field


def _absent(v: object) -> bool:
    return v is None


def optional(description: str = "") -> Any:
    """A key given only where it applies: left out of the JSON (not null) otherwise."""
    return Field(default=None, exclude_if=_absent, description=description or None)


class AnalysisResult(BaseModel):
    """Base of the analysis results: every key declared."""

    model_config = ConfigDict(extra="forbid")

    def to_dict(self) -> dict[str, Any]:
        """The JSON document (aliases as keys, absent optional keys left out)."""
        return self.model_dump(mode="json", by_alias=True)


# ---------------------------------------------------------------- modes


class Linearisation(AnalysisResult):
    """Where and how the linear model was linearised on a contact table (raildyn_core/models/table_vehicle.py)."""

    linearisation_amplitude_mm: float = Field(description="amplitude of the EN 15302 conicity and of the "
                                              "harmonic linearisation, mm")
    linearisation_centre_mm: float = Field(description="the wheelset's centre position (Delta r = 0), mm")
    equivalent_conicity: float = Field(description="EN 15302 Annex B at the amplitude, -")
    gamma_w: float = Field(description="contact angle at the centre, rad")
    eps_r: float = Field(description="eq. (45) contact-angle parameter, track frame, -")
    eps_w: float = Field(description="eq. (45) contact-angle parameter, wheelset frame, -")
    r_w_m: float = Field(description="rolling radius at the centre, m")
    e_w_m: float = Field(description="half distance between the contact points at the centre, m")
    flange_contact_y_mm: float | None = optional("lateral displacement at which the flange touches, mm "
                                                 "(absent when the table reaches no flange)")
    lam: float = Field(alias="lambda", description="eq. (45) roll parameter lambda, -")


class Participation(AnalysisResult):
    """Share of the mode's kinetic energy per motion group (sums to 1)."""

    carbody_lateral: float
    carbody_roll: float
    carbody_yaw: float
    bogie_lateral: float
    bogie_roll: float
    bogie_yaw: float
    wheelset_lateral: float
    wheelset_yaw: float
    wheelset_spin: float


class Mode(AnalysisResult):
    frequency_hz: float = Field(description="damped natural frequency |Im lambda| / 2 pi, Hz (0: real eigenvalue)")
    natural_frequency_hz: float = Field(description="undamped natural frequency |lambda| / 2 pi, Hz")
    damping_ratio: float = Field(description="damping ratio -Re lambda / |lambda|, - (negative: unstable)")
    eigenvalue_re: float = Field(description="Re lambda, 1/s")
    eigenvalue_im: float = Field(description="Im lambda, 1/s")
    label: str = Field(description="name of the mode from its energy participation (carbody yaw, bogie hunting, ...)")
    participation: Participation
    front_share: float = Field(description="front bogie and its wheelsets' part of the running-gear energy, -")
    roll_centre_below_cg_m: float | None = Field(default=None, description="carbody sway modes: roll centre "
                                                 "height below the carbody centre of gravity, m")


class ModesResult(AnalysisResult):
    """``raildyn_core.analysis.modes``: the linear model's eigenvalues at a speed, labelled."""

    speed_kmh: float = Field(description="speed of the analysis, km/h")
    stable: bool = Field(description="every eigenvalue has a negative real part")
    modes: list[Mode] = Field(description="sorted by frequency; real (overdamped) eigenvalues have frequency 0")
    linearisation: Linearisation | None = Field(default=None, description="on a profile contact_geometry")


# ---------------------------------------------------------------- critical speed


class LeastDamped(AnalysisResult):
    """The least-damped oscillatory mode on one side of the critical speed."""

    speed_kmh: float
    eigenvalue_re: float = Field(description="Re lambda, 1/s")
    eigenvalue_im: float = Field(description="Im lambda, 1/s")
    frequency_hz: float
    damping_ratio: float
    label: str
    max_real_part_real_modes: float | None = Field(default=None, description="largest Re of the real modes, 1/s")


class CriticalSpeedResult(AnalysisResult):
    """``raildyn_core.analysis.critical_speed``: the lowest speed at which a linear oscillatory mode is unstable."""

    critical_speed_kmh: float | None = Field(description="lowest speed of an unstable linear mode, km/h")
    frequency_hz: float | None = Field(default=None, description="frequency of the mode going unstable, Hz")
    label: str | None = Field(default=None, description="name of the mode going unstable")
    bracket_kmh: list[float] | None = Field(default=None, description="[below, above] speeds of the sign change")
    v_min_kmh: float | None = Field(default=None, description="lower end of the searched speed range, km/h")
    v_max_kmh: float | None = Field(default=None, description="upper end of the searched speed range, km/h")
    real_instability_kmh: float | None = Field(default=None, description="speed where a real mode goes unstable")
    sign_change_verified: bool | None = None
    note: str | None = None
    eigenvalue_im: float | None = Field(default=None, description="Im lambda at the critical speed, 1/s")
    below: LeastDamped | None = None
    above: LeastDamped | None = None
    least_damped_at_v_min: LeastDamped | None = optional("when a mode is unstable at v_min_kmh already")
    least_damped_at_v_max: LeastDamped | None = optional("when every mode is damped up to v_max_kmh")
    linearisation: Linearisation | None = Field(default=None, description="on a profile contact_geometry")
    # the decreasing-speed sweep of the non-linear model (CLI: critical-speed with "nonlinear": true); its
    # keys are those of analysis.critical_speed.nonlinear_critical_speed's docstring
    nonlinear: dict[str, Any] | None = optional("the non-linear ramp, when asked for")


# ---------------------------------------------------------------- stochastic


class CreepageComponents(AnalysisResult):
    nu_x: list[float] = Field(description="RMS longitudinal creepage per contact (8 values)")
    nu_y: list[float] = Field(description="RMS lateral creepage per contact (8 values)")


class SpectralComfort(AnalysisResult):
    en12299_weighted_rms_ms2: float = Field(description="expected Wd-weighted RMS acceleration, m/s^2")
    en12299_cc_y_expected_ms2: float = Field(description="expected EN 12299 C_Cy (the same value), m/s^2")
    sperling_wz: float = Field(description="Sperling's Wz from the spectral moments (0.5-30 Hz), -")


class SpectralPsd(AnalysisResult):
    frequency_hz: list[float]
    psd: dict[str, list[float]] = Field(description="acceleration PSD by point (centre, front, rear)")
    unit: str


class StochasticValidity(AnalysisResult):
    """The stochastic verdict (raildyn_core.analysis.stochastic, results.stochastic_verdict): P(valid) =
    P(no creepage exceedance and no flange contact over the track), valid when P(valid) >= confidence."""

    creepage_limit: float
    duration_s: float = Field(description="run time over the track, L / V, s")
    expected_exceedances: float = Field(description="Rice: expected crossings of the creepage limit, all contacts")
    per_contact_expected_exceedances: list[float] = Field(description="the same per contact (8 values)")
    exceedance_probability: float = Field(description="P(some contact's creepage reaches the limit)")
    expected_flange_contacts: float = Field(description="Rice: expected crossings of sigma/2 by |y_w - zeta|, "
                                                        "all wheelsets")
    flange_contact_probability: float = Field(description="P(some wheelset reaches flange contact)")
    linear_model_valid_probability: float = Field(
        description="P(valid) = (1 - exceedance_probability) (1 - flange_contact_probability): the parts combined "
                    "as independent, a lower bound for the Gaussian response")
    confidence: float = Field(description="the request's confidence (default 0.95)")
    linear_model_valid: bool = Field(description="linear_model_valid_probability >= confidence")
    limited_by: list[Literal["creepage", "flange"]] = Field(
        description="the parts that fail the confidence alone (or, when only together, those that add)")
    method: str


class SpectralFlange(AnalysisResult):
    clearance_mm: float = Field(description="sigma / 2, mm")
    per_wheelset_expected_contacts: list[float] = Field(description="Rice, per wheelset (4 values)")
    contact_probability: float


class SpectralTrack(AnalysisResult):
    """The track the spectrum stands for, and the scale K of its amplitudes."""

    quality: str
    spectrum_level: str
    scaling: str
    wavelength_band_m: list[float]
    length_m: float
    frequency_band_hz: list[float] = Field(description="V / longest, V / shortest wavelength, Hz")
    zeta_adm_mm: float | None = optional("'paper' scaling: the amplitude limit, mm")
    amplitude_table: str | None = optional("'paper' scaling: the table of zeta_adm")
    K_gaussian_extreme: float | None = optional("'paper' scaling: K from the Gaussian extreme value")
    K_method: str
    K_seed_mean: float | None = optional("'paper' scaling, Monte Carlo: mean K over the seeds")
    K_seed_sd: float | None = optional("'paper' scaling, Monte Carlo: standard deviation of K over the seeds")
    K: float
    zeta_rms_mm: float


class ModeSummary(AnalysisResult):
    frequency_hz: float
    damping_ratio: float
    label: str


class StochasticResult(AnalysisResult):
    """``raildyn_core.analysis.stochastic``: expected (ensemble) values of the linear model's stationary
    response to a random track's spectrum."""

    linearisation: Linearisation | None = optional("on a profile contact_geometry")
    speed_kmh: float
    acceleration_rms: dict[str, float] = Field(description="centre, front, rear, m/s^2")
    creepage_rms: list[float] = Field(description="per contact, sqrt(E[nu_x^2] + E[nu_y^2]) (8 values)")
    creepage_components_rms: CreepageComponents
    displacement_rms_mm: list[float] = Field(description="RMS of y_w - zeta per wheelset, mm")
    comfort: dict[str, SpectralComfort] = Field(description="by point (centre, front, rear)")
    psd: SpectralPsd
    validity: StochasticValidity = Field(description="Rice estimate of P(valid) = P(no creepage exceedance and no "
                                                     "flange contact over the track length), and the verdict")
    flange: SpectralFlange
    track: SpectralTrack
    modes: list[ModeSummary] = Field(description="the carbody modes in the band (else every mode in it)")
    contact_labels: list[str] = Field(description="the 8 contacts in the order of the per-contact lists")
    grid_points: int = Field(description="wavenumbers of the spectral integral")
    wall_time_s: float
    note: str


# ---------------------------------------------------------------- sensitivity


class SensitivityRow(AnalysisResult):
    parameter: str = Field(description="vehicle parameter by the paper's symbol")
    value: float = Field(description="the value the derivatives are taken at, SI (Q_w: the derived wheel load)")
    unit: str
    critical_speed_elasticity: float | None = Field(description="d ln V_cr / d ln p (null at p = 0)")
    critical_speed_derivative: float | None = Field(default=None, description="d V_cr / d p, km/h per unit")
    comfort_elasticity: float | None = Field(default=None, description="d ln a_Wd / d ln p, ride comfort on QN1")
    sperling_wz_elasticity: float | None = Field(default=None, description="d ln Wz / d ln p")
    comfort_derivative: float | None = Field(default=None, description="d a_Wd / d p, m/s^2 per unit")
    note: str = ""


class SensitivityTrack(AnalysisResult):
    type: Literal["random"]
    quality: Literal["QN1"]
    seed: int
    K: float = Field(description="scale of the track amplitudes (eq. (61)) at this seed")


class SensitivityComfort(AnalysisResult):
    point: str = Field(description="the reference point of the largest a_Wd (centre, front or rear)")
    a_wd_rms_ms2: float = Field(description="Wd-weighted RMS acceleration there, m/s^2")
    sperling_wz: float
    a_wd_rms_ms2_by_point: dict[str, float]
    track: SensitivityTrack


class SensitivityResult(AnalysisResult):
    """``raildyn_core.analysis.sensitivity``: elasticities of V_cr and of QN1 ride comfort, ranked."""

    critical_speed_kmh: float | None = Field(description="linear critical speed, km/h")
    critical_frequency_hz: float | None = Field(default=None, description="frequency of the critical mode, Hz")
    critical_mode: str | None = Field(default=None, description="name of the critical mode")
    critical_mode_gap: float | None = Field(default=None, description="distance of the critical eigenvalue to "
                                            "the next one (the derivative's conditioning), 1/s")
    speed_kmh: float = Field(description="speed of the comfort evaluation, km/h")
    comfort: SensitivityComfort | None = Field(description="nominal comfort: a_Wd r.m.s. (m/s^2) and Sperling Wz "
                                               "at the worst reference point; null at or above V_cr")
    rows: list[SensitivityRow] = Field(description="one per vehicle parameter, by |critical-speed elasticity|; "
                                       "on a profile contact_geometry also contact_geometry.track_gauge_mm, "
                                       "rail_inclination, flange_back_spacing_mm and wheel_diameter_mm, and none "
                                       "for the parameters the geometry gives")
    linearisation: Linearisation | None = optional("on a profile contact_geometry")
    comfort_ranking: list[str] = Field(description="parameters by |comfort elasticity|")
    method: dict[str, str]
    note: str = ""
    wall_time_s: float | None = optional("time of the computation, s (the service's cached answer has none)")


# ---------------------------------------------------------------- domain


class DomainRow(BaseModel):
    """One speed and frequency (harmonic), one speed (isolated) or one speed and quality (random). The rows of
    the three kinds differ in their further keys (docs/sensitivity-and-domain.md), which pass unchecked."""

    model_config = ConfigDict(extra="allow")
    speed_kmh: float
    frequency_hz: float | None = Field(default=None, description="harmonic: excitation frequency, Hz")
    wavelength_m: float | None = Field(default=None, description="harmonic: wavelength V / f, m")
    quality: str | None = Field(default=None, description="random: QN1 or QN2")
    max_valid_amplitude_mm: float | None = Field(
        default=None, description="harmonic, isolated: largest amplitude keeping the linear model valid, mm")
    limited_by: str | None = Field(default=None, description="creepage, flange, failure, max_amplitude or "
                                                             "instability")
    linear_estimate_mm: float | None = Field(default=None, description="the linear model's own estimate, mm")
    converged: bool | None = None
    runs: int | None = Field(default=None, description="simulations made for this row")
    linear_model_valid: bool | None = Field(default=None, description="random: the verdict of the non-linear "
                                            "run, creepage below the limit and no flange contact")
    max_creepage: float | None = Field(default=None, description="random: largest creepage, -")
    linearisation_amplitude_mm: float | None = Field(default=None, description="on a profile contact_geometry: "
                                                     "the amplitude the linear model was linearised at, mm")
    note: str | None = None


class DomainResult(BaseModel):
    model_config = ConfigDict(extra="allow")
    rows: list[DomainRow]
    creepage_limit: float
    half_clearance_mm: float = Field(description="sigma / 2, mm")
    wall_time_s: float
    method: str
    linearisation: Linearisation | None = Field(default=None, description="on a profile contact_geometry")
