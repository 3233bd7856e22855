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
from vessel.control.handover import HandOver, Slot, course_reference, lean
from vessel.control.handover import geometry_ok as geometry_ok_of
from vessel.control.modes import Command, Mode, ModeConfig, ModeInputs, ModeState, next_state
from vessel.control.observer import DisturbanceObserver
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


# Of the leaders on a tick: which are fresh, those known (a stale one at its last fresh state), the
# fresh ones, and whether every leader is known.
LeadersNow = tuple[tuple[bool, ...], tuple[PointKinematics | None, ...], tuple[PointKinematics, ...], bool]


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
        self.handover = HandOver()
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
        self.handover.reset()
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
        fresh, known, usable, complete = self._leaders_now(leaders)
        target = desired_point(self.context.spec, known) if complete else None  # type: ignore[arg-type]
        # Where l-l has no point the boat rejoins towards the one the slot would be born at.
        aim = nearest_slot(self.context.spec, known) if complete and target is None else target  # type: ignore[arg-type]
        point = control_point(own, self.context.d_m)
        context, checks = self.context, self.handover
        reference = lean(context, self._config.formation_enabled, course_reference(aim, usable), aim, point)
        converged = checks.in_tune(context, t, own, reference)
        before = self.state.mode
        # A transition flies one distance and a bearing to a planned point: the l-l relation's side
        # and singular line are not its concern until formation takes over at the slot.
        relation_checks = not (before is Mode.TRANSITION or (self._reenter and before is Mode.FORMATION))
        geometry_ok = geometry_ok_of(context, point, usable, relation_checks) if False not in fresh else True
        rejoin, rejoined = checks.slot_checks(context, before, self._applied.n_rps, t, point,
                                              known if complete else (), target, relation_checks)  # type: ignore[arg-type]
        switched = checks.switched(context, point, target) if self._reenter else ""
        breach, traffic = self._look_out(own, target, traffic) if navigation_ok else ("", traffic)
        inputs_now = ModeInputs(t=t, navigation_ok=navigation_ok, leaders_fresh=fresh, geometry_ok=geometry_ok,
                                converged=converged, manual_switch=manual_switch, command=command,
                                actuators_ok=actuators_ok, rejoin=rejoin, rejoined=rejoined, switched=switched,
                                transition_done=self._finished,
                                give_way=give_way_reason(traffic, self._hazards_near), breach=breach,
                                far_behind=checks.far_behind(context, point, target, before))
        self.state = next_state(self.state, inputs_now, self._config)
        mode = self.state.mode
        inputs = ControlInputs(t=t, dt=dt, own=own, own_accel=own_accel,
                               leaders=known if complete else usable,  # type: ignore[arg-type]
                               fresh=fresh if complete else _all_fresh(len(usable)), disturbance=w_hat,
                               reference=reference, target=aim,
                               hulls=(*hulls, *(k.at for k in traffic)) if traffic else hulls,
                               at_slot=before is Mode.TRANSITION and mode is Mode.FORMATION,
                               thrust_allowed=navigation_ok and actuators_ok and not self.state.latched,
                               go_home=self.state.homing,
                               hull_extra_m=(*(0.0 for _ in hulls), *(room_of(k) for k in traffic)) if traffic else ())
        ctl = self.controller(mode)
        if mode != before or self._reenter:
            ctl.enter(inputs)
            self._reenter = False
        out = _limited(ctl.step(inputs), self.context)
        if mode is Mode.FORMATION and target is not None and not checks.flown:
            checks.flown = math.hypot(point[0] - target[0][0], point[1] - target[0][1]) < self.context.monitor.flown_m
        self._applied = out.command
        self._finished = out.finished
        return TickReport(t, mode, self.state.reason, out.command, reference,
                          aim[0] if aim is not None else None, out,
                          self.observer.estimate if self.observer is not None else None)

    def _leaders_now(self, leaders: tuple[PointKinematics | None, ...]) -> LeadersNow:
        """Which leaders are fresh; the leaders known (a stale one at its last fresh state); the
        fresh ones; and whether every leader is known."""
        last = self._last_leaders
        if not _has_none(leaders) and (not last or len(last) == len(leaders)):
            # Every leader fresh (the common tick): known and usable are the leaders themselves.
            self._last_leaders = leaders
            return _all_fresh(len(leaders)), leaders, cast("tuple[PointKinematics, ...]", leaders), True
        known = tuple(q if q is not None else old for q, old in zip(leaders, last or leaders, strict=True))
        self._last_leaders = known
        return (tuple(q is not None for q in leaders), known, tuple(q for q in leaders if q is not None),
                not _has_none(known))

    def _look_out(self, own: HullState, target: Slot | None, traffic: tuple[Keep, ...]) -> tuple[str, tuple[Keep, ...]]:
        """With navigation: a predicted breach of the fence by the CG or the slot ("" if none), and
        `traffic` with the hazards the boat must keep clear of now added."""
        fence, breach = self.context.fence, ""
        if fence is not None:  # the CG now and where it goes, and the slot (`vessel.model.fence`)
            margin = fence.margin_m + (FENCE_RELEASE_M if self._fenced else 0.0)
            breach = predicted_breach(fence, own.x, own.y, *control_point_velocity(own, 0.0), margin_m=margin)
            if not breach and target is not None:
                breach = slot_breach(fence, *target[0], margin_m=margin)
            self._fenced = bool(breach)
        if self.context.hazards and self.context.min_separation_m is not None:
            near = keep_clear(self.context.hazards, own.x, own.y, *control_point_velocity(own, 0.0),
                              self.context.min_separation_m, self._hazards_near)
            self._hazards_near = frozenset(k.name for k in near)
            traffic = (*traffic, *near) if near else traffic
        return breach, traffic


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (TickReport,):
    quick_init(_value_type)
