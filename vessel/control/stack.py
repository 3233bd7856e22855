"""One vessel's control stack: the mode machine, and a dispatcher over the controller table.

Each tick the stack filters its own measured rates (`vessel.control.smoothing`), estimates the
disturbance (observer), works out the desired point of the
relation and course keeping's reference, checks the geometry the sliding-mode law needs, moves the
mode machine, and runs the controller the table gives for the mode and scheme (`enter` on a change
of mode, `step` every tick). It applies the actuator limits once, here, whatever the controller.
Pure: state in, command and report out; the node or the simulation does the I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cache
from typing import cast

from vessel.control.base import ControlContext, ControlInputs, Controller, ControlOutput, OutputTracking
from vessel.control.giveway import Keep, give_way_reason, keep_clear, room_of
from vessel.control.modes import Command, Mode, ModeConfig, ModeInputs, ModeState, next_state
from vessel.control.observer import DisturbanceObserver
from vessel.control.paths import transition_time
from vessel.control.pid import CourseReference
from vessel.control.smoothing import TIME_CONSTANT_S, RateSmoother
from vessel.control.table import PAPER, ControlTable
from vessel.model.dynamics import NO_FORCE, BodyAcceleration, BodyForces, HullState
from vessel.model.fence import RELEASE_M as FENCE_RELEASE_M
from vessel.model.fence import predicted_breach, slot_breach
from vessel.model.geometry import PointKinematics, control_point, control_point_velocity
from vessel.model.propulsion import ActuatorCommand, limit_inputs
from vessel.model.relation import FollowSpec, desired_point, nearest_slot
from vessel.values import quick_init


@dataclass(frozen=True, slots=True)
class TickReport:
    """What one tick of the stack did, for monitoring, logs and metrics.

    desired_point: where the relation puts the control point now [m, NED], None without leaders.
    output: the controller's answer, limits applied. disturbance: the observer's w_hat (None when
    the stack runs without one).
    """

    t: float
    mode: Mode
    reason: str
    command: ActuatorCommand
    reference: CourseReference | None
    desired_point: tuple[float, float] | None
    output: ControlOutput
    disturbance: BodyForces | None = None

    @property
    def tracking(self) -> OutputTracking | None:
        return self.output.tracking

    @property
    def sliding_violation(self) -> bool:
        return self.output.sliding_violation

    @property
    def det_margin_low(self) -> bool:
        return self.output.det_margin_low


def _along_across(point: tuple[float, float], target: tuple[tuple[float, float], tuple[float, float]] | None
                  ) -> tuple[float, float] | None:
    """Where `point` is from the slot, ahead along the slot's course and to starboard of it [m];
    None without a slot or with a slot at rest."""
    if target is None:
        return None
    (sx, sy), (vx, vy) = target
    speed = math.hypot(vx, vy)
    if speed < 1e-6:
        return None
    dx, dy = point[0] - sx, point[1] - sy
    return (dx * vx + dy * vy) / speed, (-dx * vy + dy * vx) / speed


def _limited(out: ControlOutput, context: ControlContext) -> ControlOutput:
    """The output with (n, alpha) inside the actuator limits, the saturation flags kept."""
    cmd = out.command
    params = context.params
    limit = params.rudder_limit_rad
    if 0.0 <= cmd.n_rps <= params.max_rps and -limit <= cmd.alpha_rad <= limit:
        return out  # inside the limits already: `limit_inputs` would give it back as it is
    lim = limit_inputs(cmd.n_rps, cmd.alpha_rad, params)
    if lim.n_rps == cmd.n_rps and lim.alpha_rad == cmd.alpha_rad:
        return out
    merged = ActuatorCommand(lim.n_rps, lim.alpha_rad, cmd.speed_saturated or lim.speed_saturated,
                             cmd.angle_saturated or lim.angle_saturated)
    return replace(out, command=merged)


def _has_none(items: tuple[PointKinematics | None, ...]) -> bool:
    """Whether any item is None (by identity: `None in items` would call each item's `__eq__`; a
    loop, not `any` over a generator, since this runs on every tick)."""
    for q in items:  # noqa: SIM110
        if q is None:
            return True
    return False


@cache
def _all_fresh(count: int) -> tuple[bool, ...]:
    return (True,) * count


@dataclass
class ControlStack:
    """Modes, controllers and the hand-over checks of one follower."""

    context: ControlContext
    table: ControlTable = PAPER
    mode_config: ModeConfig = field(default_factory=ModeConfig)
    observer_time_constant_s: float | None = 2.0  # None: w_hat = 0, as the paper
    smoothing_time_constant_s: float | None = TIME_CONSTANT_S  # None: the measured rates as they are
    state: ModeState = field(default_factory=ModeState)

    def __post_init__(self) -> None:
        self._configure()
        self.observer = (DisturbanceObserver(self.context.params, self.observer_time_constant_s)
                         if self.observer_time_constant_s else None)
        self.smoother = (RateSmoother(self.smoothing_time_constant_s) if self.smoothing_time_constant_s
                         else None)
        self._applied = ActuatorCommand(0.0, 0.0)
        self._fenced = False  # stopped by the fence: released only RELEASE_M clear of its margin
        self._hazards_near: frozenset[str] = frozenset()  # the hazards it kept clear of on the last tick
        self._flown = False  # it has held a slot in formation (from then on, far behind one it rejoins)
        self._reset_relation()

    def _configure(self) -> None:
        scheme = self.context.spec.scheme
        self._config = replace(
            self.mode_config,
            formation_enabled=self.mode_config.formation_enabled and self.table.has(Mode.FORMATION, scheme),
            degraded_allowed=self.mode_config.degraded_allowed and self.table.has(Mode.DEGRADED, scheme),
            rejoin_allowed=self.mode_config.rejoin_allowed and self.table.has(Mode.REJOIN, scheme),
            transition_enabled=self.mode_config.transition_enabled and self.table.has(Mode.TRANSITION, scheme))

    def _reset_relation(self) -> None:
        self._controllers: dict[Mode, Controller] = {}
        self._last_leaders: tuple[PointKinematics | None, ...] = ()
        self._tuned_since: float | None = None
        self._no_thrust_since: float | None = None
        self._off_side = False
        self._reenter = False
        self._finished = False  # the last output of the mode's controller said its manoeuvre is over

    def switch(self, spec: FollowSpec, duration_s: float | None = None) -> None:
        """Follow `spec` from the next tick on (a new version of the formation, or a repair): the
        relation's controllers are built anew and the mode's controller is entered again on the next
        tick; a follower in formation flies the transition to its new slot (`vessel.control.transition`),
        over `duration_s` where the whole fleet was given one (else as `vessel.control.paths` says),
        so that no output steps. The mode machine, the observer and the last command carry on."""
        self.context = replace(self.context, spec=spec,
                               transition=replace(self.context.transition, duration_s=duration_s))
        self._configure()
        self._reset_relation()
        self._reenter = True

    def controller(self, mode: Mode) -> Controller:
        """The controller of `mode`, built from the table on first use and kept."""
        ctl = self._controllers.get(mode)
        if ctl is None:
            ctl = self._controllers[mode] = self.table.factory(mode, self.context.spec.scheme)(self.context)
        return ctl

    def tick(self, t: float, dt: float, own: HullState, own_accel: BodyAcceleration,
             leaders: tuple[PointKinematics | None, ...], command: Command | None = None,
             navigation_ok: bool = True, manual_switch: bool = False, actuators_ok: bool = True,
             hulls: tuple[PointKinematics, ...] = (),
             traffic: tuple[Keep, ...] = (), filter_rates: bool = True) -> TickReport:
        """One control period with the measured state and body accelerations; leaders given as
        None are stale or gone; `hulls`, the measured kinematics of the fresh leaders that are boats;
        `traffic`, the boats the supervisor says to keep clear of (`swarm.core.traffic`);
        `filter_rates`, whether the accelerations are measured on their own, so that the rates may be
        filtered with them (differenced from the velocities they add lag and no information)."""
        if self.smoother is not None:
            if filter_rates:
                own = self.smoother.update(dt, own, own_accel)
            else:
                self.smoother.reset()
        w_hat = (self.observer.update(dt, own, own_accel, self._applied) if self.observer is not None
                 else NO_FORCE)
        last = self._last_leaders
        if not _has_none(leaders) and (not last or len(last) == len(leaders)):
            # Every leader fresh (the common tick): known and usable are the leaders themselves.
            fresh = _all_fresh(len(leaders))
            known = leaders
            usable = cast("tuple[PointKinematics, ...]", leaders)
            complete = True
        else:
            fresh = tuple(q is not None for q in leaders)
            known = tuple(q if q is not None else old for q, old in zip(leaders, last or leaders, strict=True))
            usable = tuple(q for q in leaders if q is not None)
            complete = not _has_none(known)
        self._last_leaders = known
        target = desired_point(self.context.spec, known) if complete else None  # type: ignore[arg-type]
        # Where l-l has no point the boat rejoins towards the one the slot would be born at.
        aim = nearest_slot(self.context.spec, known) if complete and target is None else target  # type: ignore[arg-type]
        point = control_point(own, self.context.d_m)
        reference = self._lean(self._reference(aim, usable), aim, point)
        converged = self._in_tune(t, own, reference)
        before = self.state.mode
        # A transition flies one distance and a bearing to a planned point: the l-l relation's side
        # and singular line are not its concern until formation takes over at the slot.
        relation_checks = not (before is Mode.TRANSITION or (self._reenter and before is Mode.FORMATION))
        geometry_ok = self._geometry_ok(point, usable, relation_checks) if False not in fresh else True
        rejoin, rejoined = self._slot_checks(t, point, known if complete else (), target,  # type: ignore[arg-type]
                                             relation_checks)
        switched = self._switched(point, target) if self._reenter else ""
        fence = self.context.fence
        breach = ""
        if fence is not None and navigation_ok:  # the CG now and where it goes, and the slot (`vessel.model.fence`)
            margin = fence.margin_m + (FENCE_RELEASE_M if self._fenced else 0.0)
            breach = predicted_breach(fence, own.x, own.y, *control_point_velocity(own, 0.0), margin_m=margin)
            if not breach and target is not None:
                breach = slot_breach(fence, *target[0], margin_m=margin)
            self._fenced = bool(breach)
        if self.context.hazards and navigation_ok and self.context.min_separation_m is not None:
            near = keep_clear(self.context.hazards, own.x, own.y, *control_point_velocity(own, 0.0),
                              self.context.min_separation_m, self._hazards_near)
            self._hazards_near = frozenset(k.name for k in near)
            traffic = (*traffic, *near) if near else traffic
        inputs_now = ModeInputs(t=t, navigation_ok=navigation_ok, leaders_fresh=fresh, geometry_ok=geometry_ok,
                                converged=converged, manual_switch=manual_switch, command=command,
                                actuators_ok=actuators_ok, rejoin=rejoin, rejoined=rejoined, switched=switched,
                                transition_done=self._finished,
                                give_way=give_way_reason(traffic, self._hazards_near), breach=breach,
                                far_behind=self._far_behind(point, target, before))
        self.state = next_state(self.state, inputs_now, self._config)
        mode = self.state.mode
        inputs = ControlInputs(t=t, dt=dt, own=own, own_accel=own_accel,
                               leaders=known if complete else usable,  # type: ignore[arg-type]
                               fresh=fresh if complete else _all_fresh(len(usable)), disturbance=w_hat,
                               reference=reference, target=aim,
                               hulls=(*hulls, *(k.at for k in traffic)) if traffic else hulls,
                               at_slot=before is Mode.TRANSITION and mode is Mode.FORMATION,
                               thrust_allowed=navigation_ok and actuators_ok and not self.state.latched,
                               hull_extra_m=(*(0.0 for _ in hulls), *(room_of(k) for k in traffic)) if traffic else ())
        ctl = self.controller(mode)
        if mode != before or self._reenter:
            ctl.enter(inputs)
            self._reenter = False
        out = _limited(ctl.step(inputs), self.context)
        if mode is Mode.FORMATION and target is not None and not self._flown:
            self._flown = math.hypot(point[0] - target[0][0], point[1] - target[0][1]) < self.context.monitor.flown_m
        self._applied = out.command
        self._finished = out.finished
        return TickReport(t, mode, self.state.reason, out.command, reference,
                          aim[0] if aim is not None else None, out,
                          self.observer.estimate if self.observer is not None else None)

    # --- the hand-over checks -------------------------------------------------------------------

    def _switched(self, point: tuple[float, float],
                  target: tuple[tuple[float, float], tuple[float, float]] | None) -> str:
        """Why the relation changed, as the transition's reason: how far the new slot is and how
        long the way there takes."""
        if target is None:
            return "a new relation, with no slot where its leaders are now"
        distance, duration = transition_time(point, target, self.context.transition)
        return f"a new relation: {distance:.2f} m to its slot, over {duration:.0f} s"

    def _slot_checks(self, t: float, point: tuple[float, float], leaders: tuple[PointKinematics, ...],
                     target: tuple[tuple[float, float], tuple[float, float]] | None,
                     side: bool = True) -> tuple[str, bool]:
        """Why formation cannot hold the slot now ("" when it can), and whether a rejoin is over.

        l-l: the control point's distance from the line of its leaders, on the file's side, against
        the slot's; under `side_fraction` of it the mirror point is near, and formation gives way to
        rejoin until it is out past `side_back_fraction` again. Any scheme: the propeller stopped in
        formation for `no_thrust_s` (the law asks for a force astern: the slot is behind). A rejoin
        is over when p (`point`) is behind the slot by `rejoin_box_m[1]`-`[0]` m and within `[2]` m abeam."""
        m = self.context.monitor
        spec = self.context.spec
        px, py = point
        reason = ""
        if side and spec.scheme == "l-l" and len(leaders) == 2 and target is not None:
            q1, q2 = leaders
            ex, ey = q2.x - q1.x, q2.y - q1.y
            base = math.hypot(ex, ey)
            if base > 1e-9:
                sign = 1.0 if spec.side == "right" else -1.0
                h = sign * (ex * (py - q1.y) - ey * (px - q1.x)) / base
                (sx, sy), _ = target
                h_slot = sign * (ex * (sy - q1.y) - ey * (sx - q1.x)) / base
                limit = m.side_back_fraction if self._off_side else m.side_fraction
                self._off_side = h < limit * h_slot
                if self._off_side and h < 0.0:  # across the line: say so, "near" would mislead
                    reason = (f"{-h:.2f} m across the line of its leaders, on the mirror side "
                              f"(its slot is {h_slot:.2f} m on the other side)")
                elif self._off_side:
                    reason = (f"{h:.2f} m from the line of its leaders on its side (the slot {h_slot:.2f} m): "
                              "the mirror point is near")
        if self.state.mode in (Mode.FORMATION, Mode.TRANSITION) and self._applied.n_rps < 1.0:
            if self._no_thrust_since is None:
                self._no_thrust_since = t
            if not reason and t - self._no_thrust_since >= m.no_thrust_s:
                reason = f"no thrust for {t - self._no_thrust_since:.1f} s: the slot is behind"
        else:
            self._no_thrust_since = None
        if target is None:
            if side and not reason and spec.scheme == "l-l" and len(leaders) == 2:  # (a transition flies to its point)
                base = math.hypot(leaders[1].x - leaders[0].x, leaders[1].y - leaders[0].y)
                l13, l23 = spec.targets
                reason = (f"no slot: its leaders are {base:.2f} m apart, and l13 = {l13:.2f} m and "
                          f"l23 = {l23:.2f} m meet only between {abs(l13 - l23):.2f} and {l13 + l23:.2f} m")
            return reason, False
        offset = _along_across(point, target)
        if offset is None:
            return reason, False
        far, near, abeam = m.rejoin_box_m
        return reason, -far <= offset[0] <= -near and abs(offset[1]) <= abeam

    def _far_behind(self, point: tuple[float, float], target: tuple[tuple[float, float], tuple[float, float]] | None,
                    mode: Mode) -> str:
        """Why a boat that has held a slot rejoins rather than closes through the planner: more than
        `far_behind_m` behind it along the slot's course, or in course keeping (which cannot get in
        tune there) more than `init_off_m` off it ("" if neither)."""
        m, offset = self.context.monitor, _along_across(point, target) if self._flown else None
        if offset is not None and mode is Mode.INIT and math.hypot(*offset) > m.init_off_m:
            return f"{math.hypot(*offset):.1f} m off its slot in course keeping: rejoin steers to it"
        if offset is None or mode not in (Mode.INIT, Mode.FORMATION) or offset[0] >= -m.far_behind_m:
            return ""
        return f"{-offset[0]:.1f} m behind its slot: rejoin catches up at up to its top speed"

    def _reference(self, target: tuple[tuple[float, float], tuple[float, float]] | None,
                   usable: tuple[PointKinematics, ...]) -> CourseReference | None:
        """Course keeping's reference: the desired point's speed and course (the leader's own
        velocity where the relation has no point), and the leader's yaw rate."""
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

    def _lean(self, ref: CourseReference | None, target: tuple[tuple[float, float], tuple[float, float]] | None,
              point: tuple[float, float]) -> CourseReference | None:
        """What course keeping steers: its reference, leaning back to the slot's lane by `lane_gain`
        per metre the control point is abeam of the slot beyond `lane_m` (up to `lane_max_rad`): a
        side force, a plant unlike the model and the hulls it keeps clear of set it aside, and a boat
        kept out of tune by its neighbours would drift into the next lane. In tune only once back in
        its lane; along it the planner closes after the hand-over. Not with formation off."""
        offset = _along_across(point, target)
        m = self.context.monitor
        if ref is None or offset is None or not self._config.formation_enabled or abs(offset[1]) <= m.lane_m:
            return ref
        lean = min(m.lane_max_rad, m.lane_gain_rad_per_m * (abs(offset[1]) - m.lane_m))
        return replace(ref, theta=ref.theta - math.copysign(lean, offset[1]))

    def _in_tune(self, t: float, own: HullState, ref: CourseReference | None) -> bool:
        m = self.context.monitor
        ok = (ref is not None and abs(own.u - ref.u) < m.tune_speed_mps
              and abs(math.remainder(own.theta - ref.theta, math.tau)) < m.tune_heading_rad)
        if not ok:
            self._tuned_since = None
            return False
        if self._tuned_since is None:
            self._tuned_since = t
        return t - self._tuned_since >= m.tune_hold_s

    def _geometry_ok(self, point: tuple[float, float], leaders: tuple[PointKinematics, ...],
                     relation: bool = True) -> bool:
        """The control point (`point`) is off every leader, and for l-l (`relation`: its model is the
        one flown) the leaders are not nearly collinear with it (det(b_hat) away from 0, half the
        monitor's margin)."""
        px, py = point
        for q in leaders:
            if math.hypot(px - q.x, py - q.y) < 1e-3:
                return False
        if relation and self.context.spec.scheme == "l-l" and len(leaders) == 2:
            a1 = math.atan2(py - leaders[0].y, px - leaders[0].x)
            a2 = math.atan2(py - leaders[1].y, px - leaders[1].x)
            return abs(math.sin(a2 - a1)) >= 0.5 * self.context.monitor.det_margin
        return True


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (TickReport,):
    quick_init(_value_type)
