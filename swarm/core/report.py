"""What a node says of one tick: the flags of its messages, its errors, its telemetry, the act
record the simulation world keeps (`swarm.wire.codec` version 5), `ErrorWatch`, the alert of a
follower that has been off its slot for too long, and `HardwareWatch`, the alert of a boat's problem."""

from __future__ import annotations

import math
import time

from swarm.core.boat import HardwareHealth, NavigationFix, problem_cause
from swarm.wire import codec
from vessel.control.modes import Mode
from vessel.control.stack import TickReport
from vessel.model.geometry import control_point

NAN2 = (math.nan, math.nan)


def flags_of(tel: TickReport) -> int:
    flags = 0
    if tel.command.saturated:
        flags |= codec.FLAG_SATURATED
    if tel.sliding_violation:
        flags |= codec.FLAG_SLIDING
    if tel.det_margin_low:
        flags |= codec.FLAG_DET_LOW
    return flags


def errors(fix: NavigationFix | None, tel: TickReport, d_m: float,
           reference_point: tuple[float, float] | None) -> tuple[float, float]:
    """The control point's distance to the desired point and to the reference's point (NaN without)."""
    error = shape = math.nan
    if fix is not None:
        px, py = control_point(fix.state, d_m)
        if tel.desired_point is not None:
            error = math.hypot(px - tel.desired_point[0], py - tel.desired_point[1])
        if reference_point is not None:
            shape = math.hypot(px - reference_point[0], py - reference_point[1])
    return error, shape


def act_record(vessel_id: str, number: int, tel: TickReport, error: float, ref: tuple[float, ...] | None,
               state: bytes | None = None) -> codec.Act:
    """The tick as the world records it, in the act that carries its command (with, in lockstep,
    the vessel's state of the tick as it put it on its key)."""
    tr, w = tel.tracking, tel.disturbance
    return codec.Act(vessel_id, number, tel.command.n_rps, tel.command.alpha_rad, tel.mode.value,
                     flags_of(tel) | codec.FLAG_RECORD, tr.y if tr else NAN2, tr.y_d if tr else NAN2,
                     tr.s if tr else NAN2, tr.k if tr else NAN2, error, ref, state,
                     (w.surge_n, w.sway_n) if w is not None else None)


def telemetry(vessel_id: str, number: int, tel: TickReport, ages: dict[str, float], error: float, shape: float,
              rejected: int, t: float | None = None, fix: NavigationFix | None = None) -> codec.Telemetry:
    """A tick's telemetry, stamped `t` (the fleet's clock; now when None), with the hull of the tick's `fix`."""
    tr = tel.tracking
    w = tel.disturbance
    s = None if fix is None else fix.state
    return codec.Telemetry(
        id=vessel_id, seq=number, t=time.time() if t is None else t, mode=tel.mode.value, reason=tel.reason[:200],
        n_rps=tel.command.n_rps, alpha_rad=tel.command.alpha_rad, outputs=tr.y if tr else NAN2,
        desired=tr.y_d if tr else NAN2, s=tr.s if tr else NAN2, k=tr.k if tr else NAN2, error_m=error,
        flags=flags_of(tel), rejected=rejected, leader_ages_s=ages,
        w_hat=(w.surge_n, w.sway_n, w.yaw_nm) if w else (0.0, 0.0, 0.0), shape_error_m=shape,
        cg=None if s is None else (s.x, s.y, s.theta, s.u, s.v, s.r))


def shutdown_telemetry(vessel_id: str, number: int, rejected: int) -> codec.Telemetry:
    """The last telemetry of a node that stops: idle, nothing commanded."""
    return codec.Telemetry(id=vessel_id, seq=number, t=time.time(), mode=Mode.IDLE.value, reason="shut down",
                           n_rps=0.0, alpha_rad=0.0, outputs=NAN2, desired=NAN2, s=NAN2, k=NAN2, error_m=math.nan,
                           flags=0, rejected=rejected)


ERROR_HOLD_S = 2.0  # how long a follower's error may stay over the file's bound before the alert [s]
WATCHED = (Mode.FORMATION, Mode.DEGRADED)  # the modes that hold a slot (travelling modes do not count)


class ErrorWatch:
    """`formation.error`: a follower in formation (or degraded) whose control point has stayed more
    than `threshold_m` (the file's `checks.error_alert_m`) from its desired point for `hold_s`
    raises one warning; one `info` says when it is back within the bound. A crew sees a boat that
    reports formation but is far from where it should be (a virtual leader that jumped, a stuck
    rudder, a hull held by a line)."""

    def __init__(self, threshold_m: float, hold_s: float = ERROR_HOLD_S) -> None:
        self.threshold_m = threshold_m
        self.hold_s = hold_s
        self.since: float | None = None  # when the error went over, in the tick's time
        self.raised = False

    def update(self, t: float, mode: Mode, error: float) -> tuple[str, str] | None:
        """(level, text) of an alert to raise on this tick, or None."""
        if mode in WATCHED and error > self.threshold_m:
            if self.since is None:
                self.since = t
            if not self.raised and t - self.since >= self.hold_s - 1e-9:
                self.raised = True
                return "warning", (f"{error:.2f} m off its slot for {t - self.since:.1f} s in mode {mode.value} "
                                   f"(the bound is {self.threshold_m:g} m)")
            return None
        self.since = None
        if not self.raised:
            return None
        self.raised = False
        if mode in WATCHED:
            return "info", f"back within {self.threshold_m:g} m of its slot"
        return "info", f"no longer holding a slot (mode {mode.value})"


class HardwareWatch:
    """`hardware`: the boat's adapter says what is wrong (`HardwareHealth.problem`); an alert is
    raised for each new problem (an `error` when the actuators do not answer) and an `info` when it
    is gone, once per cause (`swarm.core.boat.problem_cause`), not at every change of an age in it."""

    def __init__(self) -> None:
        self.problem = ""  # the last problem told of, as it was worded then
        self.cause = ""

    def update(self, health: HardwareHealth) -> tuple[str, str] | None:
        """(level, text) of an alert to raise on this tick, or None."""
        cause = problem_cause(health.problem)
        said = None
        if cause != self.cause:
            if health.problem:
                said = ("error" if not health.actuators_ok else "warning"), health.problem
            else:
                said = "info", f"hardware problem cleared: {self.problem}"
            self.cause = cause
        self.problem = health.problem
        return said
