"""The supervisor's traffic advisories at a vessel node: taken from the transport as they arrive,
decoded in the tick, the ones naming this vessel kept (`swarm.core.traffic.TrafficBook`)."""

from __future__ import annotations

from collections import deque
from dataclasses import replace

from swarm import codec
from swarm.core.traffic import TrafficBook
from vessel.model.geometry import PointKinematics

INBOX_KEPT = 64  # advisories waiting for a tick; older ones are dropped (a newer one says more)


class TrafficInbox:
    def __init__(self, vessel_id: str, period_s: float) -> None:
        self.vessel_id = vessel_id
        self.period_s = period_s
        self.book = TrafficBook()
        self.rejected = 0
        self._inbox: deque[bytes] = deque(maxlen=INBOX_KEPT)

    def on_payload(self, payload: bytes) -> None:
        """From the transport's thread: stored only."""
        self._inbox.append(payload)

    def take(self, now: float, lockstep: bool) -> tuple[tuple[str, PointKinematics], ...]:
        """The boats to give way to at `now` (the fleet's clock; in lockstep the tick's time, and an
        advisory's time is its stand-on state's tick)."""
        while self._inbox:
            try:
                msg = codec.decode(self._inbox.popleft(), "Y")
            except codec.WireError:
                self.rejected += 1
                continue
            assert isinstance(msg, codec.Traffic)
            for a in msg.advisories:
                if a.give_way == self.vessel_id:
                    self.book.offer(replace(a, t=a.seq * self.period_s) if lockstep else a)
        return self.book.current(now)
