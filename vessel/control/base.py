"""The seam between the control stack and its controllers.

A controller is a small object behind the `Controller` protocol: `enter` is called once when its
mode is entered (a sliding-mode law re-seeds its planner there), `step` once per control period
afterwards. Both take the same `ControlInputs`; `step` returns a `ControlOutput`, the actuator
request and the controller's own telemetry. The stack (`vessel.control.stack`) picks the controller
for a mode and a scheme from a `ControlTable` (`vessel.control.table`) and never looks inside one.

A factory builds a controller from a `ControlContext`: the boat, the follow relation and the
settings that every controller may draw on.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from vessel.control.paths import TransitionSettings
from vessel.control.pid import CourseReference, PidGains
from vessel.control.smc import SlidingModeSettings
from vessel.model.dynamics import NO_FORCE, BodyAcceleration, BodyForces, HullState
from vessel.model.fence import Fence
from vessel.model.geometry import DEFAULT_CONTROL_POINT_M, PointKinematics
from vessel.model.hazards import Hazard
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand
from vessel.model.relation import FollowSpec
from vessel.values import quick_init

NEUTRAL = ActuatorCommand(0.0, 0.0)
NAN2 = (math.nan, math.nan)


@dataclass(frozen=True, slots=True)
class MonitorSettings:
    """Runtime checks: how long the sliding condition may fail before it counts, the det(b_hat)
    margin (|sin| of the angle between the leaders seen from p), and what "in tune" means for the
    hand-over from course keeping (speed and heading errors within their bounds for `tune_hold_s`),
    and when formation gives way to rejoin (`vessel.control.stack`)."""

    violation_hold_s: float = 1.0
    det_margin: float = 0.2588190451025208  # sin 15 deg
    tune_speed_mps: float = 0.05
    tune_heading_rad: float = 0.08726646259971647  # 5 deg
    tune_hold_s: float = 3.0
    side_fraction: float = 0.3  # l-l: rejoin when p is nearer the leaders' line than this share of the slot's
    side_back_fraction: float = 0.7  # ... and back in formation once it is this far out again
    no_thrust_s: float = 1.5  # formation with the propeller stopped this long: rejoin (the slot is behind)
    rejoin_box_m: tuple[float, float, float] = (1.5, 0.2, 0.8)  # rejoined: behind the slot by 0.2-1.5 m, 0.8 m abeam
    far_behind_m: float = 6.0  # a boat that has held its slot and is this far behind it rejoins (not at 0.2 m/s)
    flown_m: float = 0.5  # ... a boat has held its slot once its control point was this near it in formation
    lane_m: float = 1.0  # course keeping (init) leans back to its slot's lane once this far abeam of it
    lane_gain_rad_per_m: float = 0.3  # ... by this much course per metre beyond
    lane_max_rad: float = 0.35  # ... up to 20 deg
    init_off_m: float = 3.0  # a boat that has held its slot, back in course keeping this far off it, rejoins


FAILSAFE_ACTIONS = ("hold", "return", "drift")  # vessel.control.failsafe says what each does
DEFAULT_FAILSAFE = "hold"


@dataclass(frozen=True, slots=True)
class FailsafeSettings:
    """The failsafe action (one of FAILSAFE_ACTIONS), the home point [m, NED] of "return" and the
    highest speed on the way there [m/s], and the station keeping at the end: its dead band [m],
    speed per metre of distance [1/s] and highest speed [m/s] (`vessel.control.station`)."""

    action: str = DEFAULT_FAILSAFE
    home: tuple[float, float] | None = None
    return_speed_mps: float = 0.5
    dead_band_m: float = 1.0
    speed_per_m: float = 0.1
    hold_speed_mps: float = 0.5

    def __post_init__(self) -> None:
        if self.action not in FAILSAFE_ACTIONS:
            raise ValueError(f"failsafe action {self.action!r} is not one of {', '.join(FAILSAFE_ACTIONS)}")
        if self.action == "return" and self.home is None:
            raise ValueError("the failsafe action 'return' needs a home point")


@dataclass(frozen=True, slots=True)
class ControlContext:
    """What a controller factory may draw on: the nominal boat, the relation, the control point
    distance d [m] (its one home is the vessel's settings), the controllers' settings and the
    formation's minimum separation (its home is the formation's checks); `transition`, the path to a
    new slot when the relation changes (`vessel.control.paths`); `failsafe`, what the boat does in
    failsafe (`vessel.control.failsafe`); `fence`, the geofence its predicted CG must keep the
    margin of (`vessel.model.fence`), or None; `hazards`, what it keeps the separation from
    (`vessel.model.hazards`)."""

    params: VesselParams
    spec: FollowSpec
    d_m: float = DEFAULT_CONTROL_POINT_M
    sliding_mode: SlidingModeSettings = field(default_factory=SlidingModeSettings)
    pid_gains: PidGains = field(default_factory=PidGains)
    monitor: MonitorSettings = field(default_factory=MonitorSettings)
    min_separation_m: float | None = None  # the formation's least CG distance [m]; None: none kept
    transition: TransitionSettings = field(default_factory=TransitionSettings)
    failsafe: FailsafeSettings = field(default_factory=FailsafeSettings)
    fence: Fence | None = None
    hazards: tuple[Hazard, ...] = ()


@dataclass(frozen=True, slots=True)
class ControlInputs:
    """One control period as a controller sees it.

    own, own_accel: the measured state and body accelerations. leaders: the last known kinematics
    of each leader of the relation, in its order; fresh: which of them are fresh this tick.
    disturbance: w_hat as a body force [N, N, N m]. reference: the speed and heading of the
    desired point (course keeping's reference), None without leaders. target: the desired point and
    its velocity [m, m/s] (where the relation puts the control point now), None where there is none.
    hulls: the measured CG kinematics of the fresh leaders that are boats and of the boats the
    supervisor says to give way to (giving way keeps clear of them); hull_extra_m: how much more than
    the separation to keep from each of them, in their order (a lost boat's growing doubt; none: 0).
    at_slot: the mode is entered at the slot, from a manoeuvre that brought the boat there (the
    transition): formation holds the targets from the first tick, with no plan to fly.
    thrust_allowed: navigation valid, the servo card answering and no abort in force (a failsafe
    that may not use thrust drifts, `vessel.control.failsafe`). go_home: the operator's return is in
    force (failsafe goes to the file's home whatever its action).
    """

    t: float
    dt: float
    own: HullState
    own_accel: BodyAcceleration
    leaders: tuple[PointKinematics, ...]
    fresh: tuple[bool, ...]
    disturbance: BodyForces = NO_FORCE
    reference: CourseReference | None = None
    target: tuple[tuple[float, float], tuple[float, float]] | None = None
    hulls: tuple[PointKinematics, ...] = ()
    at_slot: bool = False
    thrust_allowed: bool = True
    hull_extra_m: tuple[float, ...] = ()
    go_home: bool = False

    @property
    def usable(self) -> tuple[PointKinematics, ...]:
        """The leaders that are fresh now."""
        return tuple(q for q, ok in zip(self.leaders, self.fresh, strict=True) if ok)


@dataclass(frozen=True, slots=True)
class OutputTracking:
    """A controller that tracks two outputs says how: the outputs y, their planned values y_d,
    the error e = y - y_d, the sliding variable s and the switching gains k (NaN where a controller
    has none)."""

    y: tuple[float, float] = NAN2
    y_d: tuple[float, float] = NAN2
    error: tuple[float, float] = NAN2
    s: tuple[float, float] = NAN2
    k: tuple[float, float] = NAN2


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """A controller's answer for one period: the actuator request and its own telemetry.

    sliding_violation: the sliding condition (eq 42) has failed for longer than allowed.
    det_margin_low: det(b_hat) is close to zero (the leaders nearly collinear with p).
    finished: a manoeuvre with an end (the transition to a new slot) has come to it.
    """

    command: ActuatorCommand
    tracking: OutputTracking | None = None
    sliding_violation: bool = False
    det_margin_low: bool = False
    finished: bool = False


class Controller(Protocol):
    """What the stack asks of a controller."""

    def enter(self, inputs: ControlInputs) -> None:
        """The controller's mode has just been entered with these inputs."""

    def step(self, inputs: ControlInputs) -> ControlOutput:
        """One control period."""


ControllerFactory = Callable[[ControlContext], Controller]


class Neutral:
    """Thrust off, rudder centred: idle and manual (and a failsafe that drifts)."""

    def __init__(self, context: ControlContext) -> None:
        del context

    def enter(self, inputs: ControlInputs) -> None:
        del inputs

    def step(self, inputs: ControlInputs) -> ControlOutput:
        del inputs
        return ControlOutput(NEUTRAL)


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (ControlInputs, OutputTracking, ControlOutput):
    quick_init(_value_type)
