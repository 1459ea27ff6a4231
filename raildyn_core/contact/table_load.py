"""The non-linear contact of one wheelset on a profile pair's contact table (issue #23; derivation and
conventions in docs/contact-geometry.md, "The non-linear model on a contact table").

``wheelset_forces`` (normal_load.py) with the paper's cone replaced by the table: per wheel the rolling
radius r_i, the contact angle gamma_i (track frame), the contact point's lateral lever e_i and the roll
phi (with its slope) are interpolated at d = y_w - zeta from the kernel table ``T`` (rows below, built by
``contact.table_kernel``); the vertical and roll balances (32)-(37) take each wheel's own r_i, e_i and
gamma_i; the flange is a Hertz contact at the profiles' second contact point, beyond the displacement
where the table's contact jumps to the flange, in series with the rail's lateral stiffness k_yr,
instead of the fixed spring (10).

Plain arrays and floats only, so that it compiles into ``models.nonlinear.rhs`` like the paper's kernel.
"""

from __future__ import annotations

import math

from numba import njit

from raildyn_core.contact.normal_load import (
    AUX_CREEP_1,
    AUX_CREEP_2,
    AUX_FLANGE,
    AUX_ITERATIONS,
    AUX_LATERAL,
    AUX_N_1,
    AUX_N_2,
    AUX_Q_1,
    AUX_Q_2,
    AUX_SPIN,
    AUX_Y_1,
    AUX_Y_2,
    AUX_YAW,
    MAX_ITER,
    N_AUX,
    TOL,
    cbrt_near_one,
    load_transfer_moment,
    wheel_forces,
)
from raildyn_core.contact.polach import FAST, creep_coefficient, creep_forces_scaled, scaled_constants
from raildyn_core.status import NO_CONVERGENCE, OK, WHEEL_LIFT

# rows of the kernel table T (N_ROWS, n) on a uniform grid of d in metres; wheel 1 = left (+y side)
R_1, R_2 = 0, 1  # rolling radius, m
ANG_1, ANG_2 = 2, 3  # contact angle, track frame, rad (positive toward the flange of that wheel)
TY_1, TY_2 = 4, 5  # contact point's distance from the track centre, m
ROLL, ROLL_SLOPE = 6, 7  # wheelset roll phi (rad, raising wheel 1) and d phi / d d (rad/m)
COS_1, COS_2, SIN_1, SIN_2 = 8, 9, 10, 11  # cos and sin of the contact angles at the rows (``rotated``)
HEAD = 12  # scalars, by column:
H_Y0, H_DY = 0, 1  # grid start and step, m
H_ONSET_1, H_ONSET_2 = 2, 3  # d where the flange of wheel 1 (> 0) and wheel 2 (< 0) touches, m
H_SIN_1, H_SIN_2 = 4, 5  # sin and cos of the flange contact angle
H_COS_1, H_COS_2 = 6, 7
H_APPROACH_1, H_APPROACH_2 = 8, 9  # normal approach per metre of lateral interference
H_HERTZ_1, H_HERTZ_2 = 10, 11  # Hertz constant K of N = K delta^1.5, N/m^1.5
H_TY_1, H_TY_2 = 12, 13  # flange contact's distance from the track centre, m
H_R_1, H_R_2 = 14, 15  # flange contact's rolling radius, m
N_ROWS = 13
N_HEAD = 16


