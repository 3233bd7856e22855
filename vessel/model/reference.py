"""A vessel leader as its followers see it: feedback from where it is, feed-forward from its reference.

Every node of a formation has a reference, the smooth motion it is meant to have: a virtual leader's
trajectory, a vessel's place in the steady formation (computed leader to follower by
`formation_config.references` and published beside the measured state). A reference's CG and
heading come with exact derivatives and carry no measurement noise.

`leader_view` combines the two for a follower's input-output model: the position from the leader's
*measured* control point, set back by the leader's d along the reference heading (feedback: the
follower answers where the leader really is), and the velocity, acceleration, heading and its rates
from the reference (feed-forward without differentiated noise). When the leader holds its slot this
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


def leader_view(measured: PointKinematics, reference: PointKinematics | None, d_m: float) -> PointKinematics:
    """A leader as its followers' relations see it (see the module docstring); `d_m` is the leader's
    control-point distance (0 for a virtual leader). Without a reference, the measured kinematics."""
    if reference is None:
        return measured
    px = measured.x + d_m * math.cos(measured.theta)
    py = measured.y + d_m * math.sin(measured.theta)
    c, s = math.cos(reference.theta), math.sin(reference.theta)
    return PointKinematics(px - d_m * c, py - d_m * s, reference.x_dot, reference.y_dot, reference.x_ddot,
                           reference.y_ddot, reference.theta, reference.theta_dot, reference.theta_ddot)
