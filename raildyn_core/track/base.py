"""The base class of every track irregularity (its own module, so that the track types can import it
without importing the package that imports them)."""

from __future__ import annotations

import numpy as np

__all__ = ["Irregularity"]


class Irregularity:
    """Lateral alignment zeta(s) of one track, with dzeta/ds and d2zeta/ds2.

    Rules for a subclass: implement ``_evaluate(s)`` for a 1-D float array ``s`` (m) and return the
    three arrays ``zeta`` (m), ``dzeta/ds`` (-), ``d2zeta/ds2`` (1/m) of the same shape, zero where the
    track is ideal. It must not change the object: the same instance serves every wheelset and both
    vehicle models. :meth:`evaluate` handles shapes and splits long inputs into blocks, so
    ``_evaluate`` may allocate temporaries proportional to its input.
    """

    #: points handed to ``_evaluate`` at a time: bounds its temporaries to a few tens of MB even for
    #: the 4 x 1.2 million abscissae of a 300 s run at a 0.25 ms step.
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
            self._evaluate_into(flat[start:stop], out[:, start:stop])
        return out[0].reshape(s.shape), out[1].reshape(s.shape), out[2].reshape(s.shape)

    def inputs_into(self, s_front: np.ndarray, offsets: np.ndarray, speed_ms: float, U: np.ndarray) -> None:
        """The linear march's input rows, U[k] = [zeta_j, V dzeta/ds_j] (j = 1..4) at s_front[k] - offsets[j]
        (U (len(s_front), 8)): what ``track.wheelset_excitation`` gives, laid out per step. A subclass with
        a compiled evaluation overrides this to write U in one pass."""
        zeta, dzeta, _ = self.evaluate(s_front[np.newaxis, :] - offsets[:, np.newaxis])
        n_w = offsets.size
        U[:, :n_w] = zeta.T
        U[:, n_w:] = (dzeta * speed_ms).T

    def _evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _evaluate_into(self, s: np.ndarray, out: np.ndarray) -> None:
        """Write ``_evaluate(s)`` into the rows of ``out`` (3, len(s)); a subclass with a compiled
        evaluation overrides this to skip the temporaries."""
        out[0], out[1], out[2] = self._evaluate(s)
