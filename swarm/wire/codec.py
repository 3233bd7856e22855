"""The wire codec: msgpack arrays, each starting with a type tag and a schema version (9).

    VesselState  ["S", 9, id, epoch, seq, t, x, y, theta, u, v, r, u_dot, v_dot, r_dot, mode, flags,
                  ref[15] | nil]
    Telemetry    ["T", 9, id, seq, t, mode, reason, n_rps, alpha, outputs[2], desired[2], s[2], k[2],
                  error_m, flags, rejected, leader_ages{id: s}, w_hat[3], shape_error_m, cg[6] | nil]
    Alert        ["A", 9, id, t, level, code, text]
    Formation    ["F", 9, fleet, toml_text, version, switch_at, changes[[kind, id]...]]
    Command      ["C", 9, command, target, t, sender, subject]
    Ack          ["K", 9, id, command, accepted, mode, text]
    Nav          ["N", 9, id, tick, t, x, y, theta, u, v, r, u_dot, v_dot, r_dot]
    Act          ["X", 9, id, tick, n_rps, alpha, mode, flags, outputs[2], desired[2], s[2], k[2], error_m,
                  ref[15] | nil, w_hat[2] | nil, state | nil]
    Clock        ["Z", 9, tick, t]
    WorldTruth   ["W", 9, tick, t, [[id, x, y, theta, u, v, r, u_dot, v_dot, r_dot], ...],
                  [[id, n_rps, alpha], ...], [[id, n_rps, alpha, mode, flags, outputs[2], desired[2], s[2],
                  k[2], error_m, ref | nil, w_hat[2] | nil, state | nil], ...]]
    Traffic      ["Y", 9, tick | nil, t, [[give_way, stand_on, t, seq, x, y, theta, u, v, r, cpa_m, cpa_in_s,
                  extra_m, conflict], ...]]

Decoding checks everything (type, length, finite numbers in plausible ranges, enumerations, the id
against the key) and raises `WireError`; callers count and drop, never crash. Units are SI and the
frame is the global NED of DESIGN.md.

Every node of a fleet runs one version; a message of another is refused with an error naming both.
What each version added (each told in full in docs/swarm.md): 2 the state's reference and the
telemetry's shape error; 3 the state's epoch and the command's sender; 4 the formation's version,
switch time and changes; 5 the act's record and the world's truth; 6 traffic advisories; 7 the
act's state of the tick; 8 the act's disturbance estimate and an advisory's room and conflict
flag; 9 the telemetry's hull of its tick (`cg`: x, y, theta, u, v, r; nil without navigation),
from which each node keeps clear of the boats it does not follow (`swarm.core.neighbours`), and
the command's subject (the lost boat `clear` is about).
"""

from __future__ import annotations

import math
import os
from typing import Any

import msgpack

from swarm.wire.messages import CLEAR as CLEAR
from swarm.wire.messages import NAN_PAIR as NAN_PAIR  # the messages, re-exported: callers name them codec.X
from swarm.wire.messages import Ack as Ack
from swarm.wire.messages import Act as Act
from swarm.wire.messages import Advisory
from swarm.wire.messages import Alert as Alert
from swarm.wire.messages import Clock as Clock
from swarm.wire.messages import CommandMessage as CommandMessage
from swarm.wire.messages import FormationMessage as FormationMessage
from swarm.wire.messages import Message as Message
from swarm.wire.messages import Nav as Nav
from swarm.wire.messages import Telemetry as Telemetry
from swarm.wire.messages import Traffic as Traffic
from swarm.wire.messages import VesselState as VesselState
from swarm.wire.messages import WorldTruth as WorldTruth
from swarm.wire.messages import flat as flat
from swarm.wire.messages import recorded as recorded
from vessel.control.modes import Command as CommandName
from vessel.control.modes import Mode
from vessel.errors import SwarmError
from vessel.model.dynamics import BodyAcceleration, HullState

