"""The published inputs of the random track: the ORE B176 lateral alignment spectrum and the UIC 518
alignment limits of the track qualities QN1 and QN2, and the choice between the leaflet's and the
paper's reading of them (``track.random`` builds the track from these)."""

from __future__ import annotations

import numpy as np

# ------------------------------------------------------------------ published constants

#: ORE B176 lateral alignment PSD, S(Omega) = A Omega_c^2 / ((Omega^2 + Omega_r^2)(Omega^2 + Omega_c^2)),
#: S in m^2/(rad/m) (one-sided), Omega in rad/m, A in m rad; "low" and "high" are the two published
#: levels. Source: ORE B 176, "Bogies with steered or steering wheelsets", Report No. 1, Utrecht 1989
#: (the ERRI B176 spectra). The same constants appear throughout the vehicle-dynamics literature and
#: software; e.g. the GENSYS TRC_IPSD manual (gensys.se, doc_html/trc_ipsd.html) tabulates the
#: "ORE B176 high level" lateral PSD as 2.3194e-4, 6.1608e-6, 7.3333e-7 m^2/(1/m) at 50, 10, 5 m,
#: which 2 pi S(2 pi / lambda) with these numbers reproduces to 5 digits (tests/test_track.py).
ORE_B176_ALIGNMENT = {
    "A_low": 2.119e-7,   # m rad, low level
    "A_high": 6.125e-7,  # m rad, high level
    "omega_c": 0.8246,   # rad/m
    "omega_r": 0.0206,   # rad/m
}

#: ORE level used for each UIC 518 quality. K rescales the sum to zeta_adm (eq. 61), so the level sets
#: only the reported K (how far the track is from the ORE level), not the generated track.
QUALITY_SPECTRUM_LEVEL = {"QN1": "low", "QN2": "high"}

#: UIC 518 lateral alignment limits for the track quality levels QN1 and QN2: maximum (mean-to-peak)
#: value of isolated defects in the 3-25 m band, mm, by speed band keyed by its upper bound, km/h.
#: Source: UIC Code 518 (3rd ed. 2005, 4th ed. 2009), appendix on the track geometric quality of test
#: sections (the same classification as EN 14363:2005), as reproduced in public track-quality
#: evaluation code; only one reproduction could be found, so confirm against the leaflet.
UIC518_ALIGNMENT_LIMITS_MM = {
    80.0: {"QN1": 12.0, "QN2": 14.0},
    120.0: {"QN1": 8.0, "QN2": 10.0},
    160.0: {"QN1": 6.0, "QN2": 8.0},
    200.0: {"QN1": 5.0, "QN2": 7.0},
    300.0: {"QN1": 4.0, "QN2": 6.0},
}

#: The paper's reading of UIC 518 (section 5 b): up to 200 km/h, 4 mm for QN1 and 6 mm for QN2. The
#: leaflet's table above gives these values for 200-300 km/h only; for 200-300 km/h both agree.
PAPER_ALIGNMENT_LIMITS_MM = {
    200.0: {"QN1": 4.0, "QN2": 6.0},
    300.0: {"QN1": 4.0, "QN2": 6.0},
}

#: Table behind zeta_adm when a RandomTrack gives no amplitude_limit_mm. The paper's reading, since the
#: paper's Tables 5-6 are this project's reference; rebind to UIC518_ALIGNMENT_LIMITS_MM to follow
#: the leaflet's speed bands instead (this doubles zeta_adm at 100 km/h).
ALIGNMENT_LIMITS_MM = PAPER_ALIGNMENT_LIMITS_MM

#: ``RandomTrack.amplitude_table`` name -> table
AMPLITUDE_TABLES = {"paper": PAPER_ALIGNMENT_LIMITS_MM, "uic518": UIC518_ALIGNMENT_LIMITS_MM}
#: ``RandomTrack.scaling`` values
SCALINGS = ("paper", "spectrum")

