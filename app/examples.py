"""Swagger UI examples, taken from the paper's cases (Tables 3 and 4, the isolated defect, QN1 track).

Wavelengths are the printed ones of Tables 3 and 4 (``raildyn_core.report.paper_tables``); the mode names are
the labels of ``raildyn_core.analysis.modes`` (0.46 Hz lower sway, 0.78 Hz carbody yaw, 1.21 Hz upper
sway; the paper calls the sway modes "yaw-roll"). ``tests/service/test_examples.py`` checks both.
"""

from __future__ import annotations

from typing import Any


def _ex(summary: str, value: dict[str, Any], description: str = "") -> dict[str, Any]:
    return {"summary": summary, "description": description, "value": value}


def _harmonic(speed_kmh: float, amplitude_mm: float, wavelength_m: float) -> dict[str, Any]:
    return {"speed_kmh": speed_kmh,
            "track": {"type": "harmonic", "amplitude_mm": amplitude_mm, "wavelength_m": wavelength_m}}


SCENARIOS = {
    "table4_078hz": _ex(
        "Table 4: 200 km/h, 0.78 Hz, 0.5 mm", _harmonic(200, 0.5, 71.22),
        "Harmonic alignment at the frequency of the carbody yaw mode (the paper's 'carbody hunting'); the "
        "paper prints 0.0068 / 0.0502 / 0.0376 m/s^2 (centre / front / rear) for the linear model."),
    "table3_046hz": _ex(
        "Table 3: 100 km/h, 0.46 Hz, 1 mm", _harmonic(100, 1, 60.98),
        "Harmonic alignment at the carbody lower sway (yaw-roll) frequency; the rear bogie is the critical "
        "point (paper: 0.0205 / 0.0100 / 0.0317 m/s^2, linear model)."),
    "table4_121hz": _ex(
        "Table 4: 200 km/h, 1.21 Hz, 0.5 mm", _harmonic(200, 0.5, 45.91),
        "Harmonic alignment at the carbody upper sway (yaw-roll) frequency; the front bogie is the critical "
        "point (paper: 0.0196 / 0.0433 m/s^2 centre / front, linear model)."),
    "isolated_6mm": _ex(
        "Isolated 6 mm defect at 100 km/h", {
            "speed_kmh": 100, "track": {"type": "isolated", "amplitude_mm": 6, "length_m": 10}},
        "sin^2 defect of 10 m (UIC 518 value for a QN2 track), Fig. 11."),
    "random_qn1": _ex(
        "QN1 random track at 200 km/h", {
            "speed_kmh": 200, "track": {"type": "random", "quality": "QN1", "seed": 1, "length_m": 2000}},
        "ORE B176 spectrum scaled to the UIC 518 QN1 limit, Fig. 16."),
    "quick": _ex(
        "Quick try: 5 s, linear model only", {**_harmonic(200, 0.5, 71.22), "models": ["linear"], "duration_s": 5},
        "Finishes in well under a second."),
}

BATCHES = {
    "table4": _ex(
        "Table 4 rows at 0.5 mm", {
            "title": "Table 4, 0.5 mm",
            "scenarios": [_harmonic(200, 0.5, w) for w in (120.77, 71.22, 45.91)]},
        "200 km/h at 0.46, 0.78 and 1.21 Hz (the printed wavelengths)."),
    "sweep": _ex(
        "Sweep: 3 speeds x 3 amplitudes at 0.78 Hz", {
            "title": "0.78 Hz sweep",
            "sweep": {"base": {"speed_kmh": 200, "track": {"type": "harmonic", "amplitude_mm": 0.5,
                                                           "frequency_hz": 0.78}},
                      "speeds_kmh": [100, 150, 200], "amplitudes_mm": [0.1, 0.5, 1.0]}},
        "The product of the lists, each applied to the base scenario. The track gives frequency_hz, so every "
        "speed is excited at 0.78 Hz (the wavelength follows as V / f); a wavelength_m would stay fixed "
        "and move the frequency with the speed."),
    "ensemble": _ex(
        "Ensemble: 20 seeds of QN1 at 200 km/h", {
            "title": "QN1 200 km/h, 20 seeds",
            "ensemble": {"scenario": {"speed_kmh": 200, "track": {"type": "random", "quality": "QN1"},
                                      "duration_s": 60}, "n_seeds": 20}},
        "20 realisations of one random-track scenario (seeds 0-19); GET /batches/{id}/ensemble gives every "
        "statistic as mean, sd, 95 % interval of the mean and of the runs, for both models and their "
        "difference, beside the linear model's exact spectral RMS."),
}

MODES = {"default_200": _ex("Default vehicle at 200 km/h", {"speed_kmh": 200})}

CRITICAL_SPEED = {
    "default": _ex("Default vehicle", {}),
    "conicity": _ex("Higher equivalent conicity", {"vehicle": {"gamma_e": 0.2}}),
}

VEHICLE = {"stiffer_rail": _ex("Stiffer rail", {"vehicle": {"k_yr": 1.0e8}})}

DOMAIN = {
    "harmonic": _ex(
        "Harmonic: paper frequencies at 100 and 200 km/h", {
            "speeds_kmh": [100, 200], "track": {"type": "harmonic", "frequencies_hz": [0.46, 0.78, 1.21]},
            "creepage_limit": 0.0015}),
}
