"""Transition: from where the boat is to its slot in a new relation, on a straight path.

A new version of the formation can move a slot by many metres: from line abreast to column the
outer boats drop back 18 m and step 9 m aside. Formation re-entered through the planner (eq 26-28)
moves the relation's own outputs from where they are to their targets at the rate xi. For l-psi that
is a spiral about the leader whose bearing moves at xi / l: 4 to 5 minutes for the tail of a column
7 boats long, each boat planned against a leader that is itself still on its way (and a boat asked to
drop back faster than it can slow down stops its propeller). An l-l follower leaving a column starts
on the line of its leaders, where the l-l model is singular and two distances fix only a mirror pair.

The path. At entry the control point p0 and the slot S0 (the relation's desired point, its leaders
as the follower sees them) give the offset o = p0 - S0, held in the frame of the first leader's
reference heading; the planned point is

    P(t) = S(t) + (1 - sigma(t)) o

with S(t) the slot as the relation puts it now and sigma the ramp of `vessel.control.paths`, over a
duration that suits the move and the speed the boat can gain or lose. Seen from the formation P
moves on the straight segment from p0 to the slot. A follower of a follower sees its leader's
deviation from its own slot in S, scaled by `leader_feedback`; where the leader flies the same sigma,
d_k = (1 - sigma) d_k(t0) follows down a chain of l-psi relations: every boat on a straight line,
all the same share of the way at each moment, the paths the supervisor's transition check
(`formation_config.live`) looks at.

The law. The sliding-mode law (eq 35-40) on the l-psi model of the relation's first leader, whatever
the relation's scheme: one distance and one bearing have no mirror point and no singular line. The
planned outputs are those of P in the leader's frame, r = R(-theta_1)(P - q_1): y_d = (|r|, atan2 r),
their rates from r' = -sigma' o and r'' = -sigma'' o; how the slot itself moves in that frame (the
leaders' deviations from their references, a few centimetres a second) is left to the law as a
disturbance. At the end of the ramp formation takes over on the relation's own model, holding its
targets from the first tick (`ControlInputs.at_slot`: the boat is at the slot).
"""

from __future__ import annotations

import math

from vessel.control.base import ControlContext, ControlInputs, ControlOutput, OutputTracking
from vessel.control.followers import SlidingMonitor
from vessel.control.paths import Ramp, transition_time
from vessel.control.smc import Desired, SlidingModeController
from vessel.model.geometry import PointKinematics, control_point


def _in_frame(q: PointKinematics, x: float, y: float) -> tuple[float, float]:
    """The world vector (x, y) in the frame of the leader's heading."""
    c, s = math.cos(q.theta), math.sin(q.theta)
    return c * x + s * y, -s * x + c * y


def planned_outputs(slot: tuple[float, float], offset: tuple[float, float],
                    sigma: tuple[float, float, float]) -> Desired:
    """(l, psi) of the planned point slot + (1 - sigma) offset in the leader's frame, with their
    first two derivatives for sigma's (sigma, sigma', sigma''): the slot held still in that frame."""
    s, s_dot, s_ddot = sigma
    ox, oy = offset
    rx, ry = slot[0] + (1.0 - s) * ox, slot[1] + (1.0 - s) * oy
    vx, vy = -s_dot * ox, -s_dot * oy
    ax, ay = -s_ddot * ox, -s_ddot * oy
    l2 = max(rx * rx + ry * ry, 1e-12)
    dist = math.sqrt(l2)
    radial = rx * vx + ry * vy
    cross = rx * vy - ry * vx
    l_dot = radial / dist
    l_ddot = (vx * vx + vy * vy + rx * ax + ry * ay) / dist - radial * radial / (l2 * dist)
    psi_dot = cross / l2
    psi_ddot = (rx * ay - ry * ax) / l2 - 2.0 * cross * radial / (l2 * l2)
    return (dist, math.atan2(ry, rx)), (l_dot, psi_dot), (l_ddot, psi_ddot)


class Transition:
    """The straight path to a new slot (see the module docstring)."""

    def __init__(self, context: ControlContext) -> None:
        self.context = context
        self.monitor = SlidingMonitor(context.monitor)
        self.law: SlidingModeController | None = None
        self.ramp: Ramp | None = None
        self._offset = (0.0, 0.0)  # o in the first leader's frame [m]
        self._slot = (0.0, 0.0)  # the slot in that frame, the last the relation gave [m]

    def enter(self, inputs: ControlInputs) -> None:
        c = self.context
        self.law = SlidingModeController(c.params, c.sliding_mode, "l-psi", c.spec.targets, c.d_m)
        self.monitor.reset()
        q = inputs.leaders[0]
        px, py = control_point(inputs.own, c.d_m)
        if inputs.target is None:  # no slot to go to: hold where it is and hand over at once
            self._slot, self._offset = _in_frame(q, px - q.x, py - q.y), (0.0, 0.0)
            self.ramp = Ramp(inputs.t, 0.0, 0.0)
            return
        (sx, sy), _ = inputs.target
        self._slot = _in_frame(q, sx - q.x, sy - q.y)
        self._offset = _in_frame(q, px - sx, py - sy)
        _, duration = transition_time((px, py), inputs.target, c.transition)
        self.ramp = Ramp(inputs.t, duration, c.transition.ramp_s)

    def step(self, inputs: ControlInputs) -> ControlOutput:
        if self.law is None or self.ramp is None:
            self.enter(inputs)
        assert self.law is not None and self.ramp is not None
        q = inputs.leaders[0]
        if inputs.target is not None:
            (sx, sy), _ = inputs.target
            self._slot = _in_frame(q, sx - q.x, sy - q.y)
        desired = planned_outputs(self._slot, self._offset, self.ramp.sample(inputs.t))
        out = self.law.step(inputs.t, inputs.own, (q,), inputs.disturbance, desired)
        tracking = OutputTracking(out.y, out.y_d, out.error, out.s, out.k)
        return ControlOutput(out.command, tracking, self.monitor.update(inputs.t, out),
                             finished=inputs.t >= self.ramp.end_s - 1e-9)

