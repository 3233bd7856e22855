"""The messages of the wire (`swarm.wire.codec` encodes, decodes and validates them): frozen dataclasses
in SI units and the global NED frame of DESIGN.md, and `flat`, a message as recordings keep it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from vessel.control.modes import Mode
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics, control_point_velocity
from vessel.values import quick_init


@dataclass(frozen=True, slots=True)
class Advisory:
    """`give_way` keeps clear of `stand_on`, whose CG state at time `t` (the time the state was
    stamped with) was `state`, by `extra_m` more than the minimum separation (a lost hull's doubt;
    0 for a boat that sends its states); the pair's predicted closest approach is `cpa_m` metres,
    `cpa_in_s` seconds after t."""

    give_way: str
    stand_on: str
    t: float
    state: HullState
    cpa_m: float
    cpa_in_s: float
    seq: int = 0  # the stand-on state's sequence number (its tick, in lockstep)
    extra_m: float = 0.0
    conflict: bool = True  # False: only near, for a boat already manoeuvring to steer round
    by: str = "supervisor"  # who advised (not on the wire): the supervisor, or the boat's own "look-out"

    def kinematics(self, now: float) -> PointKinematics:
        """The stand-on boat's CG at `now`, carried on at constant velocity from `t`."""
        s = self.state
        vx, vy = velocity(s)
        age = max(0.0, now - self.t)
        return PointKinematics(s.x + vx * age, s.y + vy * age, vx, vy, 0.0, 0.0, s.theta, s.r)


def velocity(state: HullState) -> tuple[float, float]:
    """The CG's velocity over ground [m/s, NED] from the body rates (its point at distance 0)."""
    return control_point_velocity(state, 0.0)


@quick_init
@dataclass(frozen=True, slots=True)
class VesselState:
    """A vessel's or virtual leader's state: `state` (position [m, NED], heading [rad], body rates
    [m/s, rad/s]) and body accelerations `accel` [m/s^2, rad/s^2]; t is the sender's clock [s];
    `epoch` the sender's session number (`new_epoch`), seq its count of states within that epoch."""

    id: str
    seq: int
    t: float
    state: HullState
    accel: BodyAcceleration
    mode: str = Mode.IDLE.value
    flags: int = 0
    ref: tuple[float, ...] | None = None  # the sender's reference (see the module docstring)
    epoch: int = 0

    def hull(self) -> tuple[HullState, BodyAcceleration]:
        return self.state, self.accel


@quick_init
@dataclass(frozen=True, slots=True)
class Telemetry:
    id: str
    seq: int
    t: float
    mode: str
    reason: str
    n_rps: float
    alpha_rad: float
    outputs: tuple[float, float]
    desired: tuple[float, float]
    s: tuple[float, float]
    k: tuple[float, float]
    error_m: float
    flags: int
    rejected: int
    leader_ages_s: dict[str, float] = field(default_factory=dict)
    w_hat: tuple[float, float, float] = (0.0, 0.0, 0.0)
    shape_error_m: float = math.nan
    cg: tuple[float, float, float, float, float, float] | None = None  # the tick's hull (x, y, theta, u, v, r)


@quick_init
@dataclass(frozen=True, slots=True)
class Alert:
    id: str
    t: float
    level: str
    code: str
    text: str


@quick_init
@dataclass(frozen=True, slots=True)
class FormationMessage:
    """A formation as the supervisor serves and announces it (see swarm.wire.codec's docstring, version 4)."""

    fleet: str
    toml: str
    version: int = 0
    switch_at: float = 0.0
    changes: tuple[tuple[str, str], ...] = ()


@quick_init
@dataclass(frozen=True, slots=True)
class CommandMessage:
    """`target` is one id or "*" (every node); `sender` the id the sender gives itself (see
    `swarm.core.commands`: with no site nothing authenticates it); `subject` what it is about."""

    command: str
    target: str
    t: float
    sender: str = ""
    subject: str = ""  # the id a command is about: the lost boat whose hull `clear` clears


CLEAR = "clear"  # the operator's command that a lost boat's hull is out of the way (not a mode's command)


@quick_init
@dataclass(frozen=True, slots=True)
class Ack:
    id: str
    command: str
    accepted: bool
    mode: str
    text: str


