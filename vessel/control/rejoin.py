"""Rejoin: back to a point behind the slot, keeping steerage way, for formation to enter from there.

The boat has no reverse and turns only with thrust, so a follower ahead of its slot cannot be
driven back by the sliding-mode law (it asks for a force astern and gets a stopped propeller), and
an l-l follower that drifted to its leaders' line would, from the other side, hold both distances on
the mirror point. Rejoin steers the control point to the *aim point*, `behind_m` astern of the slot
along the slot's course, with course keeping (`vessel.control.pid`):

- aim point ahead: head for it, at the slot's speed plus `gain_per_s` per metre still to go,
  between `steerage_mps` (the least at which the rudder still turns the boat) and `max_speed_mps`;
- aim point abeam or astern: hold the slot's course at steerage speed, closing sideways by up to
  `max_offset_rad` of course, and let the slot come up.

Rejoin gives way to its leaders (`vessel.control.giveway`) before it steers.

The stack decides when the manoeuvre is over (behind the slot, abeam within a box, on the right side)
and formation re-enters through the planner from where the boat is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vessel.control.base import NEUTRAL, ControlContext, ControlInputs, ControlOutput
from vessel.control.giveway import GiveWaySettings, Push, give_way
from vessel.control.pid import CourseKeeping, CourseReference
from vessel.model.geometry import control_point


@dataclass(frozen=True, slots=True)
class RejoinSettings:
    behind_m: float = 0.7
    steerage_mps: float = 0.25
    max_speed_mps: float = 0.9
    gain_per_s: float = 0.25
    max_offset_rad: float = 0.5


class Rejoin:
    """The rejoin manoeuvre (see the module docstring)."""

    def __init__(self, context: ControlContext, settings: RejoinSettings = RejoinSettings()) -> None:
        self.context = context
        self.settings = settings
        self.pid = CourseKeeping(context.params, context.pid_gains)
        self.give_way = GiveWaySettings(steerage_mps=settings.steerage_mps, max_speed_mps=settings.max_speed_mps)

    def enter(self, inputs: ControlInputs) -> None:
        del inputs
        self.pid.reset()

    def aim(self, inputs: ControlInputs) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """The aim point and the slot's unit course, None without a slot."""
        if inputs.target is None:
            return None
        (sx, sy), (vx, vy) = inputs.target
        speed = math.hypot(vx, vy)
        if speed < 1e-6:
            return None
        ux, uy = vx / speed, vy / speed
        b = self.settings.behind_m
        return (sx - b * ux, sy - b * uy), (ux, uy)

    def step(self, inputs: ControlInputs) -> ControlOutput:
        got = self.aim(inputs)
        if got is None or inputs.target is None:
            return ControlOutput(NEUTRAL)
        (ax, ay), (ux, uy) = got
        st = self.settings
        px, py = control_point(inputs.own, self.context.d_m)
        dx, dy = ax - px, ay - py
        along = dx * ux + dy * uy
        across = -dx * uy + dy * ux  # positive: the aim point is to starboard of the slot's course
        slot_speed = math.hypot(*inputs.target[1])
        course = math.atan2(uy, ux)
        if along > 0.0:
            heading = math.atan2(dy, dx)
            speed = slot_speed + st.gain_per_s * along
        else:
            heading = course + max(-st.max_offset_rad, min(st.max_offset_rad, 0.3 * across))
            speed = st.steerage_mps
        speed = max(st.steerage_mps, min(st.max_speed_mps, speed))
        heading, speed = give_way(inputs.own, heading, speed, inputs.hulls, self.context.min_separation_m,
                                  self.give_way, inputs.hull_extra_m,
                                  Push.of(inputs.own, inputs.disturbance, self.context.params.d22))
        ref = CourseReference(speed, 0.0, heading, 0.0)
        return ControlOutput(self.pid.step(inputs.dt, inputs.own, inputs.own_accel.u_dot, ref))

