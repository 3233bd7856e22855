"""A vessel leader as its followers see it: feedback from where it is, feed-forward from its reference.

Every node of a formation has a reference, the smooth motion it is meant to have: a virtual leader's
trajectory, a vessel's place in the steady formation (computed leader to follower by
`formation_config.references` and published beside the measured state). A reference's CG and
heading come with exact derivatives and carry no measurement noise.

`leader_view` combines the two for a follower's input-output model: the position from the leader's
*measured* control point, set back by the leader's d along the reference heading, weighted by the
follower's `feedback` against the reference position (feedback: the follower answers that share of
where the leader really is off its reference), and the velocity, acceleration, heading and its
rates from the reference (feed-forward without differentiated noise). feedback = 1 follows the
leader wholly; 0 flies the plan alone (a virtual structure); in between, a leader's deviation
reaches its followers attenuated level by level, so that errors do not build up down a long chain
(docs/model.md). When the leader holds its slot this
is exactly the steady formation, whatever its hull heading: a hull crabbing under a side force
(its CG d sin(crab) to the side of its control point, its heading off its course) does not turn
the shape behind it.
"""

from __future__ import annotations

import math

from vessel.model.geometry import PointKinematics


def reference_point(reference: PointKinematics, d_m: float) -> tuple[float, float]:
    """The control point of a reference: its CG moved d ahead along its heading."""
    return reference.x + d_m * math.cos(reference.theta), reference.y + d_m * math.sin(reference.theta)


def leader_view(measured: PointKinematics, reference: PointKinematics | None, d_m: float,
                feedback: float = 1.0) -> PointKinematics:
    """A leader as its followers' relations see it (see the module docstring); `d_m` is the leader's
    control-point distance (0 for a virtual leader), `feedback` the share of its deviation from its
    reference the follower answers. Without a reference, the measured kinematics."""
    if reference is None:
        return measured
    px = measured.x + d_m * math.cos(measured.theta)
    py = measured.y + d_m * math.sin(measured.theta)
    c, s = math.cos(reference.theta), math.sin(reference.theta)
    x = reference.x + feedback * (px - d_m * c - reference.x)
    y = reference.y + feedback * (py - d_m * s - reference.y)
    return PointKinematics(x, y, reference.x_dot, reference.y_dot, reference.x_ddot,
                           reference.y_ddot, reference.theta, reference.theta_dot, reference.theta_ddot)
