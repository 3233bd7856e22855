"""The paper's controllers behind the `Controller` seam.

- `CourseKeeper`        PID course keeping to the desired point's speed and heading (Sect. 6.1,
                        eq 29-34); integrators cleared on every entry.
- `SlidingModeFollower` the sliding-mode law on the relation's scheme (eq 35-47), the planner
                        re-seeded on every entry, with the runtime check of eq 42.
- `OneLeaderFallback`   an l-l follower that lost one leader: l-psi on the other, aimed where the
                        l-l relation put the control point at the moment of the loss.
"""

from __future__ import annotations

import math

from vessel.control.base import NEUTRAL, ControlContext, ControlInputs, ControlOutput, MonitorSettings, OutputTracking
from vessel.control.giveway import Push, give_way
from vessel.control.pid import CourseKeeping, CourseReference
from vessel.control.smc import SlidingModeController, SlidingModeOutput
from vessel.model.relation import desired_point


class CourseKeeper:
    """Course keeping to the reference speed and heading, giving way to its leaders
    (`vessel.control.giveway`); neutral while there is no reference."""

    def __init__(self, context: ControlContext) -> None:
        self.pid = CourseKeeping(context.params, context.pid_gains)
        self.min_separation_m = context.min_separation_m
        self.d22 = context.params.d22

    def enter(self, inputs: ControlInputs) -> None:
        del inputs
        self.pid.reset()

    def step(self, inputs: ControlInputs) -> ControlOutput:
        if inputs.reference is None:
            return ControlOutput(NEUTRAL)
        ref = inputs.reference
        heading, speed = give_way(inputs.own, ref.theta, ref.u, inputs.hulls, self.min_separation_m,
                                  extra_m=inputs.hull_extra_m, push=Push.of(inputs.own, inputs.disturbance, self.d22))
        if (heading, speed) != (ref.theta, ref.u):
            ref = CourseReference(speed, 0.0, heading, 0.0)
        return ControlOutput(self.pid.step(inputs.dt, inputs.own, inputs.own_accel.u_dot, ref))


class SlidingMonitor:
    """Eq 42 watched at run time: s s' <= -eta |s| outside the boundary layer, with s' from
    consecutive ticks (phi as widened for the sampling rate); a violation counts once it has lasted
    `violation_hold_s`."""

    def __init__(self, settings: MonitorSettings) -> None:
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        self._violating_since: list[float | None] = [None, None]
        self._last_s: tuple[float, float] | None = None
        self._last_t: float | None = None

    def update(self, t: float, out: SlidingModeOutput) -> bool:
        flagged = False
        if self._last_s is not None and self._last_t is not None and t > self._last_t:
            dt = t - self._last_t
            for i in range(2):
                s = out.s[i]
                s_dot = (s - self._last_s[i]) / dt
                bad = abs(s) > out.phi[i] and s * s_dot > -out.eta[i] * abs(s)
                if not bad:
                    self._violating_since[i] = None
                    continue
                since = self._violating_since[i]
                if since is None:
                    self._violating_since[i] = since = t
                flagged = flagged or t - since >= self.settings.violation_hold_s
        self._last_s = out.s
        self._last_t = t
        return flagged


def _output(t: float, out: SlidingModeOutput, monitor: SlidingMonitor, det_margin: float) -> ControlOutput:
    tracking = OutputTracking(out.y, out.y_d, out.error, out.s, out.k)
    return ControlOutput(out.command, tracking, monitor.update(t, out), out.det_margin < det_margin)


class SlidingModeFollower:
    """The sliding-mode law on all of the relation's leaders."""

    def __init__(self, context: ControlContext) -> None:
        spec = context.spec
        self.law = SlidingModeController(context.params, context.sliding_mode, spec.scheme, spec.targets,
                                         context.d_m)
        self.monitor = SlidingMonitor(context.monitor)
        self.det_margin = context.monitor.det_margin

    def enter(self, inputs: ControlInputs) -> None:
        self.law.enter(inputs.t, inputs.own, inputs.leaders, inputs.at_slot)
        self.monitor.reset()

    def step(self, inputs: ControlInputs) -> ControlOutput:
        out = self.law.step(inputs.t, inputs.own, inputs.leaders, inputs.disturbance)
        return _output(inputs.t, out, self.monitor, self.det_margin)


class OneLeaderFallback:
    """l-psi on the one fresh leader of an l-l relation, at the distance and bearing from it where
    the l-l relation put the control point when the other was lost."""

    def __init__(self, context: ControlContext) -> None:
        self.context = context
        self.law: SlidingModeController | None = None
        self.monitor = SlidingMonitor(context.monitor)

    def enter(self, inputs: ControlInputs) -> None:
        c = self.context
        keep = 0 if inputs.fresh[0] else 1
        remaining = inputs.leaders[keep]
        point = desired_point(c.spec, inputs.leaders)
        if point is None:
            dist, psi = c.spec.targets[keep], math.pi
        else:
            (px, py), _ = point
            dist = math.hypot(px - remaining.x, py - remaining.y)
            psi = math.remainder(math.atan2(py - remaining.y, px - remaining.x) - remaining.theta, math.tau)
        self.law = SlidingModeController(c.params, c.sliding_mode, "l-psi", (dist, psi), c.d_m)
        self.law.enter(inputs.t, inputs.own, inputs.usable)
        self.monitor.reset()

    def step(self, inputs: ControlInputs) -> ControlOutput:
        if self.law is None:
            self.enter(inputs)
        assert self.law is not None
        out = self.law.step(inputs.t, inputs.own, inputs.usable, inputs.disturbance)
        return _output(inputs.t, out, self.monitor, self.context.monitor.det_margin)
