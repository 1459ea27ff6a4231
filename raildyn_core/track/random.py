"""Pseudo-random alignment, eq. (60)-(63): ORE B176 spectrum scaled to the UIC 518 limit.

.. math::

    \\zeta(s) = K f(s) \\sum_k U_k \\cos(\\Omega_k s + \\phi_k) \\quad (s > 0), \\qquad
    \\zeta(s) = 0 \\quad (s \\le 0)

with the quintic fade-in f of eq. (62) over L_0, phases phi_k uniform on [0, 2 pi) from
``numpy.random.default_rng(seed)``, amplitudes U_k = sqrt(2 S(Omega_k) dOmega) from the one-sided ORE B176
alignment PSD S (m^2/(rad/m)), and K = zeta_adm / max |f sum| over the generated track, eq. (61).
S(Omega_k) dOmega is taken as the exact integral of S over the component's cell [Omega_k -+ dOmega / 2],
the cells clipped to the band and the outer two stretched to its ends: then sum U_k^2 / 2, the track's
mean square over a period, is exactly the integral of S over the band (with the point value S(Omega_k)
dOmega it exceeds it by about 3 % on a 4.5 km track, S falling steeply at the long-wave end).

Options (``RandomTrack`` fields)
--------------------------------
``scaling``
    ``"paper"`` (default): K of eq. (61), so max |zeta| over the track is zeta_adm whatever the seed,
    band or length. ``"spectrum"``: K = 1, the ORE B176 level of the quality unscaled (a stationary
    Gaussian process whose PSD is S over the band; max |zeta| then varies with the seed and grows with
    the length, about sqrt(2 ln N) standard deviations). Only ``"spectrum"`` makes a realisation a
    sample of the PSD, and so what the spectral method of ``analysis.stochastic`` predicts exactly.
``wavelength_band_m``
    [shortest, longest] wavelength of the components, default 3-150 m (see
    :data:`DEFAULT_WAVELENGTH_BAND_M`). With ``"spectrum"`` a wider band adds variance (mostly at the
    long end, S ~ Omega^-2 there); with ``"paper"`` it also lowers K, since the long waves take over
    max |zeta|: the same zeta_adm then leaves less amplitude in the band the vehicle responds to.
``amplitude_table``
    ``"paper"`` (default): zeta_adm = 4 / 6 mm for QN1 / QN2 at every speed up to 300 km/h (the paper's
    reading); ``"uic518"``: the leaflet's speed bands (:data:`UIC518_ALIGNMENT_LIMITS_MM`, e.g. 8 mm
    for QN1 at 100 km/h, twice the paper's). Only used with ``"paper"`` scaling.

Components and evaluation
-------------------------
The wavenumbers are consecutive multiples of dOmega, Omega_k = m_k dOmega, so the sum is periodic with
P = 2 pi / dOmega and, on the grid s_n = n P / N, it is exactly an inverse real FFT of length N. The sum
and its first two derivatives are computed that way on the grid (no approximation: the same numbers as
the direct sum up to rounding), then interpolated by quintic Hermite polynomials through the value,
slope and curvature at the nodes. The interpolant is C2 and its error is O(h^6), O(h^5), O(h^4) for
zeta, zeta', zeta''; with 30 nodes per shortest wavelength it stays below about 1e-6 of each signal's
peak (tests/test_track.py states the tolerances). By default dOmega is small enough that P covers the
whole track: a run never sees the track repeat.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft
from numba import njit

from .base import Irregularity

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

# ------------------------------------------------------------------ numerical choices

#: Wavelength band of the components, m. 3 m is the short end of the band in which UIC 518 and
#: EN 13848 judge alignment (D1, 3-25 m); at 200 km/h it is 18.5 Hz, beyond every mode of the rigid
#: 21-DOF model, and S falls as Omega^-4 there. 150 m gives V / 150 m = 0.19 Hz at 100 km/h and 0.37 Hz
#: at 200 km/h, below the lowest carbody mode (0.46 Hz), so every resonance the paper discusses is
#: excited; longer waves are quasi-static for the vehicle yet, with S ~ Omega^-2 there, would take over
#: max |zeta| and, through eq. (61), shrink the part of the track that matters.
DEFAULT_WAVELENGTH_BAND_M = (3.0, 150.0)

#: Fewest components: resolves the spectrum on short runs, where the non-repeat rule asks for fewer.
MIN_COMPONENTS = 500

#: Grid nodes per shortest wavelength: 0.1 m spacing for 3 m, interpolation error below 1e-6.
DEFAULT_POINTS_PER_WAVELENGTH = 30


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


def quintic_fade(u: np.ndarray, length_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fade-in f of eq. (62) and its derivatives, u metres after the fade start.

    f = 6 x^5 - 15 x^4 + 10 x^3 with x = u / L_0 on [0, L_0], 0 before, 1 after: C2 at both ends.
    L_0 = 0 gives the bare step H(u) with f = 0 at u = 0 (eq. 63: zeta = 0 for s <= 0).

    Parameters
    ----------
    u : ndarray
        Distance from the fade start, m.
    length_m : float
        L_0, m.

    Returns
    -------
    f, df_du, d2f_du2 : ndarray, shape of ``u``
        f (-), df/du (1/m), d2f/du2 (1/m^2).
    """
    if length_m <= 0.0:
        return (u > 0.0).astype(float), np.zeros_like(u), np.zeros_like(u)
    x = np.clip(u / length_m, 0.0, 1.0)
    one_minus = 1.0 - x
    f = x * x * x * (10.0 + x * (6.0 * x - 15.0))
    df = 30.0 * np.square(x * one_minus) / length_m
    d2f = 60.0 * x * one_minus * (1.0 - 2.0 * x) / (length_m * length_m)
    return f, df, d2f


