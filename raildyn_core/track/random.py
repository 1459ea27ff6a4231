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
    reading); ``"uic518"``: the leaflet's speed bands (``spectrum.UIC518_ALIGNMENT_LIMITS_MM``, e.g. 8 mm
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

The track type ``random`` (:class:`RandomTrack`, the request) is registered here.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from raildyn_core.request_base import JsonInt
from raildyn_core.track.base import Irregularity
from raildyn_core.track.spec import TrackSpec, register
from raildyn_core.track.spectrum import QUALITY_SPECTRUM_LEVEL, SCALINGS, ore_b176_alignment_integral, zeta_adm_mm


def _hermite():
    """The compiled interpolation (``track.hermite``), imported on first use: it brings numba, which the
    scenario schema (this module's track type) must not cost the API's start-up."""
    from raildyn_core.track import hermite

    return hermite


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

#: Most grid nodes of one realisation (its table is 48 bytes a node: 400 MB). The widest band (1-1000 m) on
#: the longest run the service admits (600 s at 400 km/h, 67 km) needs 2 M; a band so narrow that its
#: MIN_COMPONENTS spread over one period of 5e8 m (999-1000 m) asked for 15 M nodes, 0.7 GB and 14 s a seed.
MAX_GRID_NODES = 2 ** 23


def component_step(lam_min: float, lam_max: float, n_components: int) -> float:
    """dOmega, rad/m, of n components across the band; the realisation's period is 2 pi / dOmega."""
    return (2.0 * math.pi / lam_min - 2.0 * math.pi / lam_max) / n_components


def grid_nodes(period: float, lam_min: float, points_per_wavelength: int = DEFAULT_POINTS_PER_WAVELENGTH) -> int:
    """Fewest grid nodes over one period at points_per_wavelength per shortest wavelength."""
    return math.ceil(points_per_wavelength * period / lam_min)


def _grid_too_large(lam_min: float, lam_max: float, n_components: int, period: float, nodes: int) -> str | None:
    if nodes <= MAX_GRID_NODES:
        return None
    return (f"the band {lam_min:g}-{lam_max:g} m is too narrow for the generator: its {n_components} components "
            f"repeat only after {period:.3g} m, a grid of {nodes:.3g} nodes (at most {MAX_GRID_NODES}); widen the band")