@njit(cache=True, nogil=True, fastmath=FAST)
def flange_contact(d, T, k_rail):
    """(Y_sigma, vertical force on the wheelset, its roll moment about the axle) of the flange, N and N m;
    Y_sigma > 0 for d > 0. The rail (lateral stiffness k_rail, the paper's k_yr) in series with Hertz's
    N = K delta^1.5 on the normal approach delta = w x approach, w = |d| - onset - u the lateral
    interference left once the rail has given way by u = Y_sigma / k_rail."""
    h = T[HEAD]
    if d > h[H_ONSET_1]:
        s, c, ap, k, ty, rf, sign = (h[H_SIN_1], h[H_COS_1], h[H_APPROACH_1], h[H_HERTZ_1], h[H_TY_1],
                                     h[H_R_1], 1.0)
        excess = d - h[H_ONSET_1]
    elif d < h[H_ONSET_2]:
        s, c, ap, k, ty, rf, sign = (h[H_SIN_2], h[H_COS_2], h[H_APPROACH_2], h[H_HERTZ_2], h[H_TY_2],
                                     h[H_R_2], -1.0)
        excess = h[H_ONSET_2] - d
    else:
        return 0.0, 0.0, 0.0
    if not (k_rail > 0.0 and k > 0.0):
        return 0.0, 0.0, 0.0
    # w + cc w^1.5 = excess with w = x^2: cc x^3 + x^2 - excess = 0, convex and increasing for x > 0, so
    # Newton from an upper bound descends monotonically onto its one positive root
    cc = s * k * ap * math.sqrt(ap) / k_rail
    x = min(math.sqrt(excess), (excess / cc) ** (1.0 / 3.0))
    for _ in range(30):
        fx = cc * x * x * x + x * x - excess
        step = fx / (3.0 * cc * x * x + 2.0 * x)
        x -= step
        if step <= 1e-13 * x:
            break
    n = k * (ap * x * x) ** 1.5
    y_sig = sign * n * s
    vert = n * c
    lever = sign * (ty - sign * d)  # lateral position of the contact from the wheelset centre, signed
    # the rail's lateral push -Y_sigma at rail level (z = -r_f) and the vertical n cos at the lever
    return y_sig, vert, lever * vert - rf * y_sig


@njit(cache=True, nogil=True, fastmath=FAST)
def rotated(c0, s0, dg, g):
    """(cos g, sin g) for g = g0 + dg, from c0, s0 = cos g0, sin g0 (a row of the table) and the angle's
    change dg into its cell. Within a cell on a tread |dg| is ~1e-3 rad, and the angle sum with Taylor
    polynomials of dg took 5.5 ns against 13.4 ns for the two library calls (measured in a loop); their
    truncation error is below dg^11 / 11! < 3e-19 at |dg| <= 0.1, and the cells the contact jumps
    across (larger dg) take the library calls."""
    if abs(dg) <= 0.1:
        d2 = dg * dg
        sd = dg * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0))))
        cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (1.0 - d2 / 90.0))))
        return c0 * cd - s0 * sd, s0 * cd + c0 * sd
    return math.cos(g), math.sin(g)


@njit(cache=True, nogil=True, fastmath=FAST)
def table_point(d, T):
    """(index, fraction) of d on the table's grid, clamped to its ends."""
    h = T[HEAD]
    n = T.shape[1]
    u = (d - h[H_Y0]) / h[H_DY]
    if u <= 0.0:
        return 0, 0.0
    if u >= n - 1:
        return n - 2, 1.0
    j = int(u)
    return j, u - j