def _hermite5(nodes: np.ndarray, h: float, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Periodic quintic Hermite interpolation on the uniform grid s_n = n h, n = 0..N-1.

    Parameters
    ----------
    nodes : ndarray, shape (N, 3)
        Value g, h g' and h^2 g'' at each node (derivatives pre-scaled by the spacing).
    h : float
        Node spacing, m.
    s : ndarray, shape (n,)
        Abscissae, m; taken modulo N h.

    Returns
    -------
    g, dg_ds, d2g_ds2 : ndarray, shape (n,)
    """
    out = np.empty((3, s.size))
    _faded_hermite5_into(nodes, h, -1.0, 1.0, np.ascontiguousarray(s, dtype=np.float64).reshape(-1), out)
    return out[0].reshape(s.shape), out[1].reshape(s.shape), out[2].reshape(s.shape)


@njit(cache=True, nogil=True)
def _faded_hermite5_into(nodes, h, fade_m, scale, s, out):
    """out[:, k] = scale x (g, g', g'') at s[k] of the interpolated sum, times the quintic fade f(s) of
    eq. (62)-(63) over [0, fade_m] by the product rule (zero for s <= 0); fade_m < 0: no fade.

    Compiled, one pass per abscissa: the excitation of a run is evaluated at every step. Nodes are
    interleaved (N, 3), so one abscissa reads two adjacent rows."""
    n_nodes = nodes.shape[0]
    inv_h = 1.0 / h
    for k in range(s.size):
        x = s[k] * inv_h
        if x < 0.0 or x >= n_nodes:
            x = np.mod(x, n_nodes)
        i = min(int(x), n_nodes - 1)  # x can round to n_nodes itself
        t = x - i
        j = i + 1
        if j == n_nodes:
            j = 0
        p0, d0, c0 = nodes[i, 0], nodes[i, 1], nodes[i, 2]
        dp = nodes[j, 0] - p0
        d1, c1 = nodes[j, 1], nodes[j, 2]
        # power-form coefficients of the quintic matching (p, d, c) at t = 0 and t = 1
        a2 = 0.5 * c0
        a3 = 10.0 * dp - 6.0 * d0 - 4.0 * d1 - 1.5 * c0 + 0.5 * c1
        a4 = -15.0 * dp + 8.0 * d0 + 7.0 * d1 + 1.5 * c0 - c1
        a5 = 6.0 * dp - 3.0 * (d0 + d1) + 0.5 * (c1 - c0)
        g0 = p0 + t * (d0 + t * (a2 + t * (a3 + t * (a4 + t * a5))))
        g1 = (d0 + t * (2.0 * a2 + t * (3.0 * a3 + t * (4.0 * a4 + t * 5.0 * a5)))) * inv_h
        g2 = (2.0 * a2 + t * (6.0 * a3 + t * (12.0 * a4 + t * 20.0 * a5))) * (inv_h * inv_h)
        if fade_m >= 0.0 and s[k] <= fade_m:  # beyond the fade f = 1: the sum itself
            if s[k] <= 0.0:
                g0 = g1 = g2 = 0.0
            else:
                u = s[k] / fade_m
                om = 1.0 - u
                f = u * u * u * (10.0 + u * (6.0 * u - 15.0))
                df = 30.0 * (u * om) * (u * om) / fade_m
                d2f = 60.0 * u * om * (1.0 - 2.0 * u) / (fade_m * fade_m)
                g0, g1, g2 = f * g0, df * g0 + f * g1, d2f * g0 + 2.0 * df * g1 + f * g2
        out[0, k] = scale * g0
        out[1, k] = scale * g1
        out[2, k] = scale * g2


class RandomIrregularity(Irregularity):
    """Pseudo-random alignment of eq. (60)-(63).

    Reproducible: the same (seed, length, band, component count) gives the same track.

    Parameters
    ----------
    zeta_adm_m : float
        zeta_adm, m: max |zeta| over [0, length_m], eq. (61).
    length_m : float
        Track length L over which K is fixed, m. Beyond it the sum goes on (periodic with
        ``period_m`` >= L by default) with the same K.
    seed : int
        Seed of ``numpy.random.default_rng`` for the phases.
    fade_in_m : float
        L_0 of eq. (62), m.
    level : {"low", "high"}
        ORE B176 level (see :data:`QUALITY_SPECTRUM_LEVEL`); with ``"paper"`` scaling it only changes the
        reported ``K``.
    scaling : {"paper", "spectrum"}
        ``"paper"``: K of eq. (61); ``"spectrum"``: K = 1 (``zeta_adm_m`` unused).
    wavelength_band_m : (float, float)
        Shortest and longest wavelength of the components, m (see :data:`DEFAULT_WAVELENGTH_BAND_M`).
    n_components : int, optional
        Number of components. Default: the fewest (at least :data:`MIN_COMPONENTS`) whose spacing
        dOmega = 2 pi / P gives a period P >= ``length_m``, i.e. a track that does not repeat within
        the run (about 5500 for 300 s at 200 km/h). Fewer make a shorter period and a repeating track.
    points_per_wavelength : int
        Grid nodes per shortest wavelength (>= 4); sets the interpolation accuracy.

    Attributes
    ----------
    omega : ndarray, shape (n_components,)
        Omega_k, rad/m.
    amplitude : ndarray, shape (n_components,)
        U_k, m, before scaling by K.
    phase : ndarray, shape (n_components,)
        phi_k, rad.
    K : float
        Scale factor of eq. (61).
    period_m, grid_step_m : float
        Period P of the sum and node spacing h, m.
    """

    def __init__(self, zeta_adm_m: float, length_m: float, *, seed: int = 0, fade_in_m: float = 50.0,
                 level: str = "low", wavelength_band_m: tuple[float, float] = DEFAULT_WAVELENGTH_BAND_M,
                 n_components: int | None = None, scaling: str = "paper",
                 points_per_wavelength: int = DEFAULT_POINTS_PER_WAVELENGTH):
        lam_min, lam_max = (float(v) for v in wavelength_band_m)
        if not (0.0 < lam_min < lam_max < math.inf):
            raise ValueError(f"wavelength_band_m must be (shortest, longest) with 0 < shortest < longest, "
                             f"got {wavelength_band_m!r}")
        if not (math.isfinite(length_m) and length_m > 0.0):
            raise ValueError(f"length_m must be a finite number > 0, got {length_m!r}")
        if not (math.isfinite(zeta_adm_m) and zeta_adm_m >= 0.0):
            raise ValueError(f"zeta_adm_m must be a finite number >= 0, got {zeta_adm_m!r}")
        if not (math.isfinite(fade_in_m) and fade_in_m >= 0.0):
            raise ValueError(f"fade_in_m must be a finite number >= 0, got {fade_in_m!r}")
        if scaling not in SCALINGS:
            raise ValueError(f"scaling must be one of {SCALINGS}, got {scaling!r}")
        if points_per_wavelength < 4:
            raise ValueError(f"points_per_wavelength must be >= 4, got {points_per_wavelength}")
        omega_lo, omega_hi = 2.0 * math.pi / lam_max, 2.0 * math.pi / lam_min
        if n_components is None:
            n_components = max(MIN_COMPONENTS, math.ceil((omega_hi - omega_lo) * length_m / (2.0 * math.pi)))
        if n_components < 1:
            raise ValueError(f"n_components must be >= 1, got {n_components}")

        self.length_m = float(length_m)
        self.fade_in_m = float(fade_in_m)
        self.zeta_adm_m = float(zeta_adm_m)
        self.seed = seed
        self.level = level
        self.scaling = scaling
        self.wavelength_band_m = (lam_min, lam_max)
        d_omega = (omega_hi - omega_lo) / n_components
        # integer multiples of d_omega, centred on the band
        m = int(math.floor(omega_lo / d_omega + 0.5)) + np.arange(n_components)
        m = np.maximum(m, 1)
        self.omega = m * d_omega
        self.d_omega = d_omega
        self.period_m = 2.0 * math.pi / d_omega
        edges = (m[:, np.newaxis] + np.array([-0.5, 0.5])) * d_omega
        edges = np.clip(edges, omega_lo, omega_hi)
        edges[0, 0], edges[-1, 1] = omega_lo, omega_hi
        self.amplitude = np.sqrt(2.0 * np.maximum(ore_b176_alignment_integral(edges[:, 0], edges[:, 1], level), 0.0))
        self.phase = np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi, n_components)

        # inverse real FFT: irfft(X)[n] = sum_m Re(2 X_m / N exp(2 pi i m n / N)) for 0 < m < N / 2
        n_min = math.ceil(points_per_wavelength * self.period_m / lam_min)
        n_grid = scipy.fft.next_fast_len(n_min, real=True)
        n_grid = max(n_grid, 2 * int(m[-1]) + 2)
        h = self.period_m / n_grid
        spectrum = np.zeros(n_grid // 2 + 1, dtype=complex)
        np.add.at(spectrum, m, 0.5 * n_grid * self.amplitude * np.exp(1j * self.phase))
        i_omega = np.zeros(n_grid // 2 + 1, dtype=complex)
        i_omega[m] = 1j * self.omega
        nodes = scipy.fft.irfft(np.vstack([spectrum, spectrum * i_omega, spectrum * i_omega * i_omega]), n_grid)
        nodes[1] *= h
        nodes[2] *= h * h
        self._nodes = np.ascontiguousarray(nodes.T)  # interleaved (N, 3): see _faded_hermite5_into
        self.grid_step_m = h

        if scaling == "spectrum":
            self.K = 1.0
        else:
            peak = self._peak_unscaled()
            self.K = self.zeta_adm_m / peak if peak > 0.0 else 0.0

    @property
    def nbytes(self) -> int:
        """Memory held by the grid and the component arrays, bytes."""
        return self._nodes.nbytes + self.omega.nbytes + self.amplitude.nbytes + self.phase.nbytes

    def _faded(self, s: np.ndarray, r0: np.ndarray, r1: np.ndarray, r2: np.ndarray):
        """f(s) times the sum, with derivatives by the product rule; zero for s <= 0 (eq. 63)."""
        k = np.flatnonzero(s <= self.fade_in_m)  # beyond the fade f = 1, f' = f'' = 0: the sum itself
        if k.size == 0:
            return r0, r1, r2
        f, df, d2f = quintic_fade(s[k], self.fade_in_m)
        f[s[k] <= 0.0] = 0.0
        g0, g1, g2 = r0[k], r1[k], r2[k]
        r0, r1, r2 = r0.copy(), r1.copy(), r2.copy()
        r0[k], r1[k], r2[k] = f * g0, df * g0 + f * g1, d2f * g0 + 2.0 * df * g1 + f * g2
        return r0, r1, r2

    def _evaluate_scaled(self, s: np.ndarray, scale: float) -> np.ndarray:
        out = np.empty((3, s.size))
        _faded_hermite5_into(self._nodes, self.grid_step_m, self.fade_in_m, scale,
                             np.ascontiguousarray(s, dtype=np.float64).reshape(-1), out)
        return out

    def _evaluate_unscaled(self, s: np.ndarray):
        g, dg, d2g = self._evaluate_scaled(s, 1.0)
        return g, dg, d2g

    def _evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        g, dg, d2g = self._evaluate_scaled(s, self.K)
        return g, dg, d2g

    def _evaluate_into(self, s: np.ndarray, out: np.ndarray) -> None:
        _faded_hermite5_into(self._nodes, self.grid_step_m, self.fade_in_m, self.K,
                             np.ascontiguousarray(s, dtype=np.float64), out)

    def _peak_unscaled(self) -> float:
        """max |f sum| over [0, length_m]: the nodes, then refined around the highest ones."""
        h = self.grid_step_m
        n = np.arange(int(self.length_m / h) + 1)
        s = n * h
        g = self._nodes[n % self._nodes.shape[0], 0]  # the node values: the sum itself
        k = np.flatnonzero(s <= self.fade_in_m)
        f = quintic_fade(s[k], self.fade_in_m)[0]
        f[s[k] <= 0.0] = 0.0
        g[k] *= f
        g = np.abs(g)
        peak = float(g.max())
        if peak == 0.0:
            return 0.0
        # a maximum between nodes exceeds the node value by O((Omega h)^2): refine every node near the
        # top on 21 points across its two intervals, then one Newton step on g' = 0 from the best point
        near = np.flatnonzero(g >= (1.0 - 1e-2) * peak)
        sk = np.clip(s[near, None] + np.linspace(-h, h, 21), 0.0, self.length_m)  # (near, 21)
        gk, dgk, d2gk = (a.reshape(sk.shape) for a in self._evaluate_unscaled(sk.ravel()))
        rows = np.arange(near.size)
        best = np.argmax(np.abs(gk), axis=1)
        peak = max(peak, float(np.abs(gk[rows, best]).max()))
        newton = d2gk[rows, best] != 0.0
        if newton.any():
            r, b, sn = rows[newton], best[newton], s[near[newton]]
            s_star = np.clip(sk[r, b] - dgk[r, b] / d2gk[r, b], np.maximum(0.0, sn - h),
                             np.minimum(self.length_m, sn + h))
            peak = max(peak, float(np.abs(self._evaluate_unscaled(s_star)[0]).max()))
        return peak

    def evaluate_direct(self, s: np.ndarray, block: int = 512) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """zeta, dzeta/ds, d2zeta/ds2 from the direct sum of eq. (60), for validation.

        Costs len(s) x n_components cosines and sines; use on a few thousand points.

        Parameters
        ----------
        s : array_like, shape (n,)
            Track abscissae, m.
        block : int
            Points summed at a time.

        Returns
        -------
        zeta, dzeta_ds, d2zeta_ds2 : ndarray, shape (n,)
        """
        s = np.asarray(s, dtype=float).reshape(-1)
        r = np.empty((3, s.size))
        u1 = self.amplitude * self.omega
        u2 = u1 * self.omega
        for start in range(0, s.size, block):
            arg = np.outer(s[start:start + block], self.omega) + self.phase
            cos, sin = np.cos(arg), np.sin(arg)
            r[0, start:start + block] = cos @ self.amplitude
            r[1, start:start + block] = -(sin @ u1)
            r[2, start:start + block] = -(cos @ u2)
        g, dg, d2g = self._faded(s, r[0], r[1], r[2])
        return self.K * g, self.K * dg, self.K * d2g


def zeta_adm_mm(spec, speed_kmh: float) -> float:
    """zeta_adm, mm, of a ``scenario.RandomTrack`` at a speed: its ``amplitude_limit_mm`` if given, else
    its ``amplitude_table`` preset for its quality."""
    if spec.amplitude_limit_mm is not None:
        return float(spec.amplitude_limit_mm)
    return alignment_limit_mm(spec.quality, speed_kmh, AMPLITUDE_TABLES[spec.amplitude_table])


def from_spec(spec, speed_ms: float, length_m: float) -> RandomIrregularity:
    """The irregularity of a ``scenario.RandomTrack`` (every option of the spec applied)."""
    return RandomIrregularity(zeta_adm_mm(spec, speed_ms * 3.6) * 1e-3, length_m, seed=spec.seed,
                              fade_in_m=spec.fade_in_m, level=QUALITY_SPECTRUM_LEVEL[spec.quality],
                              wavelength_band_m=tuple(spec.wavelength_band_m), scaling=spec.scaling)