VERSION = 9
CHANGE_KINDS = ("lost", "joined")
MAX_CHANGES = 256
EPOCH_LIMIT = 2**64 - 1
REF_NUMBERS = 15  # three Taylor jets of order 4 (formation_config.references.NUMBERS)
REF_LIMIT = 1e8
MAX_PAYLOAD = 64 * 1024
# A lockstep truth carries its vessels' states (version 7) up to this many: a vessel's part is at
# most about 0.9 KB, so 48 fit MAX_PAYLOAD; with more it carries none and the recorder subscribes.
TRUTH_STATES_MAX_VESSELS = 48
MAX_TEXT = 2000
POSITION_LIMIT_M = 1e7
SPEED_LIMIT_MPS = 50.0
RATE_LIMIT_RADPS = 20.0
ACCEL_LIMIT = 500.0
TIME_LIMIT_S = 1e10  # wall-clock seconds since 1970, or simulated seconds

FLAG_SATURATED = 1
FLAG_SLIDING = 2
FLAG_DET_LOW = 4
FLAG_VIRTUAL = 8
FLAG_RECORD = 16  # an Act that carries its node's record of the tick
LEVELS = ("info", "warning", "error")


class WireError(SwarmError, ValueError):
    """A payload that is not a valid message of the expected kind."""


def _hull_items(state: HullState, accel: BodyAcceleration) -> list[float]:
    """The nine numbers of a hull on the wire, in their order (x, y, theta, u, v, r, u', v', r')."""
    return [state.x, state.y, state.theta, state.u, state.v, state.r, accel.u_dot, accel.v_dot, accel.r_dot]


def _hull_of(f: list[Any]) -> tuple[HullState, BodyAcceleration]:
    """The nine numbers back, each checked against its plausible range."""
    P, V, R, A = POSITION_LIMIT_M, SPEED_LIMIT_MPS, RATE_LIMIT_RADPS, ACCEL_LIMIT
    x, y, th, u, v, r, ud, vd, rd = f
    # The common case in one expression: nine floats, each in range (NaN fails every comparison).
    if (type(x) is type(y) is type(th) is type(u) is type(v) is type(r) is type(ud) is type(vd) is type(rd) is float
            and -P <= x <= P and -P <= y <= P and -1e4 <= th <= 1e4 and -V <= u <= V and -V <= v <= V
            and -R <= r <= R and -A <= ud <= A and -A <= vd <= A and -10 * A <= rd <= 10 * A):
        return HullState(x, y, th, u, v, r), BodyAcceleration(ud, vd, rd)
    return (HullState(_num(f[0], "x", P), _num(f[1], "y", P), _num(f[2], "theta", 1e4), _num(f[3], "u", V),
                      _num(f[4], "v", V), _num(f[5], "r", R)),
            BodyAcceleration(_num(f[6], "u_dot", A), _num(f[7], "v_dot", A), _num(f[8], "r_dot", A * 10)))


MODES = {m.value for m in Mode}
COMMANDS = {c.value for c in CommandName} | {CLEAR}


def new_epoch() -> int:
    """A sender's epoch: a random 53-bit number, drawn once when its process starts (53 bits, so that
    it survives JSON readers that hold every number as a double, such as a browser's)."""
    # What secrets.randbits(53) does, without importing it: `secrets` loads hashlib and with it the
    # system's OpenSSL, 3.6 MB in every process for one number.
    return int.from_bytes(os.urandom(7), "big") >> 3


def _pack(items: list[Any]) -> bytes:
    return msgpack.packb(items, use_bin_type=True)  # type: ignore[no-any-return]


def _num(x: Any, name: str, limit: float = math.inf) -> float:
    if type(x) is float and x - x == 0.0 and -limit <= x <= limit:  # the common case: a finite float in range
        return x
    if isinstance(x, bool) or not isinstance(x, int | float):
        raise WireError(f"{name} is not a number")
    value = float(x)
    if not math.isfinite(value) or abs(value) > limit:
        raise WireError(f"{name} = {value!r} is not finite or out of range")
    return value


