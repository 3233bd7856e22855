"""The traffic advisories at a vessel node (`swarm.core.traffic`): decoded as they arrive, the ones
naming this vessel kept in its book.

In real time the supervisor's advisories are acted on from the tick after they arrive. In a lockstep
simulation the world sends one `Traffic` message on each sampling tick j (every `every` ticks),
named by it; the node computes tick j + 1 only once that message is in (`ready`), and takes an
advisory's time from its tick, so that the node acts on it at the tick the in-process engine does.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import replace

from swarm import codec
from swarm.core.traffic import Advisory, TrafficBook
from vessel.control.giveway import Keep


class TrafficInbox:
    def __init__(self, vessel_id: str, period_s: float, every: int, wake: Callable[[], None] = lambda: None,
                 refused: Callable[[str], None] = lambda reason: None) -> None:
        self.vessel_id = vessel_id
        self.period_s = period_s
        self.every = every
        self.wake = wake
        self.book = TrafficBook()
        self.rejected = 0
        self.refused = refused  # told why of each payload dropped undecoded
        self.lockstep = False  # times from ticks (a lockstep simulation)
        self.lockstep_from: int | None = None  # lockstep: the first tick this node computed
        self._heard_tick = -1  # the newest lockstep tick whose message is in
        self._lock = threading.Lock()
        self._new: list[Advisory] = []

    def on_payload(self, payload: bytes) -> None:
        """From the transport's thread: decoded and stored; the node woken when a lockstep tick is in."""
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

    def take(self, now: float) -> tuple[Keep, ...]:
        """The boats to give way to at `now` (the fleet's clock; in lockstep the tick's time, and an
        advisory's time its tick's)."""
        with self._lock:
            new, self._new = self._new, []
        for a in new:
            self.book.offer(replace(a, t=a.seq * self.period_s) if self.lockstep else a)
        return self.book.current(now)
