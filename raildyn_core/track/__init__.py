"""Lateral alignment irregularity of the track, paper section 5 a-c, eq. (56)-(63).

One :class:`Irregularity` subclass per track type gives zeta(s) and its first two derivatives along
the track; :func:`wheelset_excitation` turns it into the time signals seen by the four wheelsets.

Conventions
-----------
- s is the track abscissa in metres, zeta the lateral alignment in metres (scenario amplitudes are in
  mm and are converted here, once).
- Wheelset j (1..4) is at s_j(t) = s0 + V t - offset_j with offsets [0, 2 a_b, 2 a_c, 2 a_c + 2 a_b]
  (eq. (59), (63)); :func:`front_wheelset_start` gives s0 for each track type, so that, e.g., the
  harmonic track reproduces eq. (57)-(58) with the vehicle centre at s = V t.
- Time derivatives follow from the constant speed: dzeta/dt = V dzeta/ds, d2zeta/dt2 = V^2 d2zeta/ds2.
"""

from __future__ import annotations

import math

import numpy as np

from .. import scenario

__all__ = [
    "Irregularity",
    "HarmonicIrregularity",
    "IsolatedIrregularity",
    "RandomIrregularity",
    "MeasuredIrregularity",
    "build_irregularity",
    "front_wheelset_start",
    "wheelset_offsets",
    "wheelset_excitation",
]


class Irregularity:
    """Lateral alignment zeta(s) of one track, with dzeta/ds and d2zeta/ds2.

    Rules for a subclass: implement ``_evaluate(s)`` for a 1-D float array ``s`` (m) and return the
    three arrays ``zeta`` (m), ``dzeta/ds`` (-), ``d2zeta/ds2`` (1/m) of the same shape, zero where the
    track is ideal. It must not change the object: the same instance serves every wheelset and both
    vehicle models. :meth:`evaluate` handles shapes and splits long inputs into blocks, so
    ``_evaluate`` may allocate temporaries proportional to its input.
    """

    #: points handed to ``_evaluate`` at a time: bounds its temporaries to a few tens of MB even for
    #: the 4 x 1.2 million abscissae of a 300 s run at 0.25 ms.
    block_size = 1 << 17

    def evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """zeta (m), dzeta/ds (-), d2zeta/ds2 (1/m) at track abscissae s (m); zero where the track is ideal.

        Parameters
        ----------
        s : array_like, any shape
            Track abscissae, m.

        Returns
        -------
        zeta, dzeta_ds, d2zeta_ds2 : ndarray, same shape as ``s``
            Alignment (m) and its first (-) and second (1/m) derivatives along the track.
        """
        s = np.asarray(s, dtype=float)
        flat = s.reshape(-1)
        out = np.empty((3, flat.size))
        for start in range(0, flat.size, self.block_size):
            stop = min(start + self.block_size, flat.size)
            z, dz, ddz = self._evaluate(flat[start:stop])
            out[0, start:stop] = z
            out[1, start:stop] = dz
            out[2, start:stop] = ddz
        return out[0].reshape(s.shape), out[1].reshape(s.shape), out[2].reshape(s.shape)

    def _evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError


# The subclasses import Irregularity from this package, so they come after it.
from .harmonic import HarmonicIrregularity  # noqa: E402
from .isolated import IsolatedIrregularity  # noqa: E402
from .measured import MeasuredIrregularity  # noqa: E402
from .random import RandomIrregularity, from_spec  # noqa: E402


def _finite_positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return value