def _int(x: Any, name: str) -> int:
    if isinstance(x, bool) or not isinstance(x, int) or x < 0 or x > 2**62:
        raise WireError(f"{name} is not a non-negative integer")
    return x


def _text(x: Any, name: str, limit: int = MAX_TEXT) -> str:
    if not isinstance(x, str) or len(x) > limit:
        raise WireError(f"{name} is not a string of at most {limit} characters")
    return x


def _pair(x: Any, name: str, limit: float = math.inf, allow_nan: bool = False) -> tuple[float, float]:
    if not isinstance(x, list | tuple) or len(x) != 2:
        raise WireError(f"{name} is not a pair")
    return (_maybe(x[0], name, limit, allow_nan), _maybe(x[1], name, limit, allow_nan))


def _maybe(x: Any, name: str, limit: float, allow_nan: bool) -> float:
    if allow_nan and isinstance(x, float) and math.isnan(x):
        return x
    return _num(x, name, limit)


def encode(msg: Message) -> bytes:
    if isinstance(msg, VesselState):
        return _pack(["S", VERSION, msg.id, msg.epoch, msg.seq, msg.t, *_hull_items(msg.state, msg.accel), msg.mode,
                      msg.flags, None if msg.ref is None else list(msg.ref)])
    if isinstance(msg, Telemetry):
        return _pack(["T", VERSION, msg.id, msg.seq, msg.t, msg.mode, msg.reason, msg.n_rps, msg.alpha_rad,
                      list(msg.outputs), list(msg.desired), list(msg.s), list(msg.k), msg.error_m,
                      msg.flags, msg.rejected, dict(msg.leader_ages_s), list(msg.w_hat), msg.shape_error_m,
                      None if msg.cg is None else list(msg.cg)])
    if isinstance(msg, Alert):
        return _pack(["A", VERSION, msg.id, msg.t, msg.level, msg.code, msg.text])
    if isinstance(msg, FormationMessage):
        return _pack(["F", VERSION, msg.fleet, msg.toml, msg.version, msg.switch_at,
                      [list(c) for c in msg.changes]])
    if isinstance(msg, CommandMessage):
        return _pack(["C", VERSION, msg.command, msg.target, msg.t, msg.sender, msg.subject])
    if isinstance(msg, Ack):
        return _pack(["K", VERSION, msg.id, msg.command, msg.accepted, msg.mode, msg.text])
    if isinstance(msg, Nav):
        return _pack(["N", VERSION, msg.id, msg.tick, msg.t, *_hull_items(msg.state, msg.accel)])
    if isinstance(msg, Act):
        return _pack(["X", VERSION, msg.id, msg.tick, *_act_items(msg)])
    if isinstance(msg, Clock):
        return _pack(["Z", VERSION, msg.tick, msg.t])
    if isinstance(msg, WorldTruth):
        return _pack(["W", VERSION, msg.tick, msg.t, [[h.id, *_hull_items(h.state, h.accel)] for h in msg.hulls],
                      [[a.id, a.n_rps, a.alpha_rad] for a in msg.actuators],
                      [[a.id, *_act_items(a)] for a in msg.records]])
    if isinstance(msg, Traffic):
        return _pack(["Y", VERSION, msg.tick, msg.t,
                      [[a.give_way, a.stand_on, a.t, a.seq, a.state.x, a.state.y, a.state.theta, a.state.u,
                        a.state.v, a.state.r, a.cpa_m, a.cpa_in_s, a.extra_m, a.conflict] for a in msg.advisories]])
    raise TypeError(f"cannot encode {type(msg).__name__}")


def _act_items(a: Act) -> list[Any]:
    """An act's fields after its id and tick, in their wire order."""
    return [a.n_rps, a.alpha_rad, a.mode, a.flags, list(a.outputs), list(a.desired), list(a.s), list(a.k), a.error_m,
            None if a.ref is None else list(a.ref), None if a.w_hat is None else list(a.w_hat), a.state_payload]


_LENGTHS = {"S": 18, "T": 20, "A": 7, "F": 7, "C": 7, "K": 7, "N": 14, "X": 16, "Z": 4, "W": 7, "Y": 5}
MAX_TRUTH_HULLS = 1024


