"""The sliding-mode gain k of eq 45-47, bounded over the corners of the Table 2 uncertainty box.

With the control law u = b_hat^-1 (-f_hat - w_hat + s_r' - K sat(s / phi)) the surface moves as
(ERRATA)

    s' = (f - f_hat) + (w - w_hat) + (I - D)(f_hat + w_hat - s_r') - D K sat,   D = b b_hat^-1

so outside the boundary layer the sliding condition s s' <= -eta |s| holds when (eq 45)

    k >= |D^-1| [ |f - f_hat| + |w - w_hat| + |(I - D)(s_r' - f_hat - w_hat)| + eta ]

with elementwise absolute values. The true parameters are unknown within Table 2, so the bound is
taken over all 2^6 corners of the box of (m22, m33, d11, d22, d33, K_t) (m11 is the measured mass):
eq 46's single corner (all at +sigma) is not a guaranteed worst case. The disturbance enters in
acceleration units, w = T R_z^-1 m^-1 w_l (eq 47 corrected), bounded by |T R_z^-1 m^-1| |w_l max|.
The parameter-independent parts of f (leader acceleration, centripetal terms) cancel in f - f_hat.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import NDArray

from vessel.model.dynamics import HullState
from vessel.model.params import VesselParams

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class CornerSet:
    """The parameters at every corner of the uncertainty box, as arrays over corners."""

    m11: float
    m22: FloatArray
    m33: FloatArray
    d11: FloatArray
    d22: FloatArray
    d33: FloatArray
    thrust_coefficient: FloatArray
    signs: FloatArray  # (corners, 6): -1 / +1 per uncertain parameter, in the order above


@cache
def corners(params: VesselParams) -> CornerSet:
    """All 64 corners of Table 2's box around `params`."""
    u = params.uncertainty
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=6)))
    sigma = np.array([u.m22, u.m33, u.d11, u.d22, u.d33, u.thrust_coefficient])
    nominal = np.array([params.m22, params.m33, params.d11, params.d22, params.d33,
                        params.thrust_coefficient])
    values = nominal * (1.0 + signs * sigma)
    return CornerSet(params.m11, values[:, 0], values[:, 1], values[:, 2], values[:, 3],
                     values[:, 4], values[:, 5], signs)


@dataclass(frozen=True, slots=True)
class GainBound:
    """k [units of y / s^2] per output, the corner that set each, and whether the bound is finite
    everywhere (False where some corner's D is singular)."""

    k: tuple[float, float]
    worst_corner: tuple[int, int]
    finite: bool


def output_rows(gamma: tuple[float, float], d: float, distance: tuple[float, float] | None) -> FloatArray:
    """The rows of T R_z^-1 (2 x 3) for l-l (distance None) or l-psi (distance = (l, l))."""
    g1, g2 = gamma
    if distance is None:
        return np.array([[math.cos(g1), math.sin(g1), d * math.sin(g1)],
                         [math.cos(g2), math.sin(g2), d * math.sin(g2)]])
    inv = 1.0 / distance[0]
    return np.array([[math.cos(g1), math.sin(g1), d * math.sin(g1)],
                     [-inv * math.sin(g2), inv * math.cos(g2), inv * d * math.cos(g2)]])


def gain_bound(params: VesselParams, state: HullState, rows: FloatArray, sr_dot_minus_f_hat: tuple[float, float],
               max_disturbance: tuple[float, float, float], eta: tuple[float, float]) -> GainBound:
    """Eq 45 over every corner; `rows` from `output_rows`, `sr_dot_minus_f_hat` = s_r' - f_hat - w_hat."""
    per_corner = corner_gains(params, state, rows, sr_dot_minus_f_hat, max_disturbance, eta)
    if per_corner is None:
        return GainBound((math.inf, math.inf), (0, 0), False)
    k1, k2 = per_corner
    finite = bool(np.all(np.isfinite(k1)) and np.all(np.isfinite(k2)))
    if not finite:
        return GainBound((math.inf, math.inf), (0, 0), False)
    i_1, i_2 = int(np.argmax(k1)), int(np.argmax(k2))
    return GainBound((float(k1[i_1]), float(k2[i_2])), (i_1, i_2), True)


@cache
def _corner_terms(params: VesselParams, max_disturbance: tuple[float, float, float]) -> tuple[FloatArray, ...]:
    """What `corner_gains` needs of the corners that depends on the parameters and the disturbance
    bound alone: (m11 - m22) per corner, and w_v max / m22 and w_r max / m33 per corner."""
    c = corners(params)
    _, wv, wr = (abs(x) for x in max_disturbance)
    return c.m11 - c.m22, wv / c.m22, wr / c.m33


