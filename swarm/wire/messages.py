"""The messages of the wire: frozen dataclasses in SI units and the global NED frame of DESIGN.md,
each declared once with its layout on the wire beside it (`*_WIRE`: its tag, then every field that
travels in its order with its kind and limits), and `flat`, a message as recordings keep it.

From the layouts come the codec's encoding and checked decoding (`swarm.wire.codec`), the JSON
schemas' limits (`swarm.wire.schemas`) and the table of messages in docs/swarm.md
(`swarm.wire.layout.message_table`, held to the page by tests/test_docs.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from swarm.wire.kinds import Ages, Choice, Count, Flag, Number, Numbers, Payload, Spread, Text
from swarm.wire.layout import Layout, Rows, message, row
from vessel.control.modes import Command as CommandName
from vessel.control.modes import Mode
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics, control_point_velocity
from vessel.values import quick_init

# The limits a decoded message is held to: beyond what a boat can be, so that a corrupt number is refused.
MAX_PAYLOAD = 64 * 1024  # bytes of a message
MAX_TEXT = 2000  # characters of a free text (a reason, an alert's or an ack's text)
POSITION_LIMIT_M = 1e7
SPEED_LIMIT_MPS = 50.0
RATE_LIMIT_RADPS = 20.0
ACCEL_LIMIT = 500.0  # m/s^2 (and ten times that in rad/s^2 for the yaw acceleration)
TIME_LIMIT_S = 1e10  # wall-clock seconds since 1970, or simulated seconds
EPOCH_LIMIT = 2**64 - 1
REF_NUMBERS = 15  # three Taylor jets of order 4 (formation_config.references.NUMBERS)
REF_LIMIT = 1e8
MAX_CHANGES = 256  # of a formation's file since it was launched
MAX_TRUTH_HULLS = 1024  # rows of a world truth's lists and of a traffic message's advisories

CLEAR = "clear"  # the operator's command that a lost boat's hull is out of the way (not a mode's command)
MODES = frozenset(m.value for m in Mode)
COMMANDS = frozenset({c.value for c in CommandName} | {CLEAR})
LEVELS = ("info", "warning", "error")
CHANGE_KINDS = ("lost", "joined")

# The kinds that many fields share.
ID = Text(64)
TIME = Number(TIME_LIMIT_S)
COUNT = Count()
MODE = Choice(MODES)
N_RPS = Number(1e4)  # propeller speed [rev/s]
ALPHA = Number(10.0)  # rudder angle [rad]
ERROR = Number(POSITION_LIMIT_M, nan=True)  # a distance [m], NaN when there is none
PAIR = Numbers.same(2, ERROR)  # a controller's two outputs, desired outputs, sliding variables or gains
REF = Numbers.same(REF_NUMBERS, Number(REF_LIMIT), optional=True)
HULL = Spread(HullState, x=Number(POSITION_LIMIT_M), y=Number(POSITION_LIMIT_M), theta=Number(1e4),
              u=Number(SPEED_LIMIT_MPS), v=Number(SPEED_LIMIT_MPS), r=Number(RATE_LIMIT_RADPS))
ACCEL = Spread(BodyAcceleration, u_dot=Number(ACCEL_LIMIT), v_dot=Number(ACCEL_LIMIT), r_dot=Number(10 * ACCEL_LIMIT))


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


ADVISORY_ROW = row(Advisory, give_way=ID, stand_on=ID, t=TIME, seq=COUNT, state=HULL, cpa_m=Number(POSITION_LIMIT_M),
                   cpa_in_s=Number(1e6), extra_m=Number(POSITION_LIMIT_M), conflict=Flag())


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


STATE_WIRE = message("S", VesselState, id=ID, epoch=Count(EPOCH_LIMIT, "a 64-bit unsigned integer"), seq=COUNT,
                     t=TIME, state=HULL, accel=ACCEL, mode=MODE, flags=COUNT, ref=REF)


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


TELEMETRY_WIRE = message(
    "T", Telemetry, id=ID, seq=COUNT, t=TIME, mode=MODE, reason=Text(MAX_TEXT), n_rps=N_RPS, alpha_rad=ALPHA,
    outputs=PAIR, desired=PAIR, s=PAIR, k=PAIR, error_m=ERROR, flags=COUNT, rejected=COUNT,
    leader_ages_s=Ages(Number(nan=True)), w_hat=Numbers.same(3, Number(1e4)), shape_error_m=ERROR,
    cg=Numbers(tuple(HULL.parts.values()), optional=True, names=tuple(HULL.parts)))


@quick_init
@dataclass(frozen=True, slots=True)
class Alert:
    id: str
    t: float
    level: str
    code: str
    text: str


ALERT_WIRE = message("A", Alert, id=ID, t=TIME, level=Choice(LEVELS, 16), code=Text(100), text=Text(MAX_TEXT))


@quick_init
@dataclass(frozen=True, slots=True)
class FormationMessage:
    """A formation as the supervisor serves and announces it (see swarm.wire.codec's docstring, version 4)."""

    fleet: str
    toml: str
    version: int = 0
    switch_at: float = 0.0
    changes: tuple[tuple[str, str], ...] = ()


FORMATION_WIRE = message("F", FormationMessage, fleet=ID, toml=Text(MAX_PAYLOAD), version=COUNT, switch_at=TIME,
                         changes=Rows(row(tuple, kind=Choice(CHANGE_KINDS), id=Text(1000)), MAX_CHANGES))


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


COMMAND_WIRE = message("C", CommandMessage, command=Choice(COMMANDS, 16), target=ID, t=TIME, sender=ID, subject=ID)


@quick_init
@dataclass(frozen=True, slots=True)
class Ack:
    id: str
    command: str
    accepted: bool
    mode: str
    text: str


ACK_WIRE = message("K", Ack, id=ID, command=Text(16), accepted=Flag(), mode=Text(16), text=Text(MAX_TEXT))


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


NAV_WIRE = message("N", Nav, id=ID, tick=COUNT, t=TIME, state=HULL, accel=ACCEL)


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


ACT_WIRE = message("X", Act, id=ID, tick=COUNT, n_rps=N_RPS, alpha_rad=ALPHA, mode=MODE, flags=COUNT, outputs=PAIR,
                   desired=PAIR, s=PAIR, k=PAIR, error_m=ERROR, ref=REF,
                   w_hat=Numbers.same(2, Number(1e6), optional=True), state_payload=Payload("state"))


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


TRUTH_WIRE = message("W", WorldTruth, tick=COUNT, t=TIME, hulls=Rows(NAV_WIRE.rows_of("tick", "t"), MAX_TRUTH_HULLS),
                     actuators=Rows(ACT_WIRE.rows_of("tick", only=("id", "n_rps", "alpha_rad")), MAX_TRUTH_HULLS),
                     records=Rows(ACT_WIRE.rows_of("tick"), MAX_TRUTH_HULLS))


@quick_init
@dataclass(frozen=True, slots=True)
class Clock:
    tick: int
    t: float


CLOCK_WIRE = message("Z", Clock, tick=COUNT, t=TIME)


@quick_init
@dataclass(frozen=True, slots=True)
class Traffic:
    """Traffic advisories of one sampling (`swarm.core.traffic`) at time t: the supervisor's (no tick),
    or in a lockstep simulation the world's of tick `tick`, sent every sampling tick, empty or not."""

    tick: int | None
    t: float
    advisories: tuple[Advisory, ...]


TRAFFIC_WIRE = message("Y", Traffic, tick=Count(optional=True), t=TIME, advisories=Rows(ADVISORY_ROW, MAX_TRUTH_HULLS))


CONTACT_SOURCES = ("ais-A", "ais-B", "scripted", "operator")


@quick_init
@dataclass(frozen=True, slots=True)
class ContactReport:
    """Another craft (`swarm.core.contacts.Contact`) as last reported at t (the reporter's clock
    [s]; in a simulation the run's time): position [m, NED], course over ground [rad, from North]
    and speed [m/s], its length and beam [m] (NaN where unknown), where the report comes from and a
    name. `cleared`: the operator says the craft is gone (every boat forgets it)."""

    id: str
    t: float
    x: float
    y: float
    course_rad: float
    speed_mps: float
    length_m: float = math.nan
    beam_m: float = math.nan
    source: str = "operator"
    name: str = ""
    cleared: bool = False


SIZE = Number(1e4, nan=True)
CONTACT_WIRE = message("O", ContactReport, id=ID, t=TIME, x=Number(POSITION_LIMIT_M), y=Number(POSITION_LIMIT_M),
                       course_rad=Number(1e4), speed_mps=Number(SPEED_LIMIT_MPS), length_m=SIZE, beam_m=SIZE,
                       source=Choice(frozenset(CONTACT_SOURCES)), name=Text(64), cleared=Flag())


Message = (VesselState | Telemetry | Alert | FormationMessage | CommandMessage | Ack | Nav | Act | Clock
           | WorldTruth | Traffic | ContactReport)

# Every message's layout, in the order of the docs' table.
LAYOUTS: tuple[Layout, ...] = (STATE_WIRE, TELEMETRY_WIRE, ALERT_WIRE, FORMATION_WIRE, COMMAND_WIRE, ACK_WIRE,
                               NAV_WIRE, ACT_WIRE, CLOCK_WIRE, TRUTH_WIRE, TRAFFIC_WIRE, CONTACT_WIRE)