def decode(payload: bytes, expect: str | None = None, key_id: str | None = None) -> Message:
    """Decode and validate one message; `expect` is the tag wanted, `key_id` the id in its key."""
    if not isinstance(payload, bytes | bytearray | memoryview) or len(payload) > MAX_PAYLOAD:
        raise WireError("payload is not bytes of at most 64 KiB")
    try:
        items = msgpack.unpackb(bytes(payload), raw=False, strict_map_key=True, use_list=True,
                                max_bin_len=MAX_PAYLOAD, max_str_len=MAX_PAYLOAD,
                                max_array_len=4096, max_map_len=256)
    except Exception as exc:  # msgpack raises several unrelated types on garbage
        raise WireError(f"not msgpack ({type(exc).__name__})") from None
    if not isinstance(items, list) or len(items) < 2 or not isinstance(items[0], str):
        raise WireError("not a tagged message array")
    tag = items[0]
    if expect is not None and tag != expect:
        raise WireError(f"tag {tag!r} where {expect!r} was expected")
    if tag not in _LENGTHS:
        raise WireError(f"unknown tag {tag!r}")
    if items[1] != VERSION or isinstance(items[1], bool):
        raise WireError(f"{tag} message of version {items[1]!r}: this node speaks version {VERSION} "
                        "(run one version of swarm on every node of the fleet)")
    if len(items) != _LENGTHS[tag]:
        raise WireError(f"{tag} message has {len(items)} fields, not {_LENGTHS[tag]}")
    msg = (tag == "S" and _quick_state(items)) or _build(tag, items[2:])
    msg_id = getattr(msg, "id", None)
    if key_id is not None and msg_id is not None and msg_id != key_id:
        raise WireError(f"id {msg_id!r} does not match the key's {key_id!r}")
    return msg


def _ref(x: Any) -> tuple[float, ...] | None:
    if x is None:
        return None
    if not isinstance(x, list) or len(x) != REF_NUMBERS:
        raise WireError(f"ref is not nil or {REF_NUMBERS} numbers")
    if all(type(v) is float and -REF_LIMIT <= v <= REF_LIMIT for v in x):
        return tuple(x)
    return tuple(_num(v, "ref", REF_LIMIT) for v in x)


def _quick_state(items: list[Any]) -> VesselState | None:
    """A state message (tag, version and length checked) in one pass when every field is of its
    plain type and in range, the common case; None otherwise, and `_build` then names the fault.
    It accepts exactly what `_build` accepts of such fields (`tests/test_wire.py`)."""
    P, V, R, A, T = POSITION_LIMIT_M, SPEED_LIMIT_MPS, RATE_LIMIT_RADPS, ACCEL_LIMIT, TIME_LIMIT_S
    _, _, ident, epoch, seq, t, x, y, th, u, v, r, ud, vd, rd, mode, flags, ref = items
    if not (type(ident) is str and len(ident) <= 64 and type(epoch) is int and 0 <= epoch <= EPOCH_LIMIT
            and type(seq) is int and 0 <= seq <= 2**62 and type(flags) is int and 0 <= flags <= 2**62
            and type(mode) is str and mode in MODES and type(t) is float and -T <= t <= T
            and type(x) is type(y) is type(th) is type(u) is type(v) is type(r) is type(ud) is type(vd) is type(rd)
            is float and -P <= x <= P and -P <= y <= P and -1e4 <= th <= 1e4 and -V <= u <= V and -V <= v <= V
            and -R <= r <= R and -A <= ud <= A and -A <= vd <= A and -10 * A <= rd <= 10 * A):
        return None
    if ref is not None:
        if not (type(ref) is list and len(ref) == REF_NUMBERS
                and all(type(z) is float and -REF_LIMIT <= z <= REF_LIMIT for z in ref)):
            return None
        ref = tuple(ref)
    return VesselState(ident, seq, t, HullState(x, y, th, u, v, r), BodyAcceleration(ud, vd, rd), mode, flags, ref,
                       epoch)


