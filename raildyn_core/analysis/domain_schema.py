"""The applicability-domain request: its track cases, bounds and defaults (``domain.py`` runs it)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from raildyn_core.request_base import JsonInt
from raildyn_core.schema.contact_geometry import ContactGeometry, refuse_replaced_overrides
from raildyn_core.schema.scenario import (
    MAX_HARMONIC_FREQUENCY_HZ,
    MAX_SPEED_KMH,
    MAX_WAVELENGTH_M,
    MIN_HARMONIC_FREQUENCY_HZ,
    MIN_SPEED_KMH,
    MIN_WAVELENGTH_M,
    MIN_WINDOW_SAMPLES,
    Request,
    Scenario,
)

#: Upper bound on speed x case rows of one request (each may take up to ``max_runs`` runs).
MAX_ROWS = 400
#: Shortest duration_s of the runs, s: they sample at the scenario's default rate, and a harmonic run's last
#: half (its evaluation window) holds MIN_WINDOW_SAMPLES samples from 7 / 200 Hz on; shorter runs are refused
MIN_RUN_S = (2 * MIN_WINDOW_SAMPLES - 1) / Scenario.model_fields["sample_rate_hz"].default


class HarmonicDomainTrack(Request):
    """Harmonic alignment (eq. 56-58) at several frequencies f = V / Lambda or wavelengths Lambda."""

    type: Literal["harmonic"]
    # the scenario's field bounds (raildyn_core.schema.scenario: every value runs at every allowed speed)
    frequencies_hz: list[Annotated[float, Field(ge=MIN_HARMONIC_FREQUENCY_HZ,
                                                le=MAX_HARMONIC_FREQUENCY_HZ)]] | None = Field(
        default=None, min_length=1, max_length=100, description="excitation frequencies, Hz")
    wavelengths_m: list[Annotated[float, Field(ge=MIN_WAVELENGTH_M, le=MAX_WAVELENGTH_M)]] | None = Field(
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
    seed: JsonInt = Field(default=0, ge=0, le=2**32 - 1)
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
    max_runs: JsonInt = Field(default=16, ge=2, le=100, description="runs per row at most")
    duration_s: float | None = Field(default=None, ge=MIN_RUN_S, le=600, description="simulated time per run, s")
    contact_geometry: Literal["paper"] | ContactGeometry = Field(
        default="paper", description='"paper" (the constant cone) or a wheel and rail profile pair '
        '(docs/contact-geometry.md): the search, its linear estimate and every run use its contact table, '
        'the linear model linearised at linearisation_amplitude_mm',
        # left out of the dump when "paper": the stored request of every earlier analysis stays the same
        exclude_if=lambda g: g == "paper")

    @field_validator("vehicle")
    @classmethod
    def _known_parameters(cls, v: dict[str, float]) -> dict[str, float]:
        # a field validator, as the scenario's: the error names the field "vehicle", not the body
        from raildyn_core.vehicle import validate_overrides

        validate_overrides(v)
        return v

    @model_validator(mode="after")
    def _geometry(self) -> DomainRequest:
        # the scenario's rule and message (Scenario._geometry): each run is such a scenario
        refuse_replaced_overrides(self.vehicle, self.contact_geometry)
        return self

    @model_validator(mode="after")
    def _bounded(self) -> DomainRequest:
        n_case = 1
        if isinstance(self.track, HarmonicDomainTrack):
            _harmonic_in_range(self.track, self.speeds_kmh)
            n_case = len(self.track.frequencies_hz or self.track.wavelengths_m or [])
        elif isinstance(self.track, RandomDomainTrack):
            n_case = len(self.track.qualities)
        if len(self.speeds_kmh) * n_case > MAX_ROWS:
            raise ValueError(f"{len(self.speeds_kmh)} speeds x {n_case} cases exceed {MAX_ROWS} rows")
        return self


def harmonic_duration_s(frequency_hz: float) -> float:
    """Default run length for a harmonic track: max(20 s, 10 periods)."""
    return max(20.0, 10.0 / frequency_hz)


__all__ = ["DomainRequest", "DomainTrack", "HarmonicDomainTrack", "IsolatedDomainTrack", "RandomDomainTrack",
           "MAX_ROWS", "harmonic_duration_s"]