def too_narrow(lam_min: float, lam_max: float, n_components: int = MIN_COMPONENTS,
               points_per_wavelength: int = DEFAULT_POINTS_PER_WAVELENGTH) -> str | None:
    """Why the band cannot be generated (its grid over MAX_GRID_NODES), or None. At MIN_COMPONENTS this
    depends on the band alone: bands with shortest / longest above 1 - 15000 / 2^23 (0.9982)."""
    period = 2.0 * math.pi / component_step(lam_min, lam_max, n_components)
    return _grid_too_large(lam_min, lam_max, n_components, period, grid_nodes(period, lam_min, points_per_wavelength))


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
        ORE B176 level (see ``spectrum.QUALITY_SPECTRUM_LEVEL``); with ``"paper"`` scaling it only changes the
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
        d_omega = component_step(lam_min, lam_max, n_components)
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

        # here, not at the top: the scenario schema imports this module (its RandomTrack), and a process
        # that only validates scenarios (the API) need not load scipy.fft
        import scipy.fft

        # inverse real FFT: irfft(X)[n] = sum_m Re(2 X_m / N exp(2 pi i m n / N)) for 0 < m < N / 2
        n_min = grid_nodes(self.period_m, lam_min, points_per_wavelength)
        if (why := _grid_too_large(lam_min, lam_max, n_components, self.period_m, n_min)) is not None:
            raise ValueError(f"track.wavelength_band_m: {why}")
        n_grid = scipy.fft.next_fast_len(n_min, real=True)
        n_grid = max(n_grid, 2 * int(m[-1]) + 2)
        h = self.period_m / n_grid
        # the three spectra (value, slope and curvature per node spacing h) set at the components' bins
        # only: the grid has some 30 times more bins than there are components
        coef = 0.5 * n_grid * self.amplitude * np.exp(1j * self.phase)
        i_omega_h = 1j * self.omega * h
        # column per spectrum: the transform along axis 0 writes the interleaved (N, 3) nodes that
        # hermite.hermite5_table_into reads, without a transposing copy (a quarter of the track's build)
        spectra = np.zeros((n_grid // 2 + 1, 3), dtype=complex)
        distinct = bool(np.all(np.diff(m) > 0))  # not where the band's low end was clipped to Omega = dOmega
        for col, c in enumerate((coef, coef * i_omega_h, coef * i_omega_h * i_omega_h)):
            if distinct:
                spectra[m, col] = c
            else:
                np.add.at(spectra[:, col], m, c)
        nodes = np.ascontiguousarray(scipy.fft.irfft(spectra, n_grid, axis=0))  # already C-ordered
        # the evaluation reads one row of quintic coefficients per interval (hermite.hermite5_table_into):
        # twice the nodes' memory, a quarter off every evaluation (the linear march's 240,000 per 300 s)
        self._table = np.empty((n_grid, 6))
        _hermite().hermite5_table_into(nodes, self._table)
        self.grid_step_m = h

        if scaling == "spectrum":
            self.K = 1.0
        else:
            peak = self._peak_unscaled()
            self.K = self.zeta_adm_m / peak if peak > 0.0 else 0.0

    @property
    def nbytes(self) -> int:
        """Memory held by the grid and the component arrays, bytes."""
        return self._table.nbytes + self.omega.nbytes + self.amplitude.nbytes + self.phase.nbytes

    def _fade(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(k, f, f', f''): the indices of s within the fade and the fade there, zero for s <= 0 (eq. 63);
        beyond the fade f = 1, f' = f'' = 0: the sum itself."""
        k = np.flatnonzero(s <= self.fade_in_m)
        f, df, d2f = _hermite().quintic_fade(s[k], self.fade_in_m)
        f[s[k] <= 0.0] = 0.0
        return k, f, df, d2f

    def _evaluate_scaled(self, s: np.ndarray, scale: float) -> np.ndarray:
        out = np.empty((3, s.size))
        _hermite().faded_hermite5_into(self._table, self.grid_step_m, self.fade_in_m, scale,
                             np.ascontiguousarray(s, dtype=np.float64).reshape(-1), out)
        return out

    def _evaluate_unscaled(self, s: np.ndarray):
        g, dg, d2g = self._evaluate_scaled(s, 1.0)
        return g, dg, d2g

    def _evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        g, dg, d2g = self._evaluate_scaled(s, self.K)
        return g, dg, d2g

    def inputs_into(self, s_front: np.ndarray, offsets: np.ndarray, speed_ms: float, U: np.ndarray) -> None:
        _hermite().faded_hermite5_inputs_into(self._table, self.grid_step_m, self.fade_in_m, self.K,
                                   np.ascontiguousarray(s_front, dtype=np.float64),
                                   np.ascontiguousarray(offsets, dtype=np.float64), float(speed_ms), U)

    def _evaluate_into(self, s: np.ndarray, out: np.ndarray) -> None:
        _hermite().faded_hermite5_into(self._table, self.grid_step_m, self.fade_in_m, self.K,
                             np.ascontiguousarray(s, dtype=np.float64), out)

    def _peak_unscaled(self) -> float:
        """max |f sum| over [0, length_m]: the nodes, then refined around the highest ones."""
        h = self.grid_step_m
        n_nodes = int(self.length_m / h) + 1
        values = self._table[:, 0]  # the node values: the sum itself
        if n_nodes <= values.size:  # the default: the period covers the track
            g = np.abs(values[:n_nodes])
        else:
            g = np.abs(values[np.arange(n_nodes) % values.size])
        n_fade = min(n_nodes, int(self.fade_in_m / h) + 2)  # the fade acts on these nodes alone
        k, f, _, _ = self._fade(np.arange(n_fade) * h)
        g[k] *= f
        peak = float(g.max())
        if peak == 0.0:
            return 0.0
        # a maximum between nodes exceeds the node value by O((Omega h)^2): refine every node near the
        # top on 21 points across its two intervals, then one Newton step on g' = 0 from the best point
        near = np.flatnonzero(g >= (1.0 - 1e-2) * peak)
        s = near * h
        sk = np.clip(s[:, None] + np.linspace(-h, h, 21), 0.0, self.length_m)  # (near, 21)
        gk, dgk, d2gk = (a.reshape(sk.shape) for a in self._evaluate_unscaled(sk.ravel()))
        rows = np.arange(near.size)
        best = np.argmax(np.abs(gk), axis=1)
        peak = max(peak, float(np.abs(gk[rows, best]).max()))
        newton = d2gk[rows, best] != 0.0
        if newton.any():
            r, b, sn = rows[newton], best[newton], s[newton]
            s_star = np.clip(sk[r, b] - dgk[r, b] / d2gk[r, b], np.maximum(0.0, sn - h),
                             np.minimum(self.length_m, sn + h))
            peak = max(peak, float(np.abs(self._evaluate_unscaled(s_star)[0]).max()))
        return peak


def from_spec(spec: RandomTrack, speed_ms: float, length_m: float) -> RandomIrregularity:
    """The irregularity of a :class:`RandomTrack` (every option of the spec applied)."""
    lo, hi = spec.wavelength_band_m  # two items (the schema's min and max length)
    return RandomIrregularity(zeta_adm_mm(spec, speed_ms * 3.6) * 1e-3, length_m, seed=spec.seed,
                              fade_in_m=spec.fade_in_m, level=QUALITY_SPECTRUM_LEVEL[spec.quality],
                              wavelength_band_m=(lo, hi), scaling=spec.scaling)


@register
class RandomTrack(TrackSpec):
    """Pseudo-random alignment, eq. (60)-(63): ORE B176 spectrum scaled to the UIC 518 limit."""

    type: Literal["random"]
    quality: Literal["QN1", "QN2"] = "QN1"
    seed: JsonInt = Field(default=0, ge=0, le=2**32 - 1, description="seed of the random phases")
    length_m: float | None = Field(default=None, gt=0, le=200_000,
                                   description="track length, m (default: speed x duration)")
    amplitude_limit_mm: float | None = Field(default=None, gt=0, le=100,
                                             description="zeta_adm, mm, overriding the quality preset")
    fade_in_m: float = Field(default=50.0, ge=0, le=10_000, description="L_0 of eq. (62), m")
    scaling: Literal["paper", "spectrum"] = Field(
        default="paper", description="'paper': eq. (61), max |zeta| = zeta_adm; 'spectrum': the ORE B176 "
        "level of the quality, unscaled (a sample of the PSD)")
    wavelength_band_m: list[float] = Field(
        default_factory=lambda: [3.0, 150.0], min_length=2, max_length=2,
        description="[shortest, longest] wavelength of the components, m (1-1000 m; either order)")
    amplitude_table: Literal["paper", "uic518"] = Field(
        default="paper", description="zeta_adm preset with 'paper' scaling: 'paper' 4 / 6 mm (QN1 / QN2), "
        "'uic518' the UIC 518 speed bands")

    @field_validator("wavelength_band_m")
    @classmethod
    def _band(cls, v: list[float]) -> list[float]:
        lo, hi = sorted(v)  # its two ends in either order (JSON Schema can state that, not an order)
        if not (1.0 <= lo < hi <= 1000.0):
            raise ValueError(f"wavelength_band_m must be two different wavelengths within 1-1000 m, got {v}")
        if (why := too_narrow(lo, hi)) is not None:  # at the fewest components: whatever the track's length
            raise ValueError(why)
        return [lo, hi]  # stored as [shortest, longest], so either order gives the same scenario id

    def irregularity(self, speed_ms: float, duration_s: float) -> RandomIrregularity:
        length_m = self.length_m if self.length_m is not None else speed_ms * duration_s
        return from_spec(self, speed_ms, length_m)  # scaling, band and amplitude table applied there

    def front_wheelset_start(self, a_c: float, a_b: float) -> float:
        return 0.0  # the origin of eq. (63)

    def default_duration_s(self, speed_ms: float) -> float:
        return (self.length_m / speed_ms) if self.length_m is not None else 60.0

    def describe(self, speed_ms: float) -> str:
        return f"random track {self.quality} (seed {self.seed})"


__all__ = ["DEFAULT_POINTS_PER_WAVELENGTH", "DEFAULT_WAVELENGTH_BAND_M", "MIN_COMPONENTS", "RandomIrregularity",
           "RandomTrack", "from_spec"]
