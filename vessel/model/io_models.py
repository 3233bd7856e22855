"""Input-output models of the two leader-follower schemes (Sect. 5, eq 24-25, corrected).

Both give the outputs y, their rates y', and the terms of

    y'' = f + w + b u,     u = [X, Y] / K_t  (the controller input of eq 25)

for a follower (vessel 3) with control point p ahead of its CG by d.

l-l (two leaders i = 1, 2; outputs l13, l23). With alpha_i the global bearing of p - q_i and
gamma_i = alpha_i - theta3 (ERRATA: the paper's "psi_13" is psi_i3):

    l_i'' = [cos a_i, sin a_i, d sin g_i] . q3'' - (x_i'' cos a_i + y_i'' sin a_i)
            - d theta3'^2 cos g_i + l_i a_i'^2                       (eq 24, B corrected)

l-psi (one leader; outputs l, psi with psi = bearing(p - q1) - theta1):

    psi'' = (1/l)[-sin a, cos a, d cos g] . q3''
            + (1/l)[x1'' sin a - y1'' cos a + d theta3'^2 sin g - 2 l' a'] - theta1''

q3'' is substituted from eq 5 in the body frame: the CG acceleration in body axes is
(u' - v r, v' + u r), and the rows of T R_z^-1 are [cos g, sin g, d sin g] (l) and
(1/l)[-sin g, cos g, d cos g] (psi). With b rows

    b_l   = K_t [cos g / m11,  sin g (m33 - d L m22) / (m22 m33)]
    b_psi = (K_t / l) [-sin g / m11,  cos g (m33 - d L m22) / (m22 m33)]

det b = K_t^2 (m33 - d L m22) sin(a2 - a1) / (m11 m22 m33) for l-l (eq 48 without K_t^2 and the
sign) and K_t^2 (m33 - d L m22) / (l m11 m22 m33) for l-psi. The disturbance term is
w = T R_z^-1 m^-1 w_l in m/s^2 (eq 25, eq 47 corrected).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vessel.errors import GeometryError
from vessel.model.dynamics import NO_FORCE, BodyForces, HullState
from vessel.model.geometry import PointKinematics
from vessel.model.params import VesselParams
from vessel.values import quick_init

Pair = tuple[float, float]


@dataclass(frozen=True, slots=True)
class OutputModel:
    """One evaluation of an input-output model.

    y: outputs (l13, l23) [m] for l-l, (l [m], psi [rad]) for l-psi.
    y_dot: their rates. f, w: drift and disturbance terms of eq 25 [units of y / s^2].
    b: 2x2 input matrix, rows per output; det_b its determinant.
    bearing: global bearings alpha_i of p seen from each leader [rad].
    """

    y: Pair
    y_dot: Pair
    f: Pair
    w: Pair
    b: tuple[Pair, Pair]
    det_b: float
    bearing: Pair

    def output_acceleration(self, u1: float, u2: float) -> Pair:
        """y'' = f + w + b u for a controller input u = [X, Y] / K_t."""
        (b11, b12), (b21, b22) = self.b
        return (self.f[0] + self.w[0] + b11 * u1 + b12 * u2,
                self.f[1] + self.w[1] + b21 * u1 + b22 * u2)


_Follower = tuple[float, float, float, float, float, float, float, float, float, float, float]
"""Quantities of the follower shared by every row, in this order: the control point (px, py) and its
velocity (px', py'); the body-frame CG acceleration with no input and no disturbance (ax, ay, r');
the body-frame CG acceleration from the disturbance alone (ax_w, ay_w, r'_w); the shaped sway
(m33 - d L m22) / (m22 m33). A plain tuple: it is built on every control tick."""


def _follower(state: HullState, p: VesselParams, d: float, dist: BodyForces) -> _Follower:
    c = math.cos(state.theta)
    s = math.sin(state.theta)
    u, v, r = state.u, state.v, state.r
    u_dot = (p.m22 * v * r - p.d11 * u) / p.m11
    v_dot = (-p.m11 * u * r - p.d22 * v) / p.m22
    r_dot = ((p.m11 - p.m22) * u * v - p.d33 * r) / p.m33
    return (state.x + d * c, state.y + d * s, u * c - v * s - d * r * s, u * s + v * c + d * r * c,
            u_dot - v * r, v_dot + u * r, r_dot,
            dist.surge_n / p.m11, dist.sway_n / p.m22, dist.yaw_nm / p.m33,
            (p.m33 - d * p.lever_arm_m * p.m22) / (p.m22 * p.m33))


def _distance_row(
    fol: _Follower, state: HullState, leader: PointKinematics, p: VesselParams, d: float
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """Row of one leader: (l, l', f, w, b1, b2, alpha, alpha', gamma)."""
    px, py, px_dot, py_dot, ax_drift, ay_drift, r_dot_drift, ax_w, ay_w, r_dot_w, shaped_sway = fol
    dx = px - leader.x
    dy = py - leader.y
    dist = math.hypot(dx, dy)
    if dist < 1e-9:
        raise GeometryError("the control point coincides with a leader's CG: l = 0 is singular")
    ca = dx / dist
    sa = dy / dist
    rel_x_dot = px_dot - leader.x_dot
    rel_y_dot = py_dot - leader.y_dot
    l_dot = ca * rel_x_dot + sa * rel_y_dot
    alpha_dot = (-sa * rel_x_dot + ca * rel_y_dot) / dist
    alpha = math.atan2(dy, dx)
    gamma = alpha - state.theta
    cg = math.cos(gamma)
    sg = math.sin(gamma)
    r = state.r
    f = (cg * ax_drift + sg * ay_drift + d * sg * r_dot_drift
         - (leader.x_ddot * ca + leader.y_ddot * sa)
         - d * r * r * cg + dist * alpha_dot * alpha_dot)
    w = cg * ax_w + sg * ay_w + d * sg * r_dot_w
    k_t = p.thrust_coefficient
    return (dist, l_dot, f, w, k_t * cg / p.m11, k_t * sg * shaped_sway,
            alpha, alpha_dot, gamma)


def ll_model(follower: HullState, leader1: PointKinematics, leader2: PointKinematics, params: VesselParams, d: float,
             disturbance: BodyForces = NO_FORCE) -> OutputModel:
    """The l-l scheme (eq 24-25, corrected): outputs (l13, l23)."""
    fol = _follower(follower, params, d, disturbance)
    l1, l1_dot, f1, w1, b11, b12, a1, _, _ = _distance_row(fol, follower, leader1, params, d)
    l2, l2_dot, f2, w2, b21, b22, a2, _, _ = _distance_row(fol, follower, leader2, params, d)
    return OutputModel(
        y=(l1, l2),
        y_dot=(l1_dot, l2_dot),
        f=(f1, f2),
        w=(w1, w2),
        b=((b11, b12), (b21, b22)),
        det_b=b11 * b22 - b12 * b21,
        bearing=(a1, a2),
    )


def lpsi_model(follower: HullState, leader: PointKinematics, params: VesselParams, d: float,
               disturbance: BodyForces = NO_FORCE) -> OutputModel:
    """The l-psi scheme (ERRATA): outputs (l, psi), psi = bearing(p - q1) - theta1 wrapped to (-pi, pi]."""
    fol = _follower(follower, params, d, disturbance)
    dist, l_dot, f_l, w_l, b11, b12, alpha, alpha_dot, gamma = _distance_row(
        fol, follower, leader, params, d
    )
    cg = math.cos(gamma)
    sg = math.sin(gamma)
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    r = follower.r
    inv = 1.0 / dist
    _, _, _, _, ax_drift, ay_drift, r_dot_drift, ax_w, ay_w, r_dot_w, shaped_sway = fol
    f_psi = inv * (-sg * ax_drift + cg * ay_drift + d * cg * r_dot_drift
                   + leader.x_ddot * sa - leader.y_ddot * ca
                   + d * r * r * sg - 2.0 * l_dot * alpha_dot) - leader.theta_ddot
    w_psi = inv * (-sg * ax_w + cg * ay_w + d * cg * r_dot_w)
    k_t = params.thrust_coefficient
    b21 = -inv * k_t * sg / params.m11
    b22 = inv * k_t * cg * shaped_sway
    psi = math.remainder(alpha - leader.theta, math.tau)
    return OutputModel(
        y=(dist, psi),
        y_dot=(l_dot, alpha_dot - leader.theta_dot),
        f=(f_l, f_psi),
        w=(w_l, w_psi),
        b=((b11, b12), (b21, b22)),
        det_b=b11 * b22 - b12 * b21,
        bearing=(alpha, alpha),
    )


def det_b_ll(params: VesselParams, d: float, bearing1: float, bearing2: float) -> float:
    """Closed form of det b for l-l: K_t^2 (m33 - d L m22) sin(a2 - a1) / (m11 m22 m33)."""
    p = params
    return (p.thrust_coefficient**2 * (p.m33 - d * p.lever_arm_m * p.m22)
            * math.sin(bearing2 - bearing1) / (p.m11 * p.m22 * p.m33))


def det_b_lpsi(params: VesselParams, d: float, distance_m: float) -> float:
    """Closed form of det b for l-psi: K_t^2 (m33 - d L m22) / (l m11 m22 m33)."""
    p = params
    return (p.thrust_coefficient**2 * (p.m33 - d * p.lever_arm_m * p.m22)
            / (distance_m * p.m11 * p.m22 * p.m33))


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (OutputModel,):
    quick_init(_value_type)
