"""The summaries a run produces, one block per model and comparison (the parts of ``scenario.Result``).

``Result`` itself, which echoes the scenario's track, is in ``scenario.py``; every name here is also
importable from there.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

ModelName = Literal["linear", "nonlinear"]


class PointStats(BaseModel):
    max: float = Field(description="maximum |acceleration|, m/s^2")
    rms: float = Field(description="RMS acceleration, m/s^2")


class CreepageSummary(BaseModel):
    max: float = Field(description="largest creepage sqrt(nu_x^2 + nu_y^2), eq. (55), any contact")
    per_wheelset_max: list[float] = Field(description="per wheelset 1..4, the larger of its two wheels")
    per_contact_max: list[float] = Field(description="wheel 1 and 2 of wheelsets 1..4 (8 values)")


class _Block(BaseModel):
    """A typed result block that still reads like the dict it was (``block["sperling_wz"]``), for the
    code written against the untyped form."""

    def __getitem__(self, key: str) -> object:
        try:
            return getattr(self, key)
        except AttributeError:
            raise KeyError(key) from None

    def get(self, key: str, default: object = None) -> object:
        return getattr(self, key, default)


class PointComfort(_Block):
    """Lateral ride comfort at one reference point (``raildyn_core.post.comfort.comfort``)."""

    en12299_cc_y_ms2: list[float] = Field(description="C_Cy of each consecutive 5 s window, m/s^2")
    en12299_cc_y_p95_ms2: float | None = Field(description="95th percentile of C_Cy, m/s^2 (null: run < 5 s)")
    en12299_cc_y_max_ms2: float | None = Field(description="largest C_Cy, m/s^2")
    en12299_n_windows: int = Field(description="number of 5 s windows")
    en12299_n_mv_y: float | None = Field(description="lateral part of the mean comfort N_MV, -")
    sperling_wz: float | None = Field(description="Sperling ride index W_z, lateral, -")


class Psd(_Block):
    """Welch PSD of the carbody lateral accelerations (``raildyn_core.post.spectra.psd``)."""

    resolution_hz: float
    nperseg_s: float = Field(description="segment length, s")
    window: str
    frequency_hz: list[float]
    psd: dict[str, list[float]] = Field(description="per point, (m/s^2)^2/Hz at frequency_hz")
    dominant_hz: dict[str, list[float]] = Field(description="per point, the dominant frequencies, Hz")
    evaluation_window_s: list[float] = Field(description="[start, end] of the analysed samples, s")


class YQSummary(BaseModel):
    max: float = Field(description="largest |Y| / Q of any wheel, raw samples, -")
    limit: float = Field(description="EN 14363 derailment quotient limit, -")
    wheel: str = Field(description="wheel of the raw maximum, e.g. 'wheelset 1 right'")
    max_sliding_mean: float = Field(description="largest |2 m sliding mean of Y / Q| (EN 14363), -")
    wheel_sliding_mean: str = Field(description="wheel of the sliding-mean maximum")
    per_wheel_max: list[float] = Field(description="raw maximum per wheel (8, wheel 1 right then left)")


class SumYSummary(BaseModel):
    max: float = Field(description="largest |Y_right + Y_left| of any wheelset, raw samples, kN")
    limit: float = Field(description="EN 14363 track shift force limit 10 + 2 Q0 / 3, kN")
    wheelset: int = Field(description="wheelset (1-4 from the front) of the raw maximum")
    max_sliding_mean: float = Field(description="largest |2 m sliding mean of sum Y| (EN 14363), kN")
    wheelset_sliding_mean: int = Field(description="wheelset of the sliding-mean maximum")
    per_wheelset_max: list[float] = Field(description="raw maximum per wheelset, kN")


class QSummary(BaseModel):
    min: float = Field(description="smallest wheel load Q, raw samples, kN")
    max: float = Field(description="largest wheel load Q, raw samples, kN")
    min_sliding_mean: float = Field(description="smallest 2 m sliding mean of Q, kN")
    max_sliding_mean: float = Field(description="largest 2 m sliding mean of Q, kN")
    static: float = Field(description="static wheel load Q0, kN")


class PercentileAssessed(BaseModel):
    F1_0_15: float = Field(description="smallest 0.15 % percentile of any section (EN 14363 F1)")
    F2_99_85: float = Field(description="largest 99.85 % percentile of any section (EN 14363 F2)")
    assessed: float = Field(description="largest max(|F1|, |F2|) of a section, the value judged")
    where: str = Field(description="wheel or wheelset of the assessed value")
    limit: float
    within_limit: bool
    per_section_assessed: list[float] = Field(description="max(|F1|, |F2|) per section, that wheel/wheelset")


class QPercentiles(BaseModel):
    F1_0_15: float = Field(description="smallest 0.15 % percentile of Q of any section, kN")
    F2_99_85: float = Field(description="largest 99.85 % percentile of Q of any section, kN")


class Percentiles(BaseModel):
    """EN 14363 one-dimensional statistics per section (raildyn_core/post/en14363.py: sources and choices)."""

    lowpass_hz: float | None = Field(description="low-pass of Y and Q, Hz (null: at or above Nyquist)")
    sliding_mean_m: float
    sliding_step_m: float = Field(description="interval the 2 m sliding means are sampled at, m")
    section_m: float = Field(description="section length used, m (100/250/500 m by speed; the run if shorter)")
    sections: int
    evaluated_m: float = Field(description="track length assessed: the window less the filter's end transient, m")
    y_q_2m: PercentileAssessed
    sum_y_2m_kn: PercentileAssessed
    q_kn: QPercentiles


class Nadal(BaseModel):
    flange_angle_deg: float
    mu: float
    y_q_limit: float = Field(description="(tan g - mu) / (1 + mu tan g): the flange-climb quotient, -")


class Stability(BaseModel):
    """EN 14363 stability: rms of sum Y band-passed at f0 +- 2 Hz, sliding 100 m in 10 m steps."""

    sum_y_rms_max_kn: float
    limit_kn: float = Field(description="half the track shift force limit, kN")
    wheelset: int
    per_wheelset_rms_max_kn: list[float]
    f0_hz: list[float] = Field(description="per wheelset, the PSD peak the band is centred on, Hz")
    window_m: float
    step_m: float
    band_hz: float = Field(description="half-width of the band around f0, Hz")
    window_complete: bool = Field(description="false: the run is shorter than one window")
    within_limit: bool


class Safety(BaseModel):
    """Wheel-rail forces of one run against the EN 14363 limits, raw and as the 2 m sliding mean."""

    y_q: YQSummary
    sum_y_kn: SumYSummary
    q_kn: QSummary
    window_m: float = Field(description="sliding-mean length, m")
    window_samples: int = Field(description="sliding-mean length, samples: window_m / V x sample rate")
    within_limits: bool = Field(description="the 2 m sliding means within both limits (EN 14363's verdict)")
    within_limits_raw: bool = Field(description="the raw samples within both limits (stricter)")
    percentiles: Percentiles | None = None
    nadal: Nadal | None = None
    stability: Stability | None = None


class Fidelity(BaseModel):
    """What ``"models": ["auto"]`` ran and why (raildyn_core.simulation.fidelity)."""

    requested: Literal["auto"] = "auto"
    used: ModelName = Field(description="the model whose result to use")
    reason: str
    predicted: dict[str, float] = Field(
        default_factory=dict, description="the linear run's indicators against the calibrated thresholds")
    region: str | None = Field(default=None, description="the region the prediction was calibrated on")
    in_region: bool | None = Field(
        default=None, description="whether the scenario lies inside it (outside, the non-linear model decides)")


class ModelResult(BaseModel):
    model_config = ConfigDict(validate_assignment=True)  # simulate() sets comfort and psd from plain dicts
    acceleration: dict[str, PointStats] = Field(description="centre, front, rear")
    critical_point: str = Field(description="reference point with the highest max acceleration")
    creepage: CreepageSummary
    flange_contact: bool = Field(description="any wheelset beyond half the clearance sigma/2")
    max_flange_force_n: float = 0.0
    max_lateral_displacement_mm: list[float] = Field(description="|y_w - zeta| per wheelset, mm")
    step_s: float = Field(description="integration step used, s")
    wall_time_s: float = 0.0
    comfort: dict[str, PointComfort] | None = Field(
        default=None, description="EN 12299 lateral comfort and Sperling Wz per point (centre, front, rear)")
    psd: Psd | None = Field(default=None, description="Welch PSD of the accelerations")
    safety: Safety | None = Field(default=None, description="wheel-rail forces against EN 14363 (safety.py)")


class Validity(BaseModel):
    creepage_limit: float
    max_creepage: float
    flange_contact: bool = False
    linear_model_valid: bool


class ComfortDiff(_Block):
    sperling_wz_diff_pct: dict[str, float | None]
    en12299_cc_y_p95_diff_pct: dict[str, float | None]


class Compare(BaseModel):
    """(linear - nonlinear) / nonlinear x 100 per point, %; null where the non-linear value is 0."""

    model_config = ConfigDict(validate_assignment=True)

    max_diff_pct: dict[str, float | None]
    rms_diff_pct: dict[str, float | None]
    comfort_diff_pct: ComfortDiff | None = None


__all__ = ["ModelName", "PointStats", "CreepageSummary", "PointComfort", "Psd", "YQSummary", "SumYSummary", "QSummary",
           "Safety", "Fidelity", "ModelResult", "Validity", "ComfortDiff", "Compare"]