def corner_gains(params: VesselParams, state: HullState, rows: FloatArray, sr_dot_minus_f_hat: tuple[float, float],
                 max_disturbance: tuple[float, float, float], eta: tuple[float, float]
                 ) -> tuple[FloatArray, FloatArray] | None:
    """The eq 45 bound at each corner (None where b_hat is singular; inf where a corner's D is).

    The two outputs' rows are computed together as (2, corners) arrays where their formulas are the
    same; each element sees the same operations in the same order as one output at a time would."""
    c = corners(params)
    m11_minus_m22, wv_m22, wr_m33 = _corner_terms(params, max_disturbance)
    u, v, r = state.u, state.v, state.r
    lever = params.lever_arm_m
    p = params
    # Body accelerations without input: nominal and at each corner.
    nominal = np.array([(p.m22 * v * r - p.d11 * u) / p.m11 - v * r,
                        (-p.m11 * u * r - p.d22 * v) / p.m22 + u * r,
                        ((p.m11 - p.m22) * u * v - p.d33 * r) / p.m33])
    acc = np.stack([(c.m22 * v * r - c.d11 * u) / c.m11 - v * r,
                    (-c.m11 * u * r - c.d22 * v) / c.m22 + u * r,
                    (m11_minus_m22 * u * v - c.d33 * r) / c.m33])  # (3, corners)
    df = np.abs(rows @ (acc - nominal[:, None]))  # (2, corners)
    # Disturbance bound |T R^-1 m^-1| |w_max|.
    wu = abs(max_disturbance[0])
    dw = np.abs(rows[:, 0:1]) * (wu / c.m11) + np.abs(rows[:, 1:2]) * wv_m22 + np.abs(rows[:, 2:3]) * wr_m33
    # b at each corner, the rows of both outputs at once: row . [K_t/m11, K_t/m22 - L K_t/m33 in the
    # 2nd column]; and nominally.
    kc = c.thrust_coefficient
    b_1 = rows[:, 0:1] * kc / c.m11  # (b11, b21)
    b_2 = kc * (rows[:, 1:2] / c.m22 - rows[:, 2:3] * lever / c.m33)  # (b12, b22): sway force and its moment -L Y
    k_t = p.thrust_coefficient
    h11 = rows[0, 0] * k_t / p.m11
    h21 = rows[1, 0] * k_t / p.m11
    h12 = rows[0, 1] * k_t / p.m22 - rows[0, 2] * lever * k_t / p.m33
    h22 = rows[1, 1] * k_t / p.m22 - rows[1, 2] * lever * k_t / p.m33
    det_hat = h11 * h22 - h12 * h21
    if det_hat == 0.0:
        return None
    i11, i12, i21, i22 = h22 / det_hat, -h12 / det_hat, -h21 / det_hat, h11 / det_hat
    # D = b b_hat^-1 per corner: (d11, d21) and (d12, d22).
    d_1 = b_1 * i11 + b_2 * i21
    d_2 = b_1 * i12 + b_2 * i22
    d11, d21 = d_1
    d12, d22 = d_2
    det_d = d11 * d22 - d12 * d21
    usable = np.abs(det_d) > 1e-12  # else D is singular there: an infinite gain
    inv = np.where(usable, 1.0 / np.where(usable, det_d, 1.0), np.inf)
    # |D^-1| = |(d22, -d12; -d21, d11)| / |det D|: the signs go with the absolute value.
    e12, e11 = np.abs(d_2 * inv)
    e22, e21 = np.abs(d_1 * inv)
    q1, q2 = sr_dot_minus_f_hat
    m1 = np.abs((1.0 - d11) * q1 - d12 * q2)
    m2 = np.abs(-d21 * q1 + (1.0 - d22) * q2)
    t_both = df + dw
    t1 = t_both[0] + m1 + eta[0]
    t2 = t_both[1] + m2 + eta[1]
    return e11 * t1 + e12 * t2, e21 * t1 + e22 * t2


def worst_corner(params: VesselParams, d: float, speed_mps: float = 0.5) -> int:
    """The corner of Table 2 that asks the most of the sliding-mode gains (largest k1 + k2) in the
    paper's straight-line set-up at `speed_mps`: the plant a robustness test should face."""
    gamma = (math.atan2(0.75, -1.5), math.atan2(-0.75, -1.5))
    state = HullState(0.0, 0.0, 0.0, speed_mps, 0.0, 0.0)
    per_corner = corner_gains(params, state, output_rows(gamma, d, None), (0.0, 0.0),
                              (3.5, 3.5, 0.0), (1.4, 1.4))
    assert per_corner is not None
    return int(np.argmax(per_corner[0] + per_corner[1]))


def corner_params(params: VesselParams, index: int) -> VesselParams:
    """`params` moved to corner `index` of the Table 2 box."""
    signs = corners(params).signs[index]
    u = params.uncertainty
    sigma = (u.m22, u.m33, u.d11, u.d22, u.d33, u.thrust_coefficient)
    names = ("m22", "m33", "d11", "d22", "d33", "thrust_coefficient")
    return params.scaled(**{n: 1.0 + float(sg) * sd for n, sg, sd in zip(names, signs, sigma, strict=True)})