def _mode(x: Any) -> str:
    if not isinstance(x, str) or x not in MODES:
        raise WireError(f"unknown mode {x!r}")
    return str(x)


def _build(tag: str, f: list[Any]) -> Message:
    P, T = POSITION_LIMIT_M, TIME_LIMIT_S
    if tag == "S":
        epoch = f[1]
        if isinstance(epoch, bool) or not isinstance(epoch, int) or not 0 <= epoch <= EPOCH_LIMIT:
            raise WireError("epoch is not a 64-bit unsigned integer")
        return VesselState(_text(f[0], "id", 64), _int(f[2], "seq"), _num(f[3], "t", T), *_hull_of(f[4:13]),
                           _mode(f[13]), _int(f[14], "flags"), _ref(f[15]), epoch)
    if tag == "T":
        ages = f[14]
        if not isinstance(ages, dict) or not all(isinstance(k, str) for k in ages):
            raise WireError("leader ages are not a map of ids")
        w = f[15]
        if not isinstance(w, list) or len(w) != 3:
            raise WireError("w_hat is not three numbers")
        return Telemetry(_text(f[0], "id", 64), _int(f[1], "seq"), _num(f[2], "t", T), _mode(f[3]),
                         _text(f[4], "reason"), _num(f[5], "n", 1e4), _num(f[6], "alpha", 10.0),
                         _pair(f[7], "outputs", P, True), _pair(f[8], "desired", P, True),
                         _pair(f[9], "s", P, True), _pair(f[10], "k", P, True),
                         _maybe(f[11], "error", P, True), _int(f[12], "flags"), _int(f[13], "rejected"),
                         {k: _maybe(v, "age", math.inf, True) for k, v in ages.items()},
                         (_num(w[0], "w", 1e4), _num(w[1], "w", 1e4), _num(w[2], "w", 1e4)),
                         _maybe(f[16], "shape error", P, True), None if f[17] is None else _cg(f[17]))
    if tag == "A":
        level = _text(f[2], "level", 16)
        if level not in LEVELS:
            raise WireError(f"unknown alert level {level!r}")
        return Alert(_text(f[0], "id", 64), _num(f[1], "t", T), level, _text(f[3], "code", 100),
                     _text(f[4], "text"))
    if tag == "F":
        changes = f[4]
        if not isinstance(changes, list) or len(changes) > MAX_CHANGES:
            raise WireError(f"formation changes must be a list of at most {MAX_CHANGES}")
        pairs = []
        for c in changes:
            if not isinstance(c, list) or len(c) != 2 or c[0] not in CHANGE_KINDS:
                raise WireError(f"a formation change must be [kind, id] with kind one of {', '.join(CHANGE_KINDS)}")
            pairs.append((str(c[0]), _text(c[1], "changed ids", 1000)))
        version = _int(f[2], "formation version")
        if version < 0:
            raise WireError(f"formation version must not be negative, not {version}")
        return FormationMessage(_text(f[0], "fleet", 64), _text(f[1], "formation", MAX_PAYLOAD), version,
                                _num(f[3], "switch_at", T), tuple(pairs))
    if tag == "C":
        command = _text(f[0], "command", 16)
        if command not in COMMANDS:
            raise WireError(f"unknown command {command!r}")
        return CommandMessage(command, _text(f[1], "target", 64), _num(f[2], "t", T), _text(f[3], "sender", 64),
                              _text(f[4], "subject", 64))
    if tag == "K":
        if not isinstance(f[2], bool):
            raise WireError("accepted is not a boolean")
        return Ack(_text(f[0], "id", 64), _text(f[1], "command", 16), f[2], _text(f[3], "mode", 16),
                   _text(f[4], "text"))
    if tag == "N":
        return Nav(_text(f[0], "id", 64), _int(f[1], "tick"), _num(f[2], "t", T), *_hull_of(f[3:12]))
    if tag == "X":
        return _act(f[0], _int(f[1], "tick"), f[2:])
    if tag == "W":
        return _truth(_int(f[0], "tick"), _num(f[1], "t", T), f[2], f[3], f[4])
    if tag == "Y":
        return _traffic(None if f[0] is None else _int(f[0], "tick"), _num(f[1], "t", T), f[2])
    return Clock(_int(f[0], "tick"), _num(f[1], "t", T))


