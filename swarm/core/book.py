"""A node's book of its leaders: whom it listens to, what it takes from them, and when they go stale.

The book holds a `LeaderSlot` (`swarm.core.leaders`) for each leader of the node's relation and for
each one a repair will give it (subscribed ahead, so that the switch finds their states in). The
active slots, the relation's in its order, are the ones a tick waits for, measures from and keeps
clear of (those that are boats). A state payload is looked at before it is decoded (its head bytes:
`swarm.core.flood`), decoded and checked, refused when stamped beyond the clock bound ahead of the
node's clock (real time), and offered to its slot, whose sequence rule takes it or not
(`swarm.core.sequence`); each drop is told through the node's rejections or floods.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Container

from formation_config.model import Formation
from swarm.core.flood import StateGate
from swarm.core.leaders import Freshness, LeaderSlot, Seen, watch_slots
from swarm.core.rejections import Rejections
from swarm.core.sequence import SequenceGate
from swarm.wire import codec, keys

# How far past the staleness bound the loop wakes to look (so that the age is over the bound).
STALE_SLACK_S = 0.001


class LeaderBook:
    """The leaders of one node (see the module docstring), for the node's `formation` as launched."""

    def __init__(self, formation: Formation, period: float, freshness: Freshness, rejections: Rejections,
                 floods: Rejections) -> None:
        self.formation = formation
        self.period = period
        self.freshness = freshness
        self.rejections = rejections  # undecodable or refused states, told by key (`input.rejected`)
        self.floods = floods  # ... and those dropped undecoded beyond a key's budget (`input.flood`)
        self.slots: dict[str, LeaderSlot] = {}  # every leader listened to
        self.ids: tuple[str, ...] = ()
        self.active: tuple[LeaderSlot, ...] = ()  # the relation's, in its order
        self.boats: tuple[bool, ...] = ()  # which of the active ones are boats (a virtual leader is a point)

    def want(self, relation: tuple[str, ...], ahead: tuple[str, ...], feedback: float, lost: Container[str]) -> bool:
        """Slots for exactly the relation's leaders and `ahead` (those that stay keep theirs); True
        when the ids listened to changed (the bus follows them then)."""
        wanted = tuple(dict.fromkeys((*relation, *ahead)))
        f = self.formation
        self.slots = {x: self.slots.get(x) or LeaderSlot(x, d_m=f.control_distance(x), feedback=feedback,
                                                         gate=SequenceGate(self.period), flood=StateGate(self.period),
                                                         key=keys.state(f.fleet, x), alive=x not in lost)
                      for x in wanted}
        changed = wanted != self.ids
        self.ids = wanted
        return changed

    def activate(self, relation: tuple[str, ...]) -> None:
        """The relation's leaders become the ones ticks wait for, measure from and give way to."""
        self.active = tuple(self.slots[x] for x in relation)
        boats = {v.id for v in self.formation.vessels}
        self.boats = tuple(s.id in boats for s in self.active)

    def receive(self, leader: str, payload: bytes, now: float, wall: float, lockstep: bool) -> bool:
        """A state payload on `leader`'s key at `now` (monotonic) and `wall` (the fleet's clock):
        whether its slot took it. Never raises: whatever the payload, it is dropped and told."""
        slot = self.slots.get(leader)
        if slot is None:
            return False
        why = "" if lockstep else slot.flood.admit(payload, now)  # a look before decoding (swarm.core.flood)
        if why:
            if why == "flood":
                self.floods.note(slot.key, "beyond the key's budget, dropped undecoded")
            else:  # one the sequence rule would refuse
                slot.gate.refused += 1
                slot.gate.foreign += why == "foreign"
            return False
        try:
            msg = codec.decode(payload, "S", leader)
        except Exception as exc:  # WireError and anything else: never let it escape into the transport
            self.rejections.note(slot.key, str(exc))
            return False
        assert isinstance(msg, codec.VesselState)
        if msg.t - wall > slot.clock.bound_s and not lockstep:  # forged, or a clock badly off
            self.rejections.note(slot.key, f"stamped {msg.t - wall:.3g} s ahead of this node's clock "
                                           f"(bound {slot.clock.bound_s:g} s)")
            return False
        if not slot.offer(msg, now, wall):  # old, replayed, too far ahead, or of another epoch
            return False
        slot.flood.accepted(payload, msg.seq, msg.t, now)
        return True

    def presence(self, node: str, alive: bool) -> bool:
        """A liveliness change; True when `node` is a leader listened to."""
        slot = self.slots.get(node)
        if slot is None:
            return False
        slot.alive = alive
        slot.gate.presence(alive)  # no takeover under another epoch while its token stays
        return True

    def stale_deadline(self, now: float, now_wall: float) -> float:
        """When the first fresh active leader goes stale if nothing arrives (just past the bound)."""
        bound = self.freshness.stale_after_s
        fresh = [now + bound - slot.age(now, now_wall, self.freshness.age_from) + STALE_SLACK_S
                 for slot in self.active if not slot.stale]
        return min(fresh, default=math.inf)

    def watch(self, now: float, now_wall: float, alert: Callable[[str, str, str], None]) -> None:
        """Mark the active leaders stale or back."""
        watch_slots(self.active, now, now_wall, self.freshness, alert)

    def seen(self, now: float, now_wall: float) -> tuple[tuple[Seen | None, ...], dict[str, float]]:
        """Each active leader as its relation sees it now (None where stale), and each one's age."""
        seen: list[Seen | None] = []
        ages: dict[str, float] = {}
        for slot in self.active:
            age = slot.age(now, now_wall, self.freshness.age_from)
            ages[slot.id] = age if math.isfinite(age) else math.nan
            seen.append(None if slot.stale else slot.kinematics(age))
        return tuple(seen), ages

    def ready(self, k: int) -> bool:
        """Lockstep: every active leader's state of tick k is in (one whose process is gone is not
        waited for: it is lost)."""
        return all(k in s.by_seq or not s.alive for s in self.active)
