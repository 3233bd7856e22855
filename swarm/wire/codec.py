"""The wire codec: each message a msgpack array of its type tag, the schema version (9), then its fields
in the order its layout declares them beside its dataclass (`swarm.wire.messages`; the table of
messages in docs/swarm.md gives every field with its limits).

Decoding checks everything (type, length, finite numbers in plausible ranges, enumerations, the id
against the key) and raises `WireError` with a sentence naming the field; callers count and drop,
never crash. Units are SI and the frame is the global NED of DESIGN.md.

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

import os
from collections.abc import Callable
from typing import Any

import msgpack

from swarm.wire.kinds import WireError as WireError
from swarm.wire.layout import Layout
from swarm.wire.messages import CLEAR as CLEAR  # the messages and their limits, re-exported: callers name them codec.X
from swarm.wire.messages import COMMANDS as COMMANDS
from swarm.wire.messages import EPOCH_LIMIT as EPOCH_LIMIT
from swarm.wire.messages import LAYOUTS
from swarm.wire.messages import LEVELS as LEVELS
from swarm.wire.messages import MAX_PAYLOAD as MAX_PAYLOAD
from swarm.wire.messages import MODES as MODES
from swarm.wire.messages import NAN_PAIR as NAN_PAIR
from swarm.wire.messages import REF_NUMBERS as REF_NUMBERS
from swarm.wire.messages import Ack as Ack
from swarm.wire.messages import Act as Act
from swarm.wire.messages import Advisory as Advisory
from swarm.wire.messages import Alert as Alert
from swarm.wire.messages import Clock as Clock
from swarm.wire.messages import CommandMessage as CommandMessage
from swarm.wire.messages import ContactReport as ContactReport
from swarm.wire.messages import FormationMessage as FormationMessage
from swarm.wire.messages import Message as Message
from swarm.wire.messages import Nav as Nav
from swarm.wire.messages import Telemetry as Telemetry
from swarm.wire.messages import Traffic as Traffic
from swarm.wire.messages import VesselState as VesselState
from swarm.wire.messages import WorldTruth as WorldTruth
from swarm.wire.messages import flat as flat
from swarm.wire.messages import recorded as recorded
from vessel.model.dynamics import BodyAcceleration as BodyAcceleration  # a state's parts, as callers name them
from vessel.model.dynamics import HullState as HullState

VERSION = 9
# A lockstep truth carries its vessels' states (version 7) up to this many: a vessel's part is at
# most about 0.9 KB, so 48 fit MAX_PAYLOAD; with more it carries none and the recorder subscribes.
TRUTH_STATES_MAX_VESSELS = 48

FLAG_SATURATED = 1
FLAG_SLIDING = 2
FLAG_DET_LOW = 4
FLAG_VIRTUAL = 8
FLAG_RECORD = 16  # an Act that carries its node's record of the tick

_BY_TAG: dict[str, Layout] = {layout.tag: layout for layout in LAYOUTS}
# Each message type's tag and version, and the function of its items after them.
_WRITERS: dict[type, tuple[tuple[str, int], Callable[[Any], tuple[Any, ...]]]] = {
    layout.cls: ((layout.tag, VERSION), layout.items) for layout in LAYOUTS}


def new_epoch() -> int:
    """A sender's epoch: a random 53-bit number, drawn once when its process starts (53 bits, so that
    it survives JSON readers that hold every number as a double, such as a browser's)."""
    # What secrets.randbits(53) does, without importing it: `secrets` loads hashlib and with it the
    # system's OpenSSL, 3.6 MB in every process for one number.
    return int.from_bytes(os.urandom(7), "big") >> 3


def encode(msg: Message) -> bytes:
    """The bytes of `msg` on the wire."""
    writer = _WRITERS.get(type(msg))
    if writer is None:
        raise TypeError(f"cannot encode {type(msg).__name__}")
    head, items = writer
    return msgpack.packb(head + items(msg), use_bin_type=True)  # type: ignore[no-any-return]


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
    layout = _BY_TAG.get(tag)
    if layout is None:
        raise WireError(f"unknown tag {tag!r}")
    if items[1] != VERSION or isinstance(items[1], bool):
        raise WireError(f"{tag} message of version {items[1]!r}: this node speaks version {VERSION} "
                        "(run one version of swarm on every node of the fleet)")
    if len(items) != 2 + layout.width:
        raise WireError(f"{tag} message has {len(items)} fields, not {2 + layout.width}")
    msg: Message = layout.quick(items) or layout.decode(items)
    msg_id = getattr(msg, "id", None)
    if key_id is not None and msg_id is not None and msg_id != key_id:
        raise WireError(f"id {msg_id!r} does not match the key's {key_id!r}")
    return msg
