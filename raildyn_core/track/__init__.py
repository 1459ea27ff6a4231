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

from raildyn_core.schema import scenario
from raildyn_core.track.base import Irregularity
from raildyn_core.track.harmonic import HarmonicIrregularity
from raildyn_core.track.isolated import IsolatedIrregularity
from raildyn_core.track.measured import MeasuredIrregularity
from raildyn_core.track.random import RandomIrregularity, from_spec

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
        Track model from :mod:`raildyn_core.schema.scenario` (amplitudes in mm), or a dict that validates as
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
        if spec.track_id is not None:
            raise ValueError("track.track_id: a stored track is resolved by the service when it admits the "
                             "scenario; offline, 'raildyn track import FILE.csv' writes the samples")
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
