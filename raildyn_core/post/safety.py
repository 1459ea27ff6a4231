"""Wheel-rail forces Y and Q of every wheel, and their running-safety summary against EN 14363.

Conventions (both models)
-------------------------
- Axes are the track's: y lateral, positive toward the **right rail** looking in the running
  direction; z vertical. Wheel 1 of each wheelset (the paper's upper signs, the +y side) is the
  **right** wheel, wheel 2 the left one; wheelsets are numbered 1-4 from the front.
- Y and Q are the forces of the rail on the wheel in track axes: Y the lateral component of the creep
  force plus that of the normal force plus, on the wheel whose flange is in contact, the flange
  reaction Y_sigma of (10); Q the vertical component. Y > 0 pushes the wheel toward the right rail.
  At rest on an ideal track the normal force of a conical tread pushes each wheel toward the track
  centre (Y_right < 0 < Y_left), less the static spin creep force, and the two cancel: sum Y = 0.

Non-linear model: (14)-(15) with the normal loads N_1, N_2 that the load-transfer iteration (37)
converged to, recorded by the RK4 loop at each output sample, and the creep forces of Polach's law
re-evaluated at the recorded state (the same functions the kernel calls).

Linear model: its own linear equations. N_1,2 = Q_w +- c_j / (2 (e_w - r_w gamma_w)) (47) with c_j of
(48), T_y,1,2 = -Q_w (chi_y nu_y + chi_s nu_s,1,2) (39)-(41), small angles. The lateral force splits as

    Y_1,2 = L -+ N_1,2 gamma_w (1 - chi_s),
    L = -Q_w [chi_y nu_y + chi_s (r_w alpha_w' / V - eps_w d / e_w) + eps_r d / e_w],

whose sum is exactly the lateral force of ``models.linear.wheelset_linear_forces``, and Q from the
vertical balance (11) and the roll balance (12) (the linear model's c_j, no roll inertia):
Q_1,2 = Q_w +- (c_j - r_w (Y_1 + Y_2)) / (2 e_w). (47) is this balance with the lateral force reduced
to its load-transfer part; the full balance is what the non-linear loads satisfy, and at small
amplitude the r_w sum Y term is as large as c_j. Both are affine in the state and the input:
``linear_force_rows`` gives them as output rows Y = C x + D u + y0, like the accelerations. The linear
model has no flange force.

Summary (EN 14363:2016, Railway applications - Testing and simulation for the acceptance of running
characteristics of railway vehicles): the derailment quotient Y/Q of every wheel, limit 0.8; the
track shift force sum Y = Y_1 + Y_2 of every wheelset (Prud'homme), limit 10 + 2 Q_0 / 3 kN with
2 Q_0 the static axle load in kN; both evaluated by the standard on the 2 m sliding mean of the
signal. Each value is given raw (largest sample) and as the 2 m sliding mean (``*_sliding_mean``);
``within_limits`` applies the limits to the sliding means, as the standard does, and
``within_limits_raw`` to the raw samples. Y/Q is taken as |Y| / Q (both directions of Y), which is
conservative: the standard's quotient is that of the flanging wheel, pushed toward the track centre.
The standard's processing (20 Hz low-pass, 2 m means sampled every 0.5 m, the 0.15 % / 99.85 %
percentiles per section, the stability criterion, Nadal's quotient) is in ``en14363.py``, added to the
block as ``percentiles``, ``stability`` and ``nadal``; the values above stay as they were.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from raildyn_core.contact.flange import flange_force
from raildyn_core.contact.geometry import contact_angles, creepages
from raildyn_core.contact.normal_load import load_transfer_moment, wheel_forces
from raildyn_core.contact.polach import creep_forces
from raildyn_core.models.linear import N_INPUT, kalker_constants
from raildyn_core.models.params import N_Q, N_STATE, Params, as_params, bogie_of_wheelset, wheelset_index
from raildyn_core.post import en14363
from raildyn_core.post.spectra import window_indices
from raildyn_core.post.timeseries import WHEEL_SIDES, TimeSeries
from raildyn_core.schema.scenario import Safety

#: EN 14363:2016, derailment quotient limit (Y/Q)_lim.
Y_Q_LIMIT = 0.8
#: EN 14363:2016, length of the sliding mean applied to Y/Q and to sum Y, m.
WINDOW_M = 2.0
SIDES = WHEEL_SIDES  # wheel 1, wheel 2 of each wheelset


def sum_y_limit_kn(q0_n: float) -> float:
    """EN 14363:2016 track shift force limit (sum Y)_lim = 10 + 2 Q_0 / 3 kN, 2 Q_0 the static axle load in kN."""
    return 10.0 + 2.0 * q0_n / 1e3 / 3.0


def wheel_label(contact: int) -> str:
    """'wheelset 1 right' for contact 0 (the CONTACT_LABELS order)."""
    return f"wheelset {contact // 2 + 1} {SIDES[contact % 2]}"


def window_samples(speed_ms: float, sample_rate_hz: float) -> int:
    """Samples in the EN 14363 2 m sliding-mean window: 2 m / V * f_s, at least one."""
    return max(1, int(round(WINDOW_M / speed_ms * sample_rate_hz)))


def sliding_mean(x: np.ndarray, n: int) -> np.ndarray:
    """Mean over every run of n consecutive samples along the last axis (full windows only, so the
    result has n - 1 fewer samples); a record shorter than n gives its overall mean."""
    x = np.asarray(x, dtype=float)
    n = min(n, x.shape[-1])
    c = np.cumsum(np.concatenate([np.zeros(x.shape[:-1] + (1,)), x], axis=-1), axis=-1)
    return (c[..., n:] - c[..., :-n]) / n


# ---------------------------------------------------------------- non-linear model


@njit(cache=True)
def _nonlinear_forces(X, z, zd, loads, P, Y, Q):
    V, r, e, Qw = P.V, P.r_w, P.e_w, P.Q_w
    for k in range(X.shape[1]):
        for j in range(4):
            w = wheelset_index(j)
            d = X[w, k] - z[j, k]
            gr1, gr2, gw1, gw2 = contact_angles(d, P.gamma_w, P.eps_r, P.eps_w, e)
            nx1, nx2, ny, ns1, ns2 = creepages(d, X[N_Q + w, k], X[w + 1, k], X[N_Q + w + 1, k],
                                               X[2 * N_Q + j, k], zd[j, k], gw1, gw2, V, r, e, P.gamma_e, P.lam)
            N1, N2 = loads[2 * j, k], loads[2 * j + 1, k]
            f1 = (N1 / Qw) ** (1.0 / 3.0)  # ellipse semi-axes grow as N^(1/3) (Hertz), as in normal_load
            f2 = (N2 / Qw) ** (1.0 / 3.0)
            _, ty1 = creep_forces(N1, P.a0 * f1, P.b0 * f1, nx1, ny, ns1, P.mu, P.G, P.C11, P.C22, P.C23)
            _, ty2 = creep_forces(N2, P.a0 * f2, P.b0 * f2, nx2, ny, ns2, P.mu, P.G, P.C11, P.C22, P.C23)
            Y[2 * j, k], Y[2 * j + 1, k], Q[2 * j, k], Q[2 * j + 1, k] = wheel_forces(
                ty1, ty2, N1, N2, math.cos(gr1), math.sin(gr1), math.cos(gr2), math.sin(gr2),
                flange_force(d, P.sigma, P.k_yr))


def nonlinear_wheel_forces(X: np.ndarray, z: np.ndarray, zd: np.ndarray, loads: np.ndarray,
                           P: Params | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Y, Q), each shape (8, n), N, rebuilt from the non-linear run's recorded states X (38, n), track
    zeta and zeta' (4, n) and normal loads (8, n) of the load-transfer iteration, with the creep forces
    recomputed at those loads. The run takes Y and Q from the iteration itself (``normal_load.AUX_Y_1``);
    this is the reference they are tested against."""
    n = X.shape[1]
    Y, Q = np.empty((8, n)), np.empty((8, n))
    _nonlinear_forces(np.ascontiguousarray(X), np.ascontiguousarray(z), np.ascontiguousarray(zd),
                      np.ascontiguousarray(loads), as_params(P), Y, Q)
    return Y, Q