def ore_b176_alignment_psd(omega: np.ndarray, level: str = "low") -> np.ndarray:
    """One-sided ORE B176 lateral alignment PSD.

    Parameters
    ----------
    omega : array_like
        Spatial angular frequency Omega = 2 pi / wavelength, rad/m.
    level : {"low", "high"}

    Returns
    -------
    ndarray, shape of ``omega``
        S(Omega), m^2/(rad/m). Per cycle/m (n = Omega / 2 pi) the density is 2 pi S.
    """
    if level not in ("low", "high"):
        raise ValueError(f"level must be 'low' or 'high', got {level!r}")
    c = ORE_B176_ALIGNMENT
    a, wc, wr = c[f"A_{level}"], c["omega_c"], c["omega_r"]
    w2 = np.square(np.asarray(omega, dtype=float))
    return a * wc * wc / ((w2 + wr * wr) * (w2 + wc * wc))


def ore_b176_alignment_integral(omega_a: float | np.ndarray, omega_b: float | np.ndarray,
                                level: str = "low") -> np.ndarray:
    """Integral of :func:`ore_b176_alignment_psd` from omega_a to omega_b (rad/m), m^2, in closed form.

    By partial fractions, S = A Omega_c^2 / (Omega_c^2 - Omega_r^2) [1 / (Omega^2 + Omega_r^2) -
    1 / (Omega^2 + Omega_c^2)], whose primitive is that factor times atan(Omega / Omega_r) / Omega_r -
    atan(Omega / Omega_c) / Omega_c. Differences of arctangents are taken as one arctangent,
    atan(b / r) - atan(a / r) = atan(r (b - a) / (r^2 + a b)) for a, b >= 0, so a narrow cell keeps its
    digits.
    """
    if level not in ("low", "high"):
        raise ValueError(f"level must be 'low' or 'high', got {level!r}")
    c = ORE_B176_ALIGNMENT
    amp, wc, wr = c[f"A_{level}"], c["omega_c"], c["omega_r"]
    lo, hi = np.asarray(omega_a, dtype=float), np.asarray(omega_b, dtype=float)
    if np.any(lo < 0) or np.any(hi < 0):
        raise ValueError("omega_a and omega_b must be >= 0")

    def d_atan(r):
        return np.arctan(r * (hi - lo) / (r * r + lo * hi)) / r

    return amp * wc * wc / (wc * wc - wr * wr) * (d_atan(wr) - d_atan(wc))


def alignment_limit_mm(quality: str, speed_kmh: float, table: dict | None = None) -> float:
    """zeta_adm, mm, for a track quality at a speed.

    Parameters
    ----------
    quality : {"QN1", "QN2"}
    speed_kmh : float
        Vehicle speed, km/h; the band is the first whose upper bound is >= the speed. Above the last
        band (UIC 518 stops at 300 km/h, the scenarios allow 400) the last band applies.
    table : dict, optional
        ``{upper speed km/h: {"QN1": mm, "QN2": mm}}``; default :data:`ALIGNMENT_LIMITS_MM`.
    """
    table = ALIGNMENT_LIMITS_MM if table is None else table
    if quality not in ("QN1", "QN2"):
        raise ValueError(f"quality must be 'QN1' or 'QN2', got {quality!r}")
    bands = sorted(table)
    for v_max in bands:
        if speed_kmh <= v_max:
            return float(table[v_max][quality])
    return float(table[bands[-1]][quality])


def zeta_adm_mm(spec, speed_kmh: float) -> float:
    """zeta_adm, mm, of a ``scenario.RandomTrack`` at a speed: its ``amplitude_limit_mm`` if given, else
    its ``amplitude_table`` preset for its quality."""
    if spec.amplitude_limit_mm is not None:
        return float(spec.amplitude_limit_mm)
    return alignment_limit_mm(spec.quality, speed_kmh, AMPLITUDE_TABLES[spec.amplitude_table])
