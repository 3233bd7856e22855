"""One vessel's control stack: the mode machine choosing among course keeping, sliding-mode
formation control (l-l or l-psi), the degraded l-psi fallback and the safe stops, with the runtime
checks the paper asks for. Pure: state in, command and telemetry out; the node or the simulation
does the I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from vessel.control.modes import Command, Mode, ModeConfig, ModeInputs, ModeState, next_state
from vessel.control.observer import DisturbanceObserver
from vessel.control.pid import CourseKeeping, CourseReference, PidGains
from vessel.control.smc import Scheme, SlidingModeController, SlidingModeOutput, SlidingModeSettings
from vessel.model.dynamics import NO_FORCE, BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand

NEUTRAL = ActuatorCommand(0.0, 0.0)


@dataclass(frozen=True, slots=True)
class FollowSpec:
    """The follow relation as the controller needs it: scheme, targets (l13, l23) [m] or
    (l [m], psi [rad]), and for l-l the side of the line from the first leader to the second."""

    scheme: Scheme
    targets: tuple[float, float]
    side: Literal["left", "right"] = "right"


@dataclass(frozen=True, slots=True)
class MonitorSettings:
    """Runtime checks: how long the sliding condition may fail before it counts, the det(b_hat)
    margin (|sin| of the angle between the leaders seen from p), and what "in tune" means for the
    hand-over from course keeping."""

    violation_hold_s: float = 1.0
    det_margin: float = 0.2588190451025208  # sin 15 deg
    tune_speed_mps: float = 0.05
    tune_heading_rad: float = 0.08726646259971647  # 5 deg
    tune_hold_s: float = 3.0


@dataclass(frozen=True, slots=True)
class Telemetry:
    """What one tick did, for monitoring, logs and metrics."""

    t: float
    mode: Mode
    reason: str
    command: ActuatorCommand
    reference: CourseReference | None
    desired_point: tuple[float, float] | None
    smc: SlidingModeOutput | None
    sliding_violation: bool
    det_margin_low: bool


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


@dataclass
class VesselController:
    """Modes, controllers and monitors of one follower."""

    params: VesselParams
    spec: FollowSpec
    smc_settings: SlidingModeSettings = field(default_factory=SlidingModeSettings)
    mode_config: ModeConfig = field(default_factory=ModeConfig)
    monitor: MonitorSettings = field(default_factory=MonitorSettings)
    pid_gains: PidGains = field(default_factory=PidGains)
    observer_time_constant_s: float | None = 2.0  # None: w_hat = 0, as the paper
    state: ModeState = field(default_factory=ModeState)

    def __post_init__(self) -> None:
        self.pid = CourseKeeping(self.params, self.pid_gains)
        self.observer = (DisturbanceObserver(self.params, self.observer_time_constant_s)
                         if self.observer_time_constant_s else None)
        self._applied = NEUTRAL
        self.smc = SlidingModeController(self.params, self.smc_settings, self.spec.scheme,
                                         self.spec.targets)
        self.fallback: SlidingModeController | None = None
        self._last_leaders: tuple[PointKinematics | None, ...] = ()
        self._tuned_since: float | None = None
        self._violating_since: list[float | None] = [None, None]
        self._last_s: tuple[float, float] | None = None
        self._last_t: float | None = None

    def tick(self, t: float, dt: float, own: HullState, own_accel: BodyAcceleration,
             leaders: tuple[PointKinematics | None, ...], command: Command | None = None,
             navigation_ok: bool = True, manual_switch: bool = False, actuators_ok: bool = True) -> Telemetry:
        """One control period with the measured state and body accelerations; leaders given as
        None are stale or gone."""
        w_hat = (self.observer.update(dt, own, own_accel, self._applied) if self.observer is not None
                 else NO_FORCE)
        fresh = tuple(q is not None for q in leaders)
        known = tuple(q if q is not None else old for q, old in
                      zip(leaders, self._last_leaders or leaders, strict=True))
        self._last_leaders = known
        usable = tuple(q for q in leaders if q is not None)
        target = desired_point(self.spec, known) if all(q is not None for q in known) else None  # type: ignore[arg-type]
        reference = self._reference(target, usable)
        converged = self._in_tune(t, own, reference)
        geometry_ok = self._geometry_ok(own, usable) if all(fresh) else True
        before = self.state.mode
        self.state = next_state(self.state, ModeInputs(t, navigation_ok, fresh, geometry_ok,
                                                       converged, manual_switch, command, actuators_ok),
                                self.mode_config)
        mode = self.state.mode
        entered = mode != before
        smc_out: SlidingModeOutput | None = None
        out = NEUTRAL
        if mode is Mode.INIT:
            if entered:
                self.pid.reset()
            if reference is not None:
                out = self.pid.step(dt, own, own_accel.u_dot, reference)
        elif mode is Mode.FORMATION:
            if entered:
                self.smc.enter(t, own, known)  # type: ignore[arg-type]
                self._reset_monitor()
            smc_out = self.smc.step(t, own, known, w_hat)  # type: ignore[arg-type]
            out = smc_out.command
        elif mode is Mode.DEGRADED:
            if entered or self.fallback is None:
                self.fallback = self._fallback_controller(known, fresh)  # type: ignore[arg-type]
                self.fallback.enter(t, own, usable)
                self._reset_monitor()
            smc_out = self.fallback.step(t, own, usable, w_hat)
            out = smc_out.command
        self._applied = out
        violation = self._sliding_violation(t, smc_out)
        low_det = smc_out is not None and smc_out.det_margin < self.monitor.det_margin
        return Telemetry(t, mode, self.state.reason, out, reference,
                         target[0] if target is not None else None, smc_out, violation, low_det)

    # --- helpers ------------------------------------------------------------------------------

    def _reference(self, target: tuple[tuple[float, float], tuple[float, float]] | None,
                   usable: tuple[PointKinematics, ...]) -> CourseReference | None:
        if not usable:
            return None
        lead = usable[0]
        if target is None:
            vx, vy = lead.x_dot, lead.y_dot
        else:
            vx, vy = target[1]
        speed = math.hypot(vx, vy)
        heading = math.atan2(vy, vx) if speed > 1e-6 else lead.theta
        return CourseReference(speed, 0.0, heading, lead.theta_dot)

    def _in_tune(self, t: float, own: HullState, ref: CourseReference | None) -> bool:
        m = self.monitor
        ok = (ref is not None and abs(own.u - ref.u) < m.tune_speed_mps
              and abs(math.remainder(own.theta - ref.theta, math.tau)) < m.tune_heading_rad)
        if not ok:
            self._tuned_since = None
            return False
        if self._tuned_since is None:
            self._tuned_since = t
        return t - self._tuned_since >= m.tune_hold_s

    def _geometry_ok(self, own: HullState, leaders: tuple[PointKinematics, ...]) -> bool:
        d = self.smc_settings.d_m
        px = own.x + d * math.cos(own.theta)
        py = own.y + d * math.sin(own.theta)
        if any(math.hypot(px - q.x, py - q.y) < 1e-3 for q in leaders):
            return False
        if self.spec.scheme == "l-l" and len(leaders) == 2:
            a1 = math.atan2(py - leaders[0].y, px - leaders[0].x)
            a2 = math.atan2(py - leaders[1].y, px - leaders[1].x)
            return abs(math.sin(a2 - a1)) >= 0.5 * self.monitor.det_margin
        return True

    def _fallback_controller(self, known: tuple[PointKinematics, ...],
                             fresh: tuple[bool, ...]) -> SlidingModeController:
        """l-psi on the remaining leader, aimed where the l-l relation put the control point."""
        keep = 0 if fresh[0] else 1
        remaining = known[keep]
        point = desired_point(self.spec, known)
        if point is None:
            dist, psi = self.spec.targets[keep], math.pi
        else:
            (px, py), _ = point
            dist = math.hypot(px - remaining.x, py - remaining.y)
            psi = math.remainder(math.atan2(py - remaining.y, px - remaining.x) - remaining.theta,
                                 math.tau)
        return SlidingModeController(self.params, self.smc_settings, "l-psi", (dist, psi))

    def _reset_monitor(self) -> None:
        self._violating_since = [None, None]
        self._last_s = None
        self._last_t = None

    def _sliding_violation(self, t: float, out: SlidingModeOutput | None) -> bool:
        """Eq 42 watched at run time: s s' <= -eta |s| outside the boundary layer, with s' from
        consecutive ticks (phi as widened for the sampling rate); a violation counts once it has
        lasted `violation_hold_s`."""
        if out is None:
            self._reset_monitor()
            return False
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
                flagged = flagged or t - since >= self.monitor.violation_hold_s
        self._last_s = out.s
        self._last_t = t
        return flagged