@njit(cache=True, nogil=True, fastmath=FAST)
def wheelset_forces_table(d, dy, al, dal, om, dzeta, ddzeta, phib, dphib, f_susp_y, P, T, out):
    """``normal_load.wheelset_forces`` on the table ``T``. Fills ``out`` (columns ``AUX_*``) and returns
    (status, d phi / d d): the roll slope that the gyroscopic yaw moment needs."""
    if out.shape[0] < N_AUX:
        raise ValueError("wheelset_forces_table: out needs N_AUX columns")
    V, r, Q = P.V, P.r_w, P.Q_w
    j, t = table_point(d, T)
    u = 1.0 - t
    r1 = T[R_1, j] * u + T[R_1, j + 1] * t
    r2 = T[R_2, j] * u + T[R_2, j + 1] * t
    dg1 = (T[ANG_1, j + 1] - T[ANG_1, j]) * t
    dg2 = (T[ANG_2, j + 1] - T[ANG_2, j]) * t
    g1 = T[ANG_1, j] + dg1
    g2 = T[ANG_2, j] + dg2
    e1 = T[TY_1, j] * u + T[TY_1, j + 1] * t - d  # levers from the wheelset centre (the rail's point stays)
    e2 = T[TY_2, j] * u + T[TY_2, j + 1] * t + d
    phi = T[ROLL, j] * u + T[ROLL, j + 1] * t
    slope = T[ROLL_SLOPE, j] * u + T[ROLL_SLOPE, j + 1] * t
    lam = r * slope  # the paper's lambda, locally: phi_w' = slope (y_w' - zeta')
    # creepages (19), (20), (25) with the table's radii, levers and wheelset-frame angles
    nx1 = -(r1 - r) / r - om * r / V - e1 * dal / V
    nx2 = -(r2 - r) / r - om * r / V + e2 * dal / V
    ny = (dy + lam * (dy - dzeta)) / V - al
    roll_rate = 1.0 / r + om / V
    ns1 = dal / V - roll_rate * (g1 - phi)
    ns2 = dal / V + roll_rate * (g2 + phi)
    y_sig, v_fl, m_fl = flange_contact(d, T, P.k_yr)
    c_fixed = load_transfer_moment(dal, phib, dphib, P) - m_fl
    c1, s1 = rotated(T[COS_1, j], T[SIN_1, j], dg1, g1)
    c2, s2 = rotated(T[COS_2, j], T[SIN_2, j], dg2, g2)
    N1 = out[AUX_N_1] if 0.0 < out[AUX_N_1] < 4.0 * Q else Q
    N2 = out[AUX_N_2] if 0.0 < out[AUX_N_2] < 4.0 * Q else Q
    Tx1 = Tx2 = Ty1 = Ty2 = Y = 0.0
    status = NO_CONVERGENCE
    it = 0
    a0, mu, k_spin = P.a0, P.mu, P.k_spin
    kk1, kks1 = scaled_constants(mu, Q, P.G, a0, P.b0, creep_coefficient(nx1, ny, P.C11, P.C22), P.C23, k_spin)
    kk2, kks2 = scaled_constants(mu, Q, P.G, a0, P.b0, creep_coefficient(nx2, ny, P.C11, P.C22), P.C23, k_spin)
    vert = 2.0 * Q - v_fl  # the flange carries part of the axle load
    for it in range(MAX_ITER):  # noqa: B007 (the count is reported)
        f1 = cbrt_near_one(N1 / Q)
        f2 = cbrt_near_one(N2 / Q)
        Tx1, Ty1 = creep_forces_scaled(N1, f1, 1.0 / f1, nx1, ny, ns1, mu, a0, kk1, kks1, k_spin)
        Tx2, Ty2 = creep_forces_scaled(N2, f2, 1.0 / f2, nx2, ny, ns2, mu, a0, kk2, kks2, k_spin)
        sA = -Ty1 / N1
        sB = -Ty2 / N2
        p1 = sA * c1 + s1
        q1 = c1 - sA * s1
        p2 = sB * c2 - s2
        q2 = c2 + sB * s2
        Y = -N1 * p1 - N2 * p2
        ydd = (f_susp_y + Y - y_sig) / P.m_w
        cj = P.J_xw * slope * (ydd - ddzeta) + c_fixed  # (34) with the table's roll slope
        # q1 N1 + q2 N2 = vert; (r1 p1 - e1 q1) N1 + (r2 p2 + e2 q2) N2 = -cj (roll about the axle)
        a11, a12 = r1 * p1 - e1 * q1, r2 * p2 + e2 * q2
        det = q1 * a12 - q2 * a11
        N1n = (vert * a12 + q2 * cj) / det
        N2n = (-q1 * cj - vert * a11) / det
        if not (N1n > 0.0 and N2n > 0.0):
            status = WHEEL_LIFT
            N1, N2 = N1n, N2n
            break
        done = abs(N1n - N1) + abs(N2n - N2) < TOL * Q
        N1, N2 = N1n, N2n
        if done:
            status = OK
            break
    out[AUX_LATERAL] = Y - y_sig
    out[AUX_YAW] = -(e1 * Tx1 - e2 * Tx2)
    out[AUX_SPIN] = -(r1 * Tx1 + r2 * Tx2)
    out[AUX_CREEP_1] = math.sqrt(nx1 * nx1 + ny * ny)
    out[AUX_CREEP_2] = math.sqrt(nx2 * nx2 + ny * ny)
    out[AUX_N_1] = N1
    out[AUX_N_2] = N2
    out[AUX_FLANGE] = y_sig
    out[AUX_ITERATIONS] = it + 1
    yw1, yw2, qw1, qw2 = wheel_forces(Ty1, Ty2, N1, N2, c1, s1, c2, s2, y_sig)
    if y_sig > 0.0:  # the flange's vertical share belongs to that wheel's Q
        qw1 += v_fl
    elif y_sig < 0.0:
        qw2 += v_fl
    out[AUX_Y_1], out[AUX_Y_2], out[AUX_Q_1], out[AUX_Q_2] = yw1, yw2, qw1, qw2
    return status, slope


__all__ = ["HEAD", "N_HEAD", "N_ROWS", "flange_contact", "wheelset_forces_table"]
