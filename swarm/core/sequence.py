"""Which states of one sender a receiver accepts: the epoch and sequence rule.

Every state carries its sender's epoch (a random 53-bit session number drawn at process start),
a sequence number counted within that epoch and the sender's time t. A receiver keeps, per sender,
the last state it accepted (the *anchor*) and when that arrived on its own monotonic clock.

A state S arriving at local time `now` *follows* a state P that arrived at `p_now` when

    S.epoch == P.epoch,
    1 <= S.seq - P.seq <= 2 (now - p_now) / period + SEQ_SLACK,
    -TIME_SLACK_S <= S.t - P.t <= (now - p_now) + TIME_SLACK_S,

that is: in the same session, newer, and no further ahead in sequence or in sender time than the
time that passed here allows (a sender publishes one state a period; the slack covers bursts, a
lockstep leader publishing ahead, lost states, and small clock steps).

The rule:
1. The first state of a sender is accepted (nothing to judge it against; lockstep needs it at once).
2. A state that follows the anchor is accepted and becomes the anchor.
3. Any other state (an older or replayed one, one from too far in the future, one of another epoch)
   is refused. It starts or extends a *candidate* track: up to CANDIDATES tracks are kept, each the
   newest of a run of states that follow one another. A state that follows a track's newest extends
   it; otherwise it starts a new track in place of the oldest.
4. A track of ADOPT_AFTER states is adopted (its newest accepted, and from then on the anchor) when
   the anchor has had no successor since the track's first state arrived, and none for ADOPT_AFTER -
   1 periods: the stream that was followed has stopped (a forger sending faster than the rate would
   otherwise fit its three states between two real ones). The receiver is handed the whole track
   (`SequenceGate.run`), so that the states refused on the way are not lost to it: in lockstep each
   one is awaited by its tick. A sender that restarts (new epoch, sequence from 1) is therefore
   followed again at its third state; one forged far-future state is refused outright if a sender is
   already anchored, and if it came first, the real stream takes over at its third state. A second
   stream running beside a live anchored one is never adopted: it is refused for as long as the
   anchor keeps moving. A sender whose clock steps by more than TIME_SLACK_S (a virtual machine
   paused and its clock set right, a time server's correction) keeps its epoch: its stepped states
   form a track that is adopted at its third state, and the receiver keeps what it had of the
   stream.
5. Where the receiver knows the sender's presence (its liveliness token, `presence`), a track of
   another epoch is adopted only if the token has gone since the anchor was accepted: a restart
   ends the old process, and its token with it, before the new one sends (at once on a clean stop
   or a dropped connection; within the lease, 10 s by default, when the link dies silently). While
   the token of the epoch followed stays, a stall of the real sender (a scheduler's pause of
   150 ms, three periods) is no opening for a second stream under another epoch.

Refused states that are not merely late ones of the followed stream (a late state is older in
both sequence and sender time; these are of another epoch, or not older in one of the two) are
counted as `foreign`: a restart makes ADOPT_AFTER - 1 of them, a second sender on the key makes
them all the time, and the node raises an alert on that (`swarm.core.leaders.watch_slots`).

Without authenticated links (a site's certificates and access rules), anyone who can publish on a
state key can still feed a stream of its own: once the real sender falls silent, or beside it by
copying its epoch and numbering its states ahead of the real ones (then the forger's states get
through, and the real ones are refused; the alert says so unless the forger also stamps its
states ahead in time, so that the real ones look merely late). This rule only makes sure that a
stray, replayed or single forged state cannot lock the real one out; only a site keeps other
senders off the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

SEQ_SLACK = 64  # states [-]: bursts, lockstep lead (20 ticks), runs of lost states
TIME_SLACK_S = 1.0  # sender-time allowance on top of the elapsed time [s]: clock steps, queueing
ADOPT_AFTER = 3  # states of a new track before it replaces a silent anchor
CANDIDATES = 4  # candidate tracks kept (a stray state cannot push out a real restart's track)


class Sequenced(Protocol):
    """What the rule reads of a state (`swarm.wire.codec.VesselState` has it)."""

    @property
    def epoch(self) -> int: ...

    @property
    def seq(self) -> int: ...

    @property
    def t(self) -> float: ...


@dataclass
class _Track:
    newest: Sequenced
    newest_at: float
    first_at: float
    count: int = 1
    states: list[Sequenced] = field(default_factory=list)  # the track's states, oldest first (ADOPT_AFTER at most)


def follows(state: Sequenced, arrived: float, previous: Sequenced, previous_arrived: float,
            period_s: float) -> bool:
    """Whether `state`, arriving at `arrived`, is a plausible successor of `previous`
    (see the module docstring; times on the receiver's monotonic clock [s])."""
    elapsed = max(0.0, arrived - previous_arrived)
    step = state.seq - previous.seq
    ahead_s = state.t - previous.t
    return (state.epoch == previous.epoch and 1 <= step <= 2.0 * elapsed / period_s + SEQ_SLACK
            and -TIME_SLACK_S <= ahead_s <= elapsed + TIME_SLACK_S)


@dataclass
class SequenceGate:
    """The rule of the module docstring for one sender. `offer` says whether a state is accepted;
    `adopted` is set when the last accepted state came from a newly adopted track, and `run` then
    holds that track's states, oldest first, the accepted one last (the caller drops what it kept
    of the old stream if the epoch changed, and takes the run's states as received)."""

    period_s: float
    anchor: Sequenced | None = None
    anchor_at: float = 0.0
    adopted: bool = False
    run: tuple[Sequenced, ...] = ()
    refused: int = 0
    foreign: int = 0  # refused states that are not late ones of the followed stream
    tracks: list[_Track] = field(default_factory=list)
    present: bool = False  # the sender's liveliness token is there (rule 5; False where nobody says)
    dropped: bool = False  # ... and it has gone since the anchor was accepted

    def presence(self, alive: bool) -> None:
        """The sender's liveliness token came (`alive`) or went (rule 5)."""
        self.present = alive
        self.dropped = self.dropped or not alive

    def offer(self, state: Sequenced, now: float) -> bool:
        self.adopted, self.run = False, ()
        if self.anchor is None or follows(state, now, self.anchor, self.anchor_at, self.period_s):
            self._accept(state, now)
            return True
        self.refused += 1
        # A late state of the same sender is older in both sequence and time; anything else is foreign.
        foreign = state.epoch != self.anchor.epoch or state.seq >= self.anchor.seq or state.t > self.anchor.t
        self.foreign += foreign
        track = next((x for x in self.tracks if follows(state, now, x.newest, x.newest_at, self.period_s)), None)
        if track is None:
            if len(self.tracks) >= CANDIDATES:
                self.tracks.remove(min(self.tracks, key=lambda x: x.newest_at))
            self.tracks.append(_Track(state, now, now, states=[state]))
            return False
        track.newest, track.newest_at, track.count = state, now, track.count + 1
        track.states = [*track.states[1 - ADOPT_AFTER:], state]
        if (track.count >= ADOPT_AFTER and self.anchor_at < track.first_at
                and now - self.anchor_at >= (ADOPT_AFTER - 1) * self.period_s
                and (state.epoch == self.anchor.epoch or not self.present or self.dropped)):
            self.run = tuple(track.states)
            self._accept(state, now)
            self.adopted = True
            self.refused -= 1  # it was counted above, but it is accepted
            self.foreign -= foreign
            return True
        return False

    def _accept(self, state: Sequenced, now: float) -> None:
        self.anchor, self.anchor_at = state, now
        self.tracks.clear()
        self.dropped = False  # rule 5 counts from the anchor
