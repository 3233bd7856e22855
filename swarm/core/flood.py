"""Floods: what a node drops before decoding, so that no key can take the tick's time.

Every sample a subscription brings is decoded on zenoh's one callback thread; at 100,000 a second
on one key, decoding alone starves the node's leaders of that thread. So a node looks at each
payload before it decodes it, with a few byte comparisons:

- **a leader's state** (`StateGate`): once a stream is followed, its states start with the same
  bytes (the array's header, the tag, the wire version, the sender's id and its epoch) and carry
  a sequence number just after them. A payload that starts so and whose number is not newer than
  the newest accepted (a replay, a late copy), or too far ahead for the time passed (the sequence
  rule would refuse it, `swarm.core.sequence`), is dropped undecoded; a newer one of the stream
  is decoded within a budget of `STREAM_RATE_X` times the formation's rate. Anything else (another
  epoch, another sender's bytes, garbage) has a budget of its own, the formation's rate: enough
  for a restarted leader's stream to be seen and taken over, and never more than that to decode;
- **the fleet's telemetry and advisories** (`Budget` per key): a few times their rate.

What is dropped is counted and told as `input.flood`, one warning per key at most every 10 s
(`swarm.core.rejections`). In lockstep nothing is dropped: the world sets the pace, and every
state is awaited by its tick.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from swarm.core.sequence import SEQ_SLACK

STREAM_RATE_X = 4.0  # a followed stream's states decoded, at most, per state its rate gives [-]
OTHER_RATE_X = 1.0  # ... and states of anything else on its key [-]
BURST_S = 1.0  # each budget holds this many seconds of its rate at once [s]
TELEMETRY_RATE_X = 4.0  # a vessel's telemetry decoded at most this many times its rate (mode changes add some)
TRAFFIC_RATE_X = 4.0  # advisories decoded at most this many times the sampling rate


@dataclass
class Budget:
    """A token bucket: `rate_hz` on average, up to `burst` at once."""

    rate_hz: float
    burst: float
    tokens: float = -1.0  # full at the first take
    at: float | None = None

    @classmethod
    def of(cls, rate_hz: float) -> Budget:
        return cls(rate_hz, max(2.0, rate_hz * BURST_S))

    def take(self, now: float) -> bool:
        """Whether one more sample fits at `now` (monotonic seconds)."""
        if self.at is None:
            self.tokens = self.burst
        else:
            self.tokens = min(self.burst, self.tokens + max(0.0, now - self.at) * self.rate_hz)
        self.at = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


def _uint(b: bytes, i: int) -> tuple[int, int] | None:
    """A msgpack unsigned integer at b[i]: (value, index after it); None when it is not one."""
    if i >= len(b):
        return None
    c = b[i]
    if c < 0x80:
        return c, i + 1
    size = {0xCC: 1, 0xCD: 2, 0xCE: 4, 0xCF: 8}.get(c)
    if size is None or i + 1 + size > len(b):
        return None
    return int.from_bytes(b[i + 1:i + 1 + size], "big"), i + 1 + size


def stream_head(payload: bytes) -> tuple[bytes, int, float] | None:
    """A state payload's bytes up to and including its epoch, its sequence number and its time (the
    wire's order: array header, "S", version, id, epoch, seq, t); None when it is not laid out so."""
    b = payload
    if len(b) < 8 or b[0] != 0xDC or b[3:5] != b"\xa1S":  # an array of 16 or more; the tag "S"
        return None
    i = 6  # after the version (a positive fixint)
    if not 0xA0 <= b[i] <= 0xBF:  # the id, a short string
        return None
    i += 1 + (b[i] & 0x1F)
    epoch = _uint(b, i)
    if epoch is None:
        return None
    seq = _uint(b, epoch[1])
    if seq is None or len(b) < seq[1] + 9 or b[seq[1]] != 0xCB:  # t, a float64
        return None
    return b[:epoch[1]], seq[0], struct.unpack_from(">d", b, seq[1] + 1)[0]


@dataclass
class StateGate:
    """The look before decoding for one leader's state key (see the module docstring)."""

    period_s: float
    head: bytes = b""  # the followed stream's bytes up to its epoch
    newest_seq: int = -1
    newest_t: float = 0.0
    newest_at: float = 0.0
    stream: Budget = field(init=False)
    other: Budget = field(init=False)

    def __post_init__(self) -> None:
        rate = 1.0 / self.period_s
        self.stream = Budget.of(STREAM_RATE_X * rate)
        self.other = Budget.of(OTHER_RATE_X * rate)

    def admit(self, payload: bytes, now: float) -> str:
        """"" to decode `payload`; otherwise why it is dropped undecoded: "late" or "foreign" (a
        state of the followed stream's epoch that the sequence rule would refuse: not newer than the
        newest accepted, or further ahead than the time passed allows; "late" where it is older in
        both number and time, as the rule counts them) or "flood" (beyond its budget)."""
        if self.head and payload.startswith(self.head):
            head = stream_head(payload)
            if head is not None:
                step = head[1] - self.newest_seq
                if step < 1:
                    return "late" if step < 0 and head[2] <= self.newest_t else "foreign"
                if step > 2.0 * max(0.0, now - self.newest_at) / self.period_s + SEQ_SLACK:
                    return "foreign"
                return "" if self.stream.take(now) else "flood"
        return "" if self.other.take(now) else "flood"

    def accepted(self, payload: bytes, seq: int, t: float, now: float) -> None:
        """A state was accepted: its stream is the one followed from now on."""
        head = stream_head(payload)
        self.head = head[0] if head is not None else b""
        self.newest_seq, self.newest_t, self.newest_at = seq, t, now
