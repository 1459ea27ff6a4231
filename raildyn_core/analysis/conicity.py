"""Equivalent conicity per EN 15302 (Annex B: integration of the non-linear kinematic equation).

A free wheelset rolling without slip on a rigid track follows Klingel's non-linear kinematic equation

.. math:: \\frac{d^2 y}{dx^2} = -\\frac{\\Delta r(y)}{2 e_0 r_0}

with Delta r = r_left - r_right against the lateral displacement y (positive to the left). It is
conservative: with V(y) = int_{y_0}^{y} Delta r dy (y_0 where Delta r = 0, the centre of an asymmetric
pair) a motion between the turning points y_- < y_0 < y_+ with V(y_-) = V(y_+) = E has the wavelength

.. math:: L = \\sqrt{2 e_0 r_0} \\; 2 J, \\qquad J = \\int_{y_-}^{y_+} \\frac{dy}{\\sqrt{2 (E - V(y))}}

and Klingel's formula for a cone of conicity tan(gamma_e), L = 2 pi sqrt(e_0 r_0 / tan(gamma_e)),
gives the equivalent conicity tan(gamma_e) = pi^2 / (2 J^2), free of e_0 and r_0. The amplitude is half
the peak-to-peak excursion, (y_+ - y_-)/2 (EN 15302). J is integrated with the
substitution y = c + a sin(theta), which makes the integrand finite at both turning points.

Cross-checks (cheap): the harmonic linearisation (describing function) of Delta r at the amplitude, and
the linear regression of Delta r over +-amplitude (EN 15302 Annex C).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import Field

from raildyn_core.contact.en15302 import equivalent_conicity
from raildyn_core.schema.contact_geometry import ContactGeometry, CsvProfile, PointTable, ProfileSpec

if TYPE_CHECKING:  # the table's numba kernels: not at the request model's import (the API's start-up)
    from raildyn_core.contact.contact_table import ContactTable


def harmonic_conicity(y_mm, delta_r_mm, amplitudes_mm, centre_mm: float = 0.0) -> np.ndarray:
    """Harmonic linearisation: (1 / (2 pi A)) int_0^{2 pi} Delta r(y0 + A sin t) sin t dt (NaN off the table)."""
    y = np.asarray(y_mm, dtype=float)
    dr = np.asarray(delta_r_mm, dtype=float)
    amps = np.asarray(amplitudes_mm, dtype=float)
    t = np.linspace(0.0, 2 * math.pi, 721)[:-1]
    yy = centre_mm + amps[:, None] * np.sin(t)[None, :]
    val = np.mean(np.interp(yy, y, dr) * np.sin(t)[None, :], axis=1) / np.where(amps > 0, amps, 1.0)
    inside = (centre_mm - amps >= y[0]) & (centre_mm + amps <= y[-1]) & (amps > 0)
    return np.where(inside, val, np.nan)


def regression_conicity(y_mm, delta_r_mm, amplitudes_mm, centre_mm: float = 0.0) -> np.ndarray:
    """EN 15302 Annex C: half the least-squares slope of Delta r over [y0 - A, y0 + A]."""
    y = np.asarray(y_mm, dtype=float)
    dr = np.asarray(delta_r_mm, dtype=float)
    out = []
    for a in np.asarray(amplitudes_mm, dtype=float):
        m = np.abs(y - centre_mm) <= a + 1e-9
        if a <= 0 or centre_mm - a < y[0] or centre_mm + a > y[-1] or m.sum() < 3:
            out.append(math.nan)
            continue
        out.append(0.5 * float(np.polyfit(y[m], dr[m], 1)[0]))
    return np.asarray(out)


# ------------------------------------------------------------------------------------------ request


DEFAULT_AMPLITUDES_MM = [0.5 * k for k in range(1, 21)]


class ConicityRequest(ContactGeometry):
    """``raildyn conicity`` / ``POST /analysis/conicity``: the geometry and the amplitudes."""

    amplitudes_mm: list[Annotated[float, Field(gt=0.0, le=12.0)]] = Field(
        default_factory=lambda: list(DEFAULT_AMPLITUDES_MM), min_length=1, max_length=200,
        description="half peak-to-peak amplitudes, mm (default 0.5 to 10 by 0.5)")
    method: Literal["annex_b"] = Field(default="annex_b", description="EN 15302 Annex B (the only method)")


def _clean(a: np.ndarray, nd: int = 6) -> list:
    return [None if not np.isfinite(x) else round(float(x), nd) for x in np.asarray(a).ravel()]


def conicity(req: ConicityRequest) -> dict[str, Any]:
    """The EN 15302 answer: equivalent conicity per amplitude, Delta r(y), the contact points, checks."""
    t0 = time.perf_counter()
    table = req.table(roll=False)
    y, dr = table.y_mm, table.delta_r_mm
    ok = np.isfinite(dr)
    if ok.sum() < 3:
        raise ValueError("wheel_profile: the wheel and rail profiles do not meet over the displacements "
                         f"+-{-table.y0_mm:g} mm (check the frames: y = 0 at the measuring circle, the rail's "
                         "gauge face at negative y)")
    res = equivalent_conicity(y[ok], dr[ok], req.amplitudes_mm)
    y0 = res["centre_mm"]
    flange = table.flange_contact_y_mm()
    lin = equivalent_conicity(y[ok], dr[ok], [req.linearisation_amplitude_mm])["equivalent_conicity"][0]
    return {
        "method": "EN 15302 Annex B: integration of the non-linear kinematic equation, rigid profiles, no roll",
        "amplitude_mm": [float(a) for a in req.amplitudes_mm],
        "equivalent_conicity": _clean(res["equivalent_conicity"]),
        "harmonic_conicity": _clean(harmonic_conicity(y[ok], dr[ok], req.amplitudes_mm, y0)),
        "regression_conicity": _clean(regression_conicity(y[ok], dr[ok], req.amplitudes_mm, y0)),
        "turning_points_mm": [_clean(tp, 4) for tp in res["turning_points_mm"]],
        "centre_mm": round(y0, 6),
        "linearisation_amplitude_mm": req.linearisation_amplitude_mm,
        "equivalent_conicity_at_linearisation": None if not np.isfinite(lin) else round(float(lin), 6),
        "delta_r_mm": {"y_mm": _clean(y, 4), "value": _clean(dr)},
        "contact": {
            "y_mm": _clean(y, 4),
            "left": _side(table, 0), "right": _side(table, 1),
        },
        "flange_contact_y_mm": {"left": _clean(np.array([flange[0]]), 4)[0],
                                "right": _clean(np.array([flange[1]]), 4)[0],
                                "contact_angle_threshold_rad": round(math.pi / 4, 6)},
        "nominal_flange_gap_mm": None if not math.isfinite(table.flange_gap_nominal_mm)
        else round(table.flange_gap_nominal_mm, 4),
        "gauge_point_rail_y_mm": round(table.gauge_point_rail_y_mm, 4),
        "table_build_time_s": round(table.build_time_s, 4),
        "elapsed_s": round(time.perf_counter() - t0, 4),
    }


def _side(t: ContactTable, s: int) -> dict[str, list]:
    return {"wheel_y_mm": _clean(t.wheel_y_mm[s], 4), "rail_y_mm": _clean(t.rail_y_mm[s], 4),
            "rolling_radius_mm": _clean(t.rolling_radius_mm[s], 5), "contact_angle_rad": _clean(t.contact_angle_rad[s]),
            "second_wheel_y_mm": _clean(t.second_wheel_y_mm[s], 4),
            "second_clearance_mm": _clean(t.second_clearance_mm[s], 5)}


__all__ = ["ConicityRequest", "ContactGeometry", "CsvProfile", "PointTable", "ProfileSpec", "conicity",
           "equivalent_conicity", "harmonic_conicity", "regression_conicity"]
