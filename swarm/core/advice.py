"""The traffic advisories at a vessel node (`swarm.core.traffic`): decoded as they arrive, the ones
naming this vessel kept in its book.

In real time the key has a budget (`swarm.core.flood`: beyond a few times the sampling rate a
payload is dropped undecoded, told as `input.flood`), and an advisory is checked against the node's
own view before it is taken (`implausible`): without a site anyone can put on the key, and 570
forged advisories once sent three boats to rejoin and failsafe "giving way to L1", a virtual leader.

In real time the supervisor's advisories are acted on from the tick after they arrive. In a lockstep
simulation the world sends one `Traffic` message on each sampling tick j (every `every` ticks),
named by it; the node computes tick j + 1 only once that message is in (`ready`), and takes an
advisory's time from its tick, so that the node acts on it at the tick the in-process engine does.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace

from swarm.core.fleet_watch import CraftLookout
from swarm.core.flood import TRAFFIC_RATE_X, Budget
from swarm.core.traffic import HORIZON_S, NEAR_M, RELEASE_MARGIN_M, TrafficBook, closest_approach
from swarm.wire import codec
from swarm.wire.messages import Advisory
from vessel.control.giveway import Keep
from vessel.model.dynamics import HullState


class TrafficInbox:
    def __init__(self, vessel_id: str, period_s: float, every: int, wake: Callable[[], None] = lambda: None,
                 refused: Callable[[str], None] = lambda reason: None,
                 flooded: Callable[[str], None] = lambda reason: None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.vessel_id = vessel_id
        self.period_s = period_s
        self.every = every
        self.wake = wake
        self.book = TrafficBook()
        self.rejected = 0
        self.refused = refused  # told why of each payload, or advisory, dropped
        self.flooded = flooded  # ... and of each payload dropped undecoded beyond the key's budget
        self.clock = clock
        self.budget = Budget.of(TRAFFIC_RATE_X / (period_s * every))  # real time: a look before decoding
        self.vessels: frozenset[str] | None = None  # who may be named to keep clear of (None: not checked)
        self.separation_m = 0.0
        self.lockstep = False  # times from ticks (a lockstep simulation)
        self.lockstep_from: int | None = None  # lockstep: the first tick this node computed
        self._heard_tick = -1  # the newest lockstep tick whose message is in
        self._lock = threading.Lock()
        self._new: list[Advisory] = []
        self.craft = CraftLookout(self._craft_rejected)  # other craft so near that this boat keeps clear of them itself

    def _craft_rejected(self) -> None:
        self.rejected += 1

    def on_payload(self, payload: bytes) -> None:
        """From the transport's thread: decoded and stored; the node woken when a lockstep tick is in."""
        if not self.lockstep and not self.budget.take(self.clock()):
            self.rejected += 1
            self.flooded("beyond the key's budget, dropped undecoded")
            return
        try:
            msg = codec.decode(payload, "Y")
        except codec.WireError as exc:
            self.rejected += 1
            self.refused(str(exc))
            return
        assert isinstance(msg, codec.Traffic)
        mine = [a for a in msg.advisories if a.give_way == self.vessel_id]
        with self._lock:
            self._new += mine
            if msg.tick is not None:
                self._heard_tick = max(self._heard_tick, msg.tick)
        if msg.tick is not None:
            self.wake()

    def ready(self, k: int) -> bool:
        """Whether lockstep tick k may be computed: the message of the sampling tick before it is in
        (always, in real time, and for the ticks before this node's first)."""
        j = k - 1
        if self.lockstep_from is None or j < self.lockstep_from or j % self.every != 0:
            return True
        return self._heard_tick >= j

    def take(self, now: float, own: HullState | None = None) -> tuple[Keep, ...]:
        """The boats to give way to at `now` (the fleet's clock; in lockstep the tick's time, and an
        advisory's time its tick's), this vessel's hull being `own`. In real time an advisory the
        node's own view contradicts is refused and told (`implausible`). With them, the craft so
        near that this boat keeps clear of them itself (`craft`)."""
        with self._lock:
            new, self._new = self._new, []
        for a in new:
            why = "" if self.lockstep else implausible(a, own, now, self.vessel_id, self.vessels, self.separation_m)
            if why:
                self.rejected += 1
                self.refused(why)
                continue
            self.book.offer(replace(a, t=a.seq * self.period_s) if self.lockstep else a)
        current = self.book.current(now)
        craft = () if own is None else self.craft.keeps(now, now, self.lockstep, own, self.separation_m)
        return (*current, *craft) if craft else current


SLACK_M = 3.0  # what the node's own look may differ from the adviser's: a second of two boats' motion [m]


def implausible(a: Advisory, own: HullState | None, now: float, me: str, vessels: frozenset[str] | None,
                separation_m: float) -> str:
    """Why advisory `a` naming vessel `me` cannot be right, as `me` sees it at `now` with its own
    hull `own`; "" when it may be. A boat is never told to keep clear of itself or of a virtual
    leader (a point of the plan), and a pair whose closest approach, by `me`'s own hull and the
    other carried on to now, is far beyond the separation (with the advisory's room and the
    hysteresis, `SLACK_M` more) is not a conflict: without a site anyone can put advisories."""
    if a.stand_on == me or (vessels is not None and a.stand_on not in vessels):
        return f"an advisory for {me} to keep clear of {a.stand_on!r}, which is no other vessel of the formation"
    if own is None:
        return ""
    there = a.kinematics(now)
    s = a.state
    cpa, _ = closest_approach(own, HullState(there.x, there.y, s.theta, s.u, s.v, s.r), HORIZON_S)
    far = separation_m + a.extra_m + NEAR_M + RELEASE_MARGIN_M + SLACK_M
    if cpa > far:
        return f"an advisory for {me} to keep clear of {a.stand_on}, {cpa:.1f} m off at its closest (over {far:.1f} m)"
    return ""
