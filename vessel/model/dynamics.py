"""3-DOF hull dynamics: eq 3-5 of the paper, as corrected in ERRATA, and an RK4 step.

Frames: the global frame is North-East-Down in the plane (x North, y East, heading theta clockwise
from North). Body rates q_l = (u, v, r) relate to global rates by q_l = R_z(theta) q_g' with
R_z = [[c, s, 0], [-s, c, 0], [0, 0, 1]] (the transpose of Fossen's R(psi)).

Eq 3 written out with diagonal mass and linear damping (Fossen's signs; ERRATA):

    m11 u' =  m22 v r - d11 u + X + w_u
    m22 v' = -m11 u r - d22 v + Y + w_v
    m33 r' = (m11 - m22) u v - d33 r + N + w_r

Forces and disturbances are held constant over one integration step (zero-order hold). The hot
path works on plain floats: one RK4 step costs a few microseconds in CPython.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vessel.model.params import VesselParams
from vessel.values import quick_init


@dataclass(frozen=True, slots=True)
class HullState:
    """State of one hull.

    x, y: CG position [m; global NED, x North, y East]
    theta: heading [rad; clockwise from North]
    u, v: surge and sway speed of the CG [m/s; body frame]
    r: yaw rate [rad/s]
    """

    x: float
    y: float
    theta: float
    u: float
    v: float
    r: float


@dataclass(frozen=True, slots=True)
class BodyForces:
    """Forces and moment on the hull, body frame: surge X [N], sway Y [N], yaw N [N m].

    Used both for the propulsion wrench tau (eq 7-9) and for the disturbance w_l of eq 3.
    """

    surge_n: float = 0.0
    sway_n: float = 0.0
    yaw_nm: float = 0.0


@dataclass(frozen=True, slots=True)
class BodyAcceleration:
    """Time derivatives of the body rates: u' [m/s^2], v' [m/s^2], r' [rad/s^2]."""

    u_dot: float
    v_dot: float
    r_dot: float


NO_FORCE = BodyForces()


def body_acceleration(
    state: HullState, tau: BodyForces, params: VesselParams, disturbance: BodyForces = NO_FORCE
) -> BodyAcceleration:
    """Eq 3 (corrected, see ERRATA): body-frame accelerations of the hull."""
    u_dot, v_dot, r_dot = _accelerations(
        state.u, state.v, state.r,
        tau.surge_n + disturbance.surge_n,
        tau.sway_n + disturbance.sway_n,
        tau.yaw_nm + disturbance.yaw_nm,
        params,
    )
    return BodyAcceleration(u_dot, v_dot, r_dot)


def _accelerations(
    u: float, v: float, r: float, fx: float, fy: float, fn: float, p: VesselParams
) -> tuple[float, float, float]:
    return (
        (p.m22 * v * r - p.d11 * u + fx) / p.m11,
        (-p.m11 * u * r - p.d22 * v + fy) / p.m22,
        ((p.m11 - p.m22) * u * v - p.d33 * r + fn) / p.m33,
    )


def body_rhs(
    state: HullState, tau: BodyForces, params: VesselParams, disturbance: BodyForces = NO_FORCE
) -> tuple[float, float, float, float, float, float]:
    """Right-hand side of the body-form model: (x', y', theta', u', v', r')."""
    return _rhs(
        state.x, state.y, state.theta, state.u, state.v, state.r,
        tau.surge_n + disturbance.surge_n,
        tau.sway_n + disturbance.sway_n,
        tau.yaw_nm + disturbance.yaw_nm,
        params,
    )


def _rhs(
    x: float, y: float, theta: float, u: float, v: float, r: float,
    fx: float, fy: float, fn: float, p: VesselParams,
) -> tuple[float, float, float, float, float, float]:
    c = math.cos(theta)
    s = math.sin(theta)
    u_dot, v_dot, r_dot = _accelerations(u, v, r, fx, fy, fn, p)
    return (u * c - v * s, u * s + v * c, r, u_dot, v_dot, r_dot)


def rk4_step(
    state: HullState,
    tau: BodyForces,
    params: VesselParams,
    dt: float,
    disturbance: BodyForces = NO_FORCE,
) -> HullState:
    """One classical Runge-Kutta step of length `dt` [s] with tau and disturbance held constant."""
    fx = tau.surge_n + disturbance.surge_n
    fy = tau.sway_n + disturbance.sway_n
    fn = tau.yaw_nm + disturbance.yaw_nm
    x0, y0, t0, u0, v0, r0 = state.x, state.y, state.theta, state.u, state.v, state.r
    h2 = 0.5 * dt
    k1 = _rhs(x0, y0, t0, u0, v0, r0, fx, fy, fn, params)
    k2 = _rhs(x0 + h2 * k1[0], y0 + h2 * k1[1], t0 + h2 * k1[2],
              u0 + h2 * k1[3], v0 + h2 * k1[4], r0 + h2 * k1[5], fx, fy, fn, params)
    k3 = _rhs(x0 + h2 * k2[0], y0 + h2 * k2[1], t0 + h2 * k2[2],
              u0 + h2 * k2[3], v0 + h2 * k2[4], r0 + h2 * k2[5], fx, fy, fn, params)
    k4 = _rhs(x0 + dt * k3[0], y0 + dt * k3[1], t0 + dt * k3[2],
              u0 + dt * k3[3], v0 + dt * k3[4], r0 + dt * k3[5], fx, fy, fn, params)
    h6 = dt / 6.0
    return HullState(
        x0 + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        y0 + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        t0 + h6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        u0 + h6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        v0 + h6 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        r0 + h6 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
    )


def global_acceleration(
    theta: float,
    x_dot: float,
    y_dot: float,
    theta_dot: float,
    tau: BodyForces,
    params: VesselParams,
    disturbance: BodyForces = NO_FORCE,
) -> tuple[float, float, float]:
    """Eq 5 (global form): q_g'' = R_z^-1 [m^-1 (A q_l + w_l + tau) - R_z' R_z^-1 q_l].

    Takes the global rates (x', y', theta') and returns (x'', y'', theta'').
    R_z' R_z^-1 = r [[0, 1, 0], [-1, 0, 0], [0, 0, 0]] (ERRATA), so the bracket's last term is
    r (v, -u, 0).
    """
    c = math.cos(theta)
    s = math.sin(theta)
    u = c * x_dot + s * y_dot  # q_l = R_z q_g'
    v = -s * x_dot + c * y_dot
    r = theta_dot
    u_dot, v_dot, r_dot = _accelerations(
        u, v, r,
        tau.surge_n + disturbance.surge_n,
        tau.sway_n + disturbance.sway_n,
        tau.yaw_nm + disturbance.yaw_nm,
        params,
    )
    bx = u_dot - r * v  # m^-1(...) - R_z' R_z^-1 q_l
    by = v_dot + r * u
    return (c * bx - s * by, s * bx + c * by, r_dot)


def global_to_body_acceleration(
    theta: float, u: float, v: float, r: float, x_ddot: float, y_ddot: float, theta_ddot: float
) -> BodyAcceleration:
    """Inverse of the kinematic part of eq 5: (x'', y'', theta'') to (u', v', r')."""
    c = math.cos(theta)
    s = math.sin(theta)
    ax = c * x_ddot + s * y_ddot
    ay = -s * x_ddot + c * y_ddot
    return BodyAcceleration(ax + r * v, ay - r * u, theta_ddot)


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (HullState, BodyForces, BodyAcceleration):
    quick_init(_value_type)