def _act(vid: Any, tick: int, f: list[Any]) -> Act:
    P = POSITION_LIMIT_M
    return Act(_text(vid, "id", 64), tick, _num(f[0], "n", 1e4), _num(f[1], "alpha", 10.0), _mode(f[2]),
               _int(f[3], "flags"), _pair(f[4], "outputs", P, True), _pair(f[5], "desired", P, True),
               _pair(f[6], "s", P, True), _pair(f[7], "k", P, True), _maybe(f[8], "error", P, True), _ref(f[9]),
               _payload(f[11], "state"), None if f[10] is None else _pair(f[10], "disturbance", 1e6))


def _payload(x: Any, name: str) -> bytes | None:
    """An embedded message, nil or bytes (its length is bounded by the payload's; it is decoded,
    and so checked, by whoever reads it)."""
    if x is None or type(x) is bytes:
        return x
    raise WireError(f"{name} is not nil or bytes")


def _truth(tick: int, t: float, hulls: Any, actuators: Any, records: Any) -> WorldTruth:
    if not all(isinstance(x, list) and len(x) <= MAX_TRUTH_HULLS for x in (hulls, actuators, records)):
        raise WireError(f"hulls, actuators and records are not lists of at most {MAX_TRUTH_HULLS}")
    navs = []
    for h in hulls:
        if not isinstance(h, list) or len(h) != 10:
            raise WireError("a true hull is not an id and nine numbers")
        navs.append(Nav(_text(h[0], "id", 64), tick, t, *_hull_of(h[1:])))
    acts = []
    for a in actuators:
        if not isinstance(a, list) or len(a) != 3:
            raise WireError("true actuators are not an id and two numbers")
        acts.append(Act(_text(a[0], "id", 64), tick, _num(a[1], "n", 1e4), _num(a[2], "alpha", 10.0)))
    out = []
    for a in records:
        if not isinstance(a, list) or len(a) != 13:
            raise WireError("a recorded act is not an id and twelve fields")
        out.append(_act(a[0], tick, a[1:]))
    return WorldTruth(tick, t, tuple(navs), tuple(acts), tuple(out))


def _cg(x: Any) -> tuple[float, float, float, float, float, float]:
    """A hull's six numbers (x, y, theta, u, v, r), each checked against its plausible range."""
    if not isinstance(x, list) or len(x) != 6:
        raise WireError("a hull is not six numbers")
    P, V = POSITION_LIMIT_M, SPEED_LIMIT_MPS
    return (_num(x[0], "x", P), _num(x[1], "y", P), _num(x[2], "theta", 1e4), _num(x[3], "u", V), _num(x[4], "v", V),
            _num(x[5], "r", RATE_LIMIT_RADPS))


def _traffic(tick: int | None, t: float, items: Any) -> Traffic:
    if not isinstance(items, list) or len(items) > MAX_TRUTH_HULLS:
        raise WireError(f"traffic advisories are not a list of at most {MAX_TRUTH_HULLS}")
    P = POSITION_LIMIT_M
    out = []
    for a in items:
        if not isinstance(a, list) or len(a) != 14 or not isinstance(a[13], bool):
            raise WireError("a traffic advisory is not two ids, a time, a sequence number, nine numbers and a flag")
        state = HullState(*_cg(a[4:10]))
        out.append(Advisory(_text(a[0], "give-way id", 64), _text(a[1], "stand-on id", 64),
                            _num(a[2], "t", TIME_LIMIT_S), state, _num(a[10], "cpa", P), _num(a[11], "cpa time", 1e6),
                            _int(a[3], "seq"), _num(a[12], "extra room", P), a[13]))
    return Traffic(tick, t, tuple(out))
