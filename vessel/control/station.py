"""Station keeping: hold the control point near where it was when the mode was entered.

A boat without reverse cannot stop on a point, so this is the simplest law that stays near one:
course keeping (`vessel.control.pid`) with the bow pointed at the station and a speed that falls
in proportion to the distance, zero inside a dead band. Outside the dead band the control point
closes on the station at up to `max_speed_mps`; inside it the boat drifts until it leaves it again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vessel.control.base import NEUTRAL, ControlContext, ControlInputs, ControlOutput
from vessel.control.pid import CourseKeeping, CourseReference
from vessel.model.geometry import control_point


@dataclass(frozen=True, slots=True)
class StationSettings:
    """Dead band [m], speed per metre of distance [1/s] and the highest speed [m/s]."""

    dead_band_m: float = 1.0
    speed_per_m: float = 0.1
    max_speed_mps: float = 0.5


class StationKeeper:
    """Keeps the control point near its position at entry."""

    def __init__(self, context: ControlContext, settings: StationSettings = StationSettings()) -> None:
        self.context = context
        self.settings = settings
        self.pid = CourseKeeping(context.params, context.pid_gains)
        self.station: tuple[float, float] | None = None

    def enter(self, inputs: ControlInputs) -> None:
        self.station = control_point(inputs.own, self.context.d_m)
        self.pid.reset()

    def step(self, inputs: ControlInputs) -> ControlOutput:
        if self.station is None:
            self.enter(inputs)
        assert self.station is not None
        px, py = control_point(inputs.own, self.context.d_m)
        dx, dy = self.station[0] - px, self.station[1] - py
        distance = math.hypot(dx, dy)
        if distance <= self.settings.dead_band_m:
            return ControlOutput(NEUTRAL)
        speed = min(self.settings.max_speed_mps, self.settings.speed_per_m * distance)
        reference = CourseReference(speed, 0.0, math.atan2(dy, dx), 0.0)
        return ControlOutput(self.pid.step(inputs.dt, inputs.own, inputs.own_accel.u_dot, reference))
