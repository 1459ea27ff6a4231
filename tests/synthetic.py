"""Synthetic time series for tests of the outputs (figures, report): known sinusoids at the paper's
three carbody frequencies, no simulator involved."""

import numpy as np

from raildyn_core.post.timeseries import TimeSeries


def synthetic_series(scale: float, fs: float = 200.0, duration_s: float = 10.0) -> TimeSeries:
    t = np.arange(int(fs * duration_s)) / fs
    acc = scale * np.vstack([0.02 * np.sin(2 * np.pi * f * t) for f in (0.46, 0.78, 1.21)])
    creep = scale * 1e-3 * np.abs(np.vstack([np.sin(2 * np.pi * 0.46 * t + k) for k in range(8)]))
    zeta = np.vstack([np.sin(2 * np.pi * 0.46 * (t - 0.1 * j)) for j in range(4)])
    # wheel forces: the static 57.6 kN wheel load, +-gamma tread force and a small sinusoid (N)
    q = 57_600.0 + scale * 500.0 * np.vstack([(-1) ** k * np.sin(2 * np.pi * 0.78 * t) for k in range(8)])
    y = np.vstack([(-1) ** (k + 1) * 600.0 + scale * 800.0 * np.sin(2 * np.pi * 0.46 * t + k // 2)
                   for k in range(8)])
    return TimeSeries(t, acc, creep, zeta, 0.1 * zeta, np.zeros((4, t.size)), wheel_y_n=y, wheel_q_n=q)
