"""Control point and leader kinematics in the global NED frame.

The follower controls a point p a distance d ahead of its CG on the centre line (Sect. 4, Fig. 4):

    p = (x3 + d cos theta3, y3 + d sin theta3)

Leaders enter the input-output models through the position, velocity and acceleration of their CG,
and their heading, yaw rate and yaw acceleration (eq 24's B term needs the accelerations, so states
on the wire carry them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.values import quick_init

DEFAULT_CONTROL_POINT_M = 2.0  # d [m]: the paper's control point ahead of the CG (Sect. 4, Table 4)


@dataclass(frozen=True, slots=True)
class PointKinematics:
    """A leader's CG in the global frame.

    x, y [m], x_dot, y_dot [m/s], x_ddot, y_ddot [m/s^2]: NED position and its derivatives.
    theta [rad], theta_dot [rad/s], theta_ddot [rad/s^2]: heading and its derivatives.
    """

    x: float
    y: float
    x_dot: float
    y_dot: float
    x_ddot: float
    y_ddot: float
    theta: float = 0.0
    theta_dot: float = 0.0
    theta_ddot: float = 0.0


def wrap_angle(angle_rad: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    wrapped = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if wrapped <= -math.pi else wrapped


def leader_kinematics(state: HullState, accel: BodyAcceleration) -> PointKinematics:
    """Global kinematics of a hull's CG from its body state and body accelerations.

    x'' = (u' - v r) cos theta - (v' + u r) sin theta, and alike for y'' (eq 4 differentiated).
    """
    c = math.cos(state.theta)
    s = math.sin(state.theta)
    ax = accel.u_dot - state.v * state.r
    ay = accel.v_dot + state.u * state.r
    u, v = state.u, state.v
    return PointKinematics(state.x, state.y, u * c - v * s, u * s + v * c, ax * c - ay * s, ax * s + ay * c,
                           state.theta, state.r, accel.r_dot)


def control_point(state: HullState, d: float) -> tuple[float, float]:
    """Global position of the control point p, distance d [m] ahead of the CG."""
    return state.x + d * math.cos(state.theta), state.y + d * math.sin(state.theta)


def control_point_velocity(state: HullState, d: float) -> tuple[float, float]:
    """Global velocity of p: the CG velocity plus d r (-sin theta, cos theta)."""
    c = math.cos(state.theta)
    s = math.sin(state.theta)
    return (state.u * c - state.v * s - d * state.r * s,
            state.u * s + state.v * c + d * state.r * c)


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (PointKinematics,):
    quick_init(_value_type)