@quick_init
@dataclass(frozen=True, slots=True)
class Nav:
    """The simulated navigation of tick `tick` at time t [s]: state and body accelerations as in
    `VesselState`."""

    id: str
    tick: int
    t: float
    state: HullState
    accel: BodyAcceleration

    def hull(self) -> tuple[HullState, BodyAcceleration]:
        return self.state, self.accel


_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


# Fields that travel but that a recording does not keep with their message (`flat`, the schemas).
NOT_RECORDED: dict[str, frozenset[str]] = {"Act": frozenset({"state_payload", "w_hat"}), "Telemetry": frozenset({"cg"})}


def recorded(kind: type) -> tuple[str, ...]:
    """The names of the fields of message type `kind` that a recording keeps, in their order."""
    names = _FIELD_NAMES.get(kind)
    if names is None:
        left_out = NOT_RECORDED.get(kind.__name__, frozenset())
        names = _FIELD_NAMES[kind] = tuple(f.name for f in fields(kind) if f.name not in left_out)
    return names


def flat(msg: Message) -> dict[str, Any]:
    """A message as one flat mapping of its fields (hull numbers by name), as recordings keep it
    (what `dataclasses.asdict` gives with the state and accelerations spread out, without its deep
    copies: every field is a number, string, tuple of numbers or map of numbers)."""
    out: dict[str, Any] = {}
    parts = []
    for name in recorded(type(msg)):
        value = getattr(msg, name)
        if name in ("state", "accel") and isinstance(value, HullState | BodyAcceleration):
            parts.append(value)  # spread out after the other fields, as asdict's mapping was
        elif isinstance(value, dict):
            out[name] = dict(value)
        else:
            out[name] = value
    for part in parts:
        for inner in recorded(type(part)):
            out[inner] = getattr(part, inner)
    return out


NAN_PAIR = (math.nan, math.nan)


@quick_init
@dataclass(frozen=True, slots=True)
class Act:
    """A vessel's command of tick `tick`, with what the world records of that tick (the fields of
    its telemetry that describe the control step, and the reference of its state)."""

    id: str
    tick: int
    n_rps: float
    alpha_rad: float
    mode: str = Mode.IDLE.value
    flags: int = 0
    outputs: tuple[float, float] = NAN_PAIR
    desired: tuple[float, float] = NAN_PAIR
    s: tuple[float, float] = NAN_PAIR
    k: tuple[float, float] = NAN_PAIR
    error_m: float = math.nan
    ref: tuple[float, ...] | None = None
    # Lockstep: the vessel's own state of the tick, encoded as it put it on its state key, so that the
    # world's truth carries it to the recorder (which then takes no vessel state from the fleet's
    # keys); not part of what a recording keeps of the act (`recorded`).
    state_payload: bytes | None = None
    # Lockstep: the vessel's disturbance estimate of the tick (surge, sway [N]; None without an
    # observer), which the world's traffic rule keeps to predict the hull's drift should the vessel
    # be lost (`swarm.core.lost`); not recorded either.
    w_hat: tuple[float, float] | None = None


@quick_init
@dataclass(frozen=True, slots=True)
class WorldTruth:
    """A lockstep world's tick `tick` at time t: every hull's true state (`Nav`), every vessel's true
    propeller speed and rudder angle (`Act` of those two alone), and the act it recorded of each
    living vessel (`records`: the commanded propeller and rudder with the record of the tick)."""

    tick: int
    t: float
    hulls: tuple[Nav, ...]
    actuators: tuple[Act, ...]
    records: tuple[Act, ...] = ()


@quick_init
@dataclass(frozen=True, slots=True)
class Clock:
    tick: int
    t: float


@quick_init
@dataclass(frozen=True, slots=True)
class Traffic:
    """Traffic advisories of one sampling (`swarm.core.traffic`) at time t: the supervisor's (no tick),
    or in a lockstep simulation the world's of tick `tick`, sent every sampling tick, empty or not."""

    tick: int | None
    t: float
    advisories: tuple[Advisory, ...]


Message = (VesselState | Telemetry | Alert | FormationMessage | CommandMessage | Ack | Nav | Act | Clock
           | WorldTruth | Traffic)
