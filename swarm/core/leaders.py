"""A follower's leaders as its node keeps them: the newest state of each, and how the relation sees it.

`seen_leader` is the one place where a leader's state and reference become what the follower's
relation measures from (`vessel.model.reference.leader_view`), carried forward over the state's age;
the node and both simulation engines call it, so that they see the same numbers.

Time. A state's `t` is the time of its measurement on the sender's clock, and every node's clock is
synchronised (one machine: the same clock; on the water: GPS- or NTP-disciplined clocks). A leader's
age is then the receiver's clock now minus `t`: the link's delay is in it, so a state that arrived
late is predicted over its true age, and a late state that is still the newest is used as it is.
`ClockCheck` bounds what that rests on: the smallest apparent offset (arrival minus sender time)
over a window is the true offset plus the link's smallest delay, so a minimum over the bound means
the clocks are apart (or the link is that slow) and is raised as an alert.

Freshness has hysteresis (`Freshness`): a leader goes stale when its age passes `stale_after_s`,
and is fresh again only once its age has stayed within that for `fresh_hold_s`; a jittery or lossy
link then changes the mode once per real loss, not once per late sample.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from formation_config.instant import Reference
from formation_config.model import Formation
from formation_config.references import advanced, from_numbers
from formation_config.references import kinematics as ref_kinematics
from swarm.core.flood import StateGate
from swarm.core.sequence import SequenceGate
from swarm.wire import codec
from vessel.control.modes import Mode
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics, leader_kinematics
from vessel.model.prediction import predict
from vessel.model.reference import leader_view

FOREIGN_WINDOW_S = 1.0  # foreign states of one leader are counted over windows this long [s]
FOREIGN_ALERT_AFTER = 5  # foreign states in a window that raise an alert (a restart makes 2)
FOREIGN_ALERT_EVERY_S = 10.0  # at most one such alert a leader this often [s]

Seen = tuple[PointKinematics, Reference | None, PointKinematics]
"""A leader as the relation sees it, its reference, and its hull as measured (for giving way)."""

FAILSAFE_MODE = Mode.FAILSAFE.value  # a leader sending this mode is not followed (`LeaderSlot._seen`)


def seen_leader(state: HullState, accel: BodyAcceleration, ref: Sequence[float] | None, age_s: float,
                d_m: float, feedback: float = 1.0) -> Seen:
    """A leader as its follower's relation sees it (`vessel.model.reference.leader_view`) and its
    reference, both carried `age_s` after its state: the measurement at constant velocity
    (`vessel.model.prediction`), the reference along its Taylor series. Both engines and the node
    call this, so that they see the same numbers. The third element is the measured hull, carried
    the same way: where the boat is and how it moves, which giving way needs."""
    return seen_reference(state, accel, None if ref is None else from_numbers(ref), age_s, d_m, feedback)


def seen_reference(state: HullState, accel: BodyAcceleration, ref: Reference | None, age_s: float,
                   d_m: float, feedback: float = 1.0) -> Seen:
    """`seen_leader` with the reference as a `Reference` already (the numbers it was sent as, read
    back): the in-process engine has it so and skips the round trip through the numbers."""
    measured = predict(leader_kinematics(state, accel), age_s)
    node = None if ref is None else advanced(ref, age_s)
    return leader_view(measured, None if node is None else ref_kinematics(node), d_m, feedback), node, measured


@dataclass(frozen=True, slots=True)
class Freshness:
    """When a leader is stale and when it is fresh again [s]: stale once the age of its newest
    state passes `stale_after_s`; fresh again once the age has stayed within it for `fresh_hold_s`.
    `age_from` is "sender" (the state's own time: the default) or "arrival" (the arrival time, as if
    the link had no delay: kept to show what compensation buys)."""

    stale_after_s: float
    fresh_hold_s: float
    age_from: str = "sender"

    @classmethod
    def of(cls, period_s: float, stale_periods: float = 3.0, link_latency_s: float = 0.0,
           fresh_hold_s: float | None = None, age_from: str = "sender") -> Freshness:
        """Stale after `stale_periods` periods with no news beyond the link's one-way latency
        bound `link_latency_s`; fresh again after as long (unless `fresh_hold_s` says otherwise)."""
        bound = stale_periods * period_s + link_latency_s
        return cls(bound, bound if fresh_hold_s is None else fresh_hold_s, age_from)

    @classmethod
    def of_formation(cls, formation: Formation, stale_periods: float | None = None,
                     link_latency_s: float | None = None, age_from: str = "sender") -> Freshness:
        """The formation file's rule (`stale_periods` of its rate, `link_latency_s`), where not
        overridden here (a node's command line)."""
        return cls.of(1.0 / formation.rate_hz, formation.stale_periods if stale_periods is None else stale_periods,
                      formation.link_latency_s if link_latency_s is None else link_latency_s, age_from=age_from)


def stale_periods_for_loss(loss: float, per_tick: float = 1e-4, least: float = 3.0) -> float:
    """The number of periods without a state after which a leader is stale on a link that loses
    `loss` of its samples independently: enough that so many losses in a row have a probability
    under `per_tick` on any tick (0.2 -> 6 periods), and at least `least`."""
    if loss <= 0.0:
        return least
    if loss >= 1.0:
        raise ValueError("a link that loses every sample carries no state")
    return max(least, float(math.ceil(math.log(per_tick) / math.log(loss))))


# Leader states kept by sequence number for lockstep (virtual leaders run up to LOCKSTEP_LEAD_TICKS ahead).
BY_SEQ_KEPT = 64


@dataclass
class ClockCheck:
    """The apparent clock offset of a sender: arrival time minus sender time [s], its minimum over
    the last `window_s` as the bound (the true offset plus the link's smallest delay)."""

    bound_s: float = 0.5
    window_s: float = 10.0
    # (arrival, apparent offset) of the samples in the window that a later one has not undercut:
    # offsets rise from the front, which is the window's minimum (O(1) a sample, however many
    # states a second come: a lockstep run delivers thousands).
    samples: deque[tuple[float, float]] = field(default_factory=deque)
    over: bool = False

    smallest: float = math.nan  # over the window; written by `add` alone, so that a reader on another thread is safe

    def add(self, arrival: float, sent: float) -> None:
        """Called on the receiving thread only (the node's transport callback)."""
        offset = arrival - sent
        samples = self.samples
        while samples and samples[-1][1] >= offset:  # never the minimum again while this one is in
            samples.pop()
        samples.append((arrival, offset))
        while samples[0][0] < arrival - self.window_s:
            samples.popleft()
        self.smallest = samples[0][1]

    def offset_s(self) -> float:
        """The smallest apparent offset in the window (nan with no sample)."""
        return self.smallest

    def problem(self) -> str:
        """"" while the offset is within the bound, else one sentence; updates `over`."""
        offset = self.offset_s()
        self.over = math.isfinite(offset) and abs(offset) > self.bound_s
        if not self.over:
            return ""
        side = "behind" if offset > 0 else "ahead of"
        return (f"clock {abs(offset):.3f} s {side} ours or the link that slow (bound {self.bound_s:.3f} s):"
                " states are aged from their sender time")


@dataclass
class LeaderSlot:
    """The newest accepted state of one leader and when it arrived (`received`: the node's monotonic
    seconds; `received_wall`: the synchronised clock, on which the state's `t` is); `gate` decides
    which states are accepted (`swarm.core.sequence`)."""

    id: str
    state: codec.VesselState | None = None
    received: float = -math.inf
    received_wall: float = -math.inf
    fresh_since: float | None = None  # monotonic: since when the age has stayed within the bound
    clock: ClockCheck = field(default_factory=ClockCheck)
    alive: bool = True
    stale: bool = True
    changed_at: float = -math.inf
    by_seq: dict[int, codec.VesselState] = field(default_factory=dict)  # lockstep: the last few, by tick

    d_m: float = 0.0  # the leader's control-point distance (0 for a virtual leader)
    feedback: float = 1.0  # the follower's share of the leader's deviation it answers
    gate: SequenceGate = field(default_factory=lambda: SequenceGate(0.1))
    flood: StateGate = field(default_factory=lambda: StateGate(0.1))  # the look before decoding (swarm.core.flood)
    key: str = ""  # its state key, for what the node tells of it
    foreign_mark: tuple[int, float] = (0, -math.inf)  # the gate's foreign count at the window's start, and when
    foreign_told_at: float = -math.inf  # monotonic: the last `leader.foreign` alert

    def offer(self, msg: codec.VesselState, now: float, now_wall: float) -> bool:
        """A decoded state arriving at `now` (monotonic; `now_wall` synchronised): kept when the
        sequence rule accepts it (`swarm.core.sequence`), with the states of a track adopted on its
        way (in lockstep each is awaited by its tick); whether it was."""
        gate = self.gate
        followed = gate.anchor
        if not gate.offer(msg, now):
            return False
        by_seq = self.by_seq
        if gate.adopted:  # a new track: the states refused on its way count as received
            if followed is None or followed.epoch != msg.epoch:
                by_seq.clear()  # a restarted leader: its old states mean nothing now
            newest = next(reversed(by_seq), -1)  # (same epoch: its clock stepped; what we had holds)
            for earlier in gate.run[:-1]:
                if isinstance(earlier, codec.VesselState) and earlier.seq > newest:
                    by_seq[earlier.seq], newest = earlier, earlier.seq
        self.state, self.received, self.received_wall = msg, now, now_wall
        self.clock.add(now_wall, msg.t)
        by_seq[msg.seq] = msg
        while len(by_seq) > BY_SEQ_KEPT:  # the gate takes only rising seqs: the first key is the oldest
            del by_seq[next(iter(by_seq))]
        return True

    def _seen(self, s: codec.VesselState, age_s: float) -> Seen | None:
        """The leader as the follower sees it; None for a leader in failsafe, which its followers
        do not follow (it keeps station or goes home: they fail safe in their turn, the graph down)."""
        if s.mode == FAILSAFE_MODE:
            return None
        return seen_leader(s.state, s.accel, s.ref, age_s, self.d_m, self.feedback)

    def exact_at(self, seq: int) -> Seen | None:
        """The leader and its reference exactly as its state of tick `seq` gives them (lockstep)."""
        s = self.by_seq.get(seq)
        return None if s is None else self._seen(s, 0.0)

    def age(self, now: float, now_wall: float, age_from: str = "sender") -> float:
        """How old the newest state is [s]: the synchronised clock now minus its sender time
        (never below 0: a sender slightly ahead is taken as now), or with `age_from` "arrival" the
        time since it arrived; inf with no state. A state stamped further ahead of our clock than
        the clock check's bound is aged from its arrival: by its own stamp it would stay fresh, a
        day ahead for a day, after its sender has gone silent."""
        if self.state is None:
            return math.inf
        ahead = self.state.t - self.received_wall  # (inf where the arrival was not timed, as in tests of the rule)
        if age_from == "arrival" or (math.isfinite(ahead) and ahead > self.clock.bound_s):
            return now - self.received
        return max(0.0, now_wall - self.state.t)

    def kinematics(self, age_s: float) -> Seen | None:
        """The leader and its reference predicted `age_s` past its last state (constant velocity
        for the measurement, `vessel.model.prediction`; the reference along its Taylor series)."""
        s = self.state
        return None if s is None else self._seen(s, max(0.0, age_s))


def watch_slots(slots: Iterable[LeaderSlot], now: float, now_wall: float, rule: Freshness,
                alert: Callable[[str, str, str], None]) -> None:
    """Mark each leader stale or back at `now` (monotonic) and `now_wall` (synchronised), with
    `alert(level, code, text)` once per change, a clock offset over its bound once, and states on
    its key that are not of its stream (`leader.foreign`, at most every FOREIGN_ALERT_EVERY_S)."""
    for slot in slots:
        _watch_foreign(slot, now, alert)
        age = slot.age(now, now_wall, rule.age_from)
        over = age > rule.stale_after_s or not slot.alive
        if over:
            slot.fresh_since = None
        elif slot.fresh_since is None:
            slot.fresh_since = now
        # Hysteresis: stale at once, fresh *again* only after the age has stayed within the bound
        # for the hold (a lossy link flips the mode once per loss); a first state is fresh at once.
        stale = over or (slot.changed_at > -math.inf and slot.stale and slot.fresh_since is not None
                         and now - slot.fresh_since < rule.fresh_hold_s)
        was_over = slot.clock.over
        problem = slot.clock.problem()
        if problem and not was_over:
            alert("warning", "clock.offset", f"leader {slot.id}: {problem}")
        elif was_over and not slot.clock.over:
            alert("info", "clock.offset", f"leader {slot.id}: clock offset back within the bound")
        if stale == slot.stale:
            continue
        slot.stale = stale
        slot.changed_at = now
        if stale:
            detail = f": last state {age:.3f} s ago" if math.isfinite(age) else ""
            alert("warning", "leader.stale", f"leader {slot.id} stale{detail}")
        else:
            alert("info", "leader.back", f"leader {slot.id} back")  # after the hold


def _watch_foreign(slot: LeaderSlot, now: float, alert: Callable[[str, str, str], None]) -> None:
    """An alert when a window saw FOREIGN_ALERT_AFTER refused states not of the leader's stream."""
    count, since = slot.foreign_mark
    if since == -math.inf:  # the first look: the window starts now
        slot.foreign_mark = (slot.gate.foreign, now)
        return
    if now - since < FOREIGN_WINDOW_S:
        return
    seen = slot.gate.foreign - count
    slot.foreign_mark = (slot.gate.foreign, now)
    if seen >= FOREIGN_ALERT_AFTER and now - slot.foreign_told_at >= FOREIGN_ALERT_EVERY_S:
        slot.foreign_told_at = now
        alert("warning", "leader.foreign", f"leader {slot.id}: {seen} states in {now - since:.1f} s on its key that "
              "are not of its stream (another sender, or a replay) were refused")
