"""Time series of one model run, sampled at the output rate, and their compact storage."""

from __future__ import annotations

import io
from dataclasses import dataclass, field

import numpy as np

#: Contact order used in every per-contact array: wheel 1 and 2 of wheelset 1, then wheelset 2, ...
CONTACT_LABELS = tuple(f"w{j}_{k}" for j in range(1, 5) for k in (1, 2))
#: The three carbody points every acceleration is given at: the one home of this tuple.
POINTS = ("centre", "front", "rear")
#: The models by name in tables; MODEL_LABELS adds the contact law, for figure legends.
MODEL_NAMES = {"linear": "linear", "nonlinear": "non-linear"}
CONTACT_LAWS = {"linear": "Kalker", "nonlinear": "Polach"}
MODEL_LABELS = {m: f"{name} ({CONTACT_LAWS[m]})" for m, name in MODEL_NAMES.items()}
#: wheel 1 of each wheelset is on the +y side, the right one looking in the running direction
WHEEL_SIDES = ("right", "left")


#: fields of a TimeSeries that are not stored (see ``creepage_components``)
TRANSIENT = ("creepage_components",)


@dataclass
class TimeSeries:
    """Sampled output of one run.

    Attributes
    ----------
    t_s : ndarray, shape (n,)
        Time, s.
    acc : ndarray, shape (3, n)
        Carbody lateral acceleration at the centre, above the front and above the rear bogie, m/s^2.
    creepage : ndarray, shape (8, n)
        Creepage sqrt(nu_x^2 + nu_y^2), eq. (55), per contact in ``CONTACT_LABELS`` order.
    zeta_mm : ndarray, shape (4, n)
        Track lateral irregularity seen by each wheelset, mm.
    y_rel_mm : ndarray, shape (4, n)
        Wheelset lateral displacement relative to the track, y_w - zeta, mm.
    flange_force_n : ndarray, shape (4, n)
        Flange reaction Y_sigma per wheelset, eq. (10), N.
    wheel_y_n, wheel_q_n : ndarray, shape (8, n), or None
        Lateral force Y and vertical force Q of the rail on each wheel, N, per contact in
        ``CONTACT_LABELS`` order (wheel 1 right, wheel 2 left; Y > 0 toward the right rail; see
        ``safety``). None for series stored before they were recorded.
    creepage_components : ndarray, shape (12, n), or None
        The linear run's creepages nu_x1, nu_x2, nu_y per wheelset (its ``creepage`` output rows), from
        which ``fidelity`` forms Kalker's creep forces. Not stored (``to_npz_bytes`` leaves it out: it is
        only needed while ``"models": ["auto"]`` decides); None for the non-linear model.
    """

    t_s: np.ndarray
    acc: np.ndarray
    creepage: np.ndarray
    zeta_mm: np.ndarray
    y_rel_mm: np.ndarray
    flange_force_n: np.ndarray
    wheel_y_n: np.ndarray | None = None
    wheel_q_n: np.ndarray | None = None
    creepage_components: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def creepage_per_wheelset(self) -> np.ndarray:
        """shape (4, n): the larger creepage of the two wheels of each wheelset."""
        return np.maximum(self.creepage[0::2], self.creepage[1::2])

    def to_npz_bytes(self) -> bytes:
        """The series as an .npz archive, stored without compression: zlib shrank these float64 rows by
        only 17-19 % and cost more than the run (60 s of the non-linear model: 200 ms to compress, the
        run itself about 90 ms; 2.8 ms stored). ``from_npz_bytes`` reads either kind."""
        buf = io.BytesIO()
        np.savez(buf, **{k: getattr(self, k) for k in self.__dataclass_fields__
                         if getattr(self, k) is not None and k not in TRANSIENT})
        return buf.getvalue()

    @classmethod
    def from_npz_bytes(cls, data: bytes) -> TimeSeries:
        with np.load(io.BytesIO(data)) as z:
            return cls(**{k: z[k] for k in cls.__dataclass_fields__ if k in z.files})

    def columns(self) -> dict[str, np.ndarray]:
        """Flat named columns (for CSV and JSON): time, three accelerations, creepage per wheelset,
        track alignment per wheelset, and Y, Q per wheel in kN (``y_w1_right_kn``, ...)."""
        cols = {"t_s": self.t_s}
        for i, p in enumerate(POINTS):
            cols[f"acc_{p}_ms2"] = self.acc[i]
        cpw = self.creepage_per_wheelset
        for j in range(4):
            cols[f"creepage_w{j + 1}"] = cpw[j]
        for j in range(4):
            cols[f"zeta_w{j + 1}_mm"] = self.zeta_mm[j]
        if self.wheel_y_n is not None and self.wheel_q_n is not None:
            for i in range(8):
                side = f"w{i // 2 + 1}_{WHEEL_SIDES[i % 2]}"
                cols[f"y_{side}_kn"] = self.wheel_y_n[i] / 1e3
                cols[f"q_{side}_kn"] = self.wheel_q_n[i] / 1e3
        return cols
