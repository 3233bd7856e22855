"""The follow relation as geometry: which control point a relation asks for, given its leaders.

A follower holds its control point p either at distance l and bearing psi from one leader (l-psi:
psi measured from the leader's heading, clockwise) or at distances l13 and l23 from two leaders
(l-l: two circles, whose two crossings are told apart by the side of the line from the first leader
to the second).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from vessel.model.geometry import PointKinematics
from vessel.values import quick_init

Scheme = Literal["l-l", "l-psi"]
Side = Literal["left", "right"]


@dataclass(frozen=True, slots=True)
class FollowSpec:
    """The follow relation as the controllers need it: scheme, targets (l13, l23) [m] or
    (l [m], psi [rad]), and for l-l the side of the line from the first leader to the second."""

    scheme: Scheme
    targets: tuple[float, float]
    side: Side = "right"


def desired_point(spec: FollowSpec, leaders: tuple[PointKinematics, ...]
                  ) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The control point the relation asks for now, and its velocity (from the leaders' velocities:
    exact for a relation held at constant targets). None where l-l has no solution."""
    if spec.scheme == "l-psi":
        q = leaders[0]
        angle = q.theta + spec.targets[1]
        c, s = math.cos(angle), math.sin(angle)
        dist = spec.targets[0]
        return ((q.x + dist * c, q.y + dist * s),
                (q.x_dot - dist * q.theta_dot * s, q.y_dot + dist * q.theta_dot * c))
    q1, q2 = leaders
    ex, ey = q2.x - q1.x, q2.y - q1.y
    base = math.hypot(ex, ey)
    l13, l23 = spec.targets
    if base < 1e-9:
        return None
    along = (l13 * l13 - l23 * l23 + base * base) / (2.0 * base)
    h2 = l13 * l13 - along * along
    if h2 < 0.0:
        return None
    h = math.sqrt(h2) * (1.0 if spec.side == "right" else -1.0)
    ux, uy = ex / base, ey / base
    px = q1.x + along * ux - h * uy
    py = q1.y + along * uy + h * ux
    # (p - q_i) . (p' - q_i') = 0 for both leaders: a 2x2 system for p'.
    a11, a12 = px - q1.x, py - q1.y
    a21, a22 = px - q2.x, py - q2.y
    b1 = a11 * q1.x_dot + a12 * q1.y_dot
    b2 = a21 * q2.x_dot + a22 * q2.y_dot
    det = a11 * a22 - a12 * a21
    if abs(det) < 1e-9:
        vel = (0.5 * (q1.x_dot + q2.x_dot), 0.5 * (q1.y_dot + q2.y_dot))
    else:
        vel = ((a22 * b1 - a12 * b2) / det, (-a21 * b1 + a11 * b2) / det)
    return (px, py), vel


def nearest_slot(spec: FollowSpec, leaders: tuple[PointKinematics, ...]
                 ) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """Where l-l has no point (its leaders further apart than l13 + l23, or nearer than
    |l13 - l23|): the point of the leaders' line where the two circles' radical axis crosses it,
    the point the slot would be born at were the leaders to close up or open out (continuous with
    `desired_point` at the bound), moving with the leaders' velocities weighted by where it lies
    between them. A boat in rejoin steers for it, so that it keeps up with its leaders until the
    slot exists again; it is never a slot to fly formation on. None for l-psi (always a point) and
    for leaders on top of each other."""
    if spec.scheme != "l-l":
        return None
    q1, q2 = leaders
    ex, ey = q2.x - q1.x, q2.y - q1.y
    base = math.hypot(ex, ey)
    if base < 1e-9:
        return None
    l13, l23 = spec.targets
    along = (l13 * l13 - l23 * l23 + base * base) / (2.0 * base)
    w = along / base
    return ((q1.x + w * ex, q1.y + w * ey),
            ((1.0 - w) * q1.x_dot + w * q2.x_dot, (1.0 - w) * q1.y_dot + w * q2.y_dot))


def desired_or_nearest(spec: FollowSpec, leaders: tuple[PointKinematics, ...]
                       ) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """`desired_point`, or where l-l has none, `nearest_slot`: what a follower steers for and is
    measured against."""
    got = desired_point(spec, leaders)
    return got if got is not None else nearest_slot(spec, leaders)


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (FollowSpec,):
    quick_init(_value_type)