# ---------------------------------------------------------------- linear model


def _linear_forces(x: np.ndarray, u: np.ndarray, params: Params | np.ndarray) -> np.ndarray:
    """[Y (8), Q (8)] of the linear model at state x, input u = [zeta (4), zeta' (4)]: affine."""
    P = as_params(params)
    V, r, e, Qw, gw = P.V, P.r_w, P.e_w, P.Q_w, P.gamma_w
    _, chi_y, chi_s = kalker_constants(P)
    out = np.empty(16)
    for j in range(4):
        w, k = wheelset_index(j), bogie_of_wheelset(j)
        d, dy, al, dal = x[w] - u[j], x[N_Q + w], x[w + 1], x[N_Q + w + 1]
        nu_y = ((1.0 + P.lam) * dy - P.lam * u[4 + j]) / V - al  # (20), as linear_creepages
        c_j = load_transfer_moment(dal, x[k + 1], x[N_Q + k + 1], P)  # (48)
        dN = c_j / (2.0 * (e - r * gw))  # (47)
        creep = chi_y * nu_y + chi_s * (r * dal / V - P.eps_w * d / e)
        lat = -Qw * (creep + P.eps_r * d / e)
        out[2 * j] = lat - (Qw + dN) * gw * (1.0 - chi_s)
        out[2 * j + 1] = lat + (Qw - dN) * gw * (1.0 - chi_s)
        # (11) and the roll balance (12) without the roll inertia: Q_1 - Q_2 = (c_j - r_w sum Y) / e_w
        dQ = 0.5 * (c_j - r * (out[2 * j] + out[2 * j + 1])) / e
        out[8 + 2 * j] = Qw + dQ
        out[8 + 2 * j + 1] = Qw - dQ
    return out