def build_irregularity(spec: scenario.Track, speed_ms: float, duration_s: float) -> Irregularity:
    """The irregularity of a scenario track spec.

    Parameters
    ----------
    spec : HarmonicTrack, IsolatedTrack, RandomTrack or MeasuredTrack
        Track model from :mod:`raildyn_core.scenario` (amplitudes in mm), or a dict that validates as
        one of them.
    speed_ms : float
        Vehicle speed V, m/s: sets Lambda = V / f for a harmonic track given by its frequency, the
        speed band of the UIC 518 limit and, with ``duration_s``, the default random track length.
    duration_s : float
        Simulated time, s.

    Returns
    -------
    Irregularity

    Raises
    ------
    ValueError
        For a non-positive or non-finite speed or duration, and for measured samples that are not
        finite (the message names the field and index).
    """
    speed_ms = _finite_positive("speed_ms", speed_ms)
    duration_s = _finite_positive("duration_s", duration_s)
    if isinstance(spec, dict):
        from pydantic import TypeAdapter

        spec = TypeAdapter(scenario.Track).validate_python(spec)

    if isinstance(spec, scenario.HarmonicTrack):
        return HarmonicIrregularity(spec.amplitude_mm * 1e-3, spec.wavelength_at(speed_ms))
    if isinstance(spec, scenario.IsolatedTrack):
        return IsolatedIrregularity(spec.amplitude_mm * 1e-3, spec.length_m, spec.start_m)
    if isinstance(spec, scenario.RandomTrack):
        length_m = spec.length_m if spec.length_m is not None else speed_ms * duration_s
        return from_spec(spec, speed_ms, length_m)  # scaling, band and amplitude table applied there
    if isinstance(spec, scenario.MeasuredTrack):
        x = np.asarray(spec.x_m, dtype=float)
        z = np.asarray(spec.zeta_mm, dtype=float)
        for name, values in (("x_m", x), ("zeta_mm", z)):
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                raise ValueError(f"track.{name}[{bad[0]}] = {values[bad[0]]} is not a finite number "
                                 f"({bad.size} non-finite value(s) in {name})")
        return MeasuredIrregularity(x, z * 1e-3)
    raise TypeError(f"not a track spec: {type(spec).__name__}")


def front_wheelset_start(spec: scenario.Track, a_c: float, a_b: float) -> float:
    """Abscissa s0 (m) of the front wheelset at t = 0 for this track type.

    Harmonic: a_c + a_b, so that the vehicle centre is at s = V t and eq. (57)-(58) hold exactly.
    Isolated and random: 0, the origin of eq. (59) and (63). Measured: the first sample, x_m[0].

    Parameters
    ----------
    spec : scenario track model
    a_c, a_b : float
        Half distances between the bogie pivots and between the axles of a bogie, m.
    """
    if isinstance(spec, scenario.HarmonicTrack):
        return float(a_c + a_b)
    if isinstance(spec, (scenario.IsolatedTrack, scenario.RandomTrack)):
        return 0.0
    if isinstance(spec, scenario.MeasuredTrack):
        return float(spec.x_m[0])
    raise TypeError(f"not a track spec: {type(spec).__name__}")


def wheelset_offsets(a_c: float, a_b: float) -> np.ndarray:
    """Distances (m) of wheelsets 1..4 behind the front one, [0, 2 a_b, 2 a_c, 2 a_c + 2 a_b], shape (4,)."""
    return np.array([0.0, 2.0 * a_b, 2.0 * a_c, 2.0 * a_c + 2.0 * a_b])


def wheelset_excitation(irr: Irregularity, t: np.ndarray, speed_ms: float, a_c: float, a_b: float,
                        s0: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Alignment under each wheelset over time, eq. (57)-(59), (63).

    Parameters
    ----------
    irr : Irregularity
    t : array_like, shape (n,)
        Times, s.
    speed_ms : float
        Vehicle speed V, m/s.
    a_c, a_b : float
        Half distances between the bogie pivots and between the axles of a bogie, m.
    s0 : float
        Abscissa of the front wheelset at t = 0, m (see :func:`front_wheelset_start`).

    Returns
    -------
    zeta, dzeta_dt, d2zeta_dt2 : ndarray, shape (4, n)
        For wheelsets 1..4 at s_j = s0 + V t - offset_j: zeta (m), V dzeta/ds (m/s),
        V^2 d2zeta/ds2 (m/s^2).
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t must be one-dimensional, got shape {t.shape}")
    s = (s0 + speed_ms * t)[np.newaxis, :] - wheelset_offsets(a_c, a_b)[:, np.newaxis]
    zeta, dzeta, d2zeta = irr.evaluate(s)
    dzeta *= speed_ms
    d2zeta *= speed_ms * speed_ms
    return zeta, dzeta, d2zeta