def linear_force_rows(P: Params | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C (16, 38), D (16, 8), y0 (16,)) with [Y; Q] = C x + D u + y0 for the linear model: rows 0-7
    Y, rows 8-15 Q, per contact in CONTACT_LABELS order. Read off the affine function column by column."""
    x0, u0 = np.zeros(N_STATE), np.zeros(N_INPUT)
    y0 = _linear_forces(x0, u0, P)
    C = np.column_stack([_linear_forces(col, u0, P) - y0 for col in np.eye(N_STATE)])
    D = np.column_stack([_linear_forces(x0, col, P) - y0 for col in np.eye(N_INPUT)])
    return C, D, y0


# ---------------------------------------------------------------- summary


@njit(cache=True, nogil=True)
def _ratio_row(y, q, out):
    # a wheel the linear model unloads (Q <= 0) gets Q = 1 N: a huge quotient, beyond any limit
    for k in range(y.size):
        out[k] = y[k] / max(q[k], 1.0)


@njit(cache=True, nogil=True)
def _extremes(Y, Q, n_win, out_wheel, out_set):
    """One pass over Y, Q (8, n): per wheel max |Y/Q|, max |2 m mean of Y/Q|, min and max of Q and of its
    2 m mean (out_wheel (8, 6)); per wheelset max |sum Y| and max |2 m mean of sum Y| (out_set (4, 2)).
    The sliding means are running sums over full windows of n_win samples, as ``sliding_mean``."""
    n = Y.shape[1]
    w = min(n_win, n)
    inv = 1.0 / w
    for j in range(4):
        best_s = best_sm = 0.0
        acc_s = 0.0
        for k in range(n):
            s = Y[2 * j, k] + Y[2 * j + 1, k]
            best_s = max(best_s, abs(s))
            acc_s += s
            if k >= w:
                acc_s -= Y[2 * j, k - w] + Y[2 * j + 1, k - w]
            if k >= w - 1:
                best_sm = max(best_sm, abs(acc_s * inv))
        out_set[j, 0], out_set[j, 1] = best_s, best_sm
    ratio = np.empty(n)
    for i in range(8):
        # the quotients first, in a loop of their own that LLVM vectorises (divided one by one, twice, at k
        # and k - w, they cost 12 % more); the running sums read them back in the same order
        _ratio_row(Y[i], Q[i], ratio)
        yq = yq_m = 0.0
        q_lo, q_hi, qm_lo, qm_hi = np.inf, -np.inf, np.inf, -np.inf
        acc_yq = acc_q = 0.0
        for k in range(n):
            r = ratio[k]
            q = Q[i, k]
            yq = max(yq, abs(r))
            q_lo, q_hi = min(q_lo, q), max(q_hi, q)
            acc_yq += r
            acc_q += q
            if k >= w:
                acc_yq -= ratio[k - w]
                acc_q -= Q[i, k - w]
            if k >= w - 1:
                yq_m = max(yq_m, abs(acc_yq * inv))
                m = acc_q * inv
                qm_lo, qm_hi = min(qm_lo, m), max(qm_hi, m)
        out_wheel[i, 0], out_wheel[i, 1] = yq, yq_m
        out_wheel[i, 2], out_wheel[i, 3], out_wheel[i, 4], out_wheel[i, 5] = q_lo, q_hi, qm_lo, qm_hi


def safety_summary(Y: np.ndarray, Q: np.ndarray, speed_ms: float, sample_rate_hz: float, q0_n: float,
                   mu: float | None = None, start: int = 0) -> dict:
    """The ``safety`` block from Y, Q (8, n) in N over the evaluation window, the samples from ``start``
    on (see the module doc). With ``mu`` it adds the EN 14363 processing of ``en14363.assessment``,
    which filters the whole record before it takes the window.

    Compiled in one pass (``_extremes``): the numpy form of the same quantities (``sliding_mean`` of
    Y / max(Q, 1 N), of sum Y and of Q) took a third of a whole linear run; tests/test_safety.py checks
    the two agree."""
    n_win = window_samples(speed_ms, sample_rate_hz)
    Y_all, Q_all = Y, Q
    Y, Q = Y[:, start:], Q[:, start:]
    per_wheel, per_set = np.empty((8, 6)), np.empty((4, 2))
    # contiguous copies: one compiled signature for every window, the one a worker loads before it forks
    # (a column slice is another layout, which every work horse compiled anew: 18 % of a short job)
    _extremes(np.ascontiguousarray(Y, dtype=float), np.ascontiguousarray(Q, dtype=float), n_win,
              per_wheel, per_set)
    yq, yq_m = per_wheel[:, 0], per_wheel[:, 1]
    sum_y, sum_y_m = per_set[:, 0] / 1e3, per_set[:, 1] / 1e3
    yq_lim, sy_lim = Y_Q_LIMIT, sum_y_limit_kn(q0_n)
    # the wheel (row) that holds each maximum
    i_raw, i_m = int(np.argmax(yq)), int(np.argmax(yq_m))
    w_raw, w_m = int(np.argmax(sum_y)), int(np.argmax(sum_y_m))
    out = {
        "y_q": {"max": float(yq.max()), "limit": yq_lim, "wheel": wheel_label(i_raw),
                "max_sliding_mean": float(yq_m.max()), "wheel_sliding_mean": wheel_label(i_m),
                "per_wheel_max": [float(v) for v in yq]},
        "sum_y_kn": {"max": float(sum_y.max()), "limit": sy_lim, "wheelset": w_raw + 1,
                     "max_sliding_mean": float(sum_y_m.max()), "wheelset_sliding_mean": w_m + 1,
                     "per_wheelset_max": [float(v) for v in sum_y]},
        "q_kn": {"min": float(per_wheel[:, 2].min() / 1e3), "max": float(per_wheel[:, 3].max() / 1e3),
                 "min_sliding_mean": float(per_wheel[:, 4].min() / 1e3),
                 "max_sliding_mean": float(per_wheel[:, 5].max() / 1e3),
                 "static": q0_n / 1e3},
        "window_m": WINDOW_M,
        "window_samples": n_win,
        "within_limits": bool(yq_m.max() <= yq_lim and sum_y_m.max() <= sy_lim),
        "within_limits_raw": bool(yq.max() <= yq_lim and sum_y.max() <= sy_lim),
    }
    if mu is not None:  # the standard's processing (en14363.py), next to the raw values above
        out.update(en14363.assessment(Y_all, Q_all, speed_ms, sample_rate_hz, yq_lim, sy_lim, mu,
                                      wheel_label, start))
    return out


def safety_of(ts: TimeSeries, start_s: float, P: Params | np.ndarray) -> Safety | None:
    """The ``safety`` block of a run over its evaluation window (t >= start_s); None without forces."""
    if ts.wheel_y_n is None or ts.wheel_q_n is None:
        return None
    w = window_indices(ts.t_s, start_s)  # the window of the other summaries
    fs = 1.0 / (ts.t_s[1] - ts.t_s[0]) if ts.t_s.size > 1 else 1.0
    p = as_params(P)
    return Safety.model_validate(safety_summary(ts.wheel_y_n, ts.wheel_q_n, p.V, fs, p.Q_w, p.mu, w.start))
