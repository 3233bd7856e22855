"""What the world process (`sim_harness.world`) declares on its session, and what comes in to it.

Out: each vessel's navigation (sim/<id>/nav), the clock (sim/clock), the world's truth, its alerts
and, in lockstep, the traffic advisories. In: the vessels' acts by tick, their telemetry by
sequence number (real time only), and which nodes are alive (their liveliness tokens). The
callbacks run on zenoh's thread: they only decode, store and wake the world's loop (`changed`);
an act wakes it only once the tick the loop waits for (`need`) is complete.
"""

from __future__ import annotations

import threading

import zenoh

from swarm.runtime.session import Declared, direct
from swarm.wire import codec, keys

WORLD_ID = "world"


class WorldBus:
    def __init__(self, session: zenoh.Session, fleet: str, vessels: list[str], telemetry: bool) -> None:
        """Declare everything on `session` for `fleet`'s `vessels`; with `telemetry`, take the
        vessels' telemetry too. Undeclared together by `close`."""
        self.acts: dict[int, dict[str, codec.Act]] = {}
        self.telemetry: dict[int, dict[str, codec.Telemetry]] = {}
        self.alive: set[str] = set()
        self.changed = threading.Event()
        self.need: tuple[int, int] = (-1, 0)  # (tick, acts): the world's loop waits for that many acts of that tick
        self.rejected = 0  # payloads that were not valid messages
        self._declared = Declared()
        s, f = session, fleet
        block = zenoh.CongestionControl.BLOCK
        self.nav = {vid: s.declare_publisher(keys.sim_nav(f, vid), congestion_control=block) for vid in vessels}
        self.clock = s.declare_publisher(keys.sim_clock(f), congestion_control=block)
        self.truth = s.declare_publisher(keys.world_truth(f), congestion_control=block)
        self.alerts = s.declare_publisher(keys.alert(f, WORLD_ID))
        self.traffic = s.declare_publisher(keys.traffic(f), congestion_control=block)
        for item in (*self.nav.values(), self.clock, self.alerts, self.truth, self.traffic):
            self._declared.add(item)
        self._declared.add(s.declare_subscriber(keys.all_sim_act(f), direct(self._on_act)))
        if telemetry:  # leader ages, and the records of a boat whose acts carry none
            self._declared.add(s.declare_subscriber(keys.all_telemetry(f), direct(self._on_telemetry)))
        self._declared.add(s.liveliness().declare_subscriber(keys.all_alive(f), self._on_alive, history=True))
        self._declared.add(s.liveliness().declare_token(keys.alive(f, WORLD_ID)))

    def close(self) -> None:
        self._declared.close()

    def _on_act(self, sample: zenoh.Sample) -> None:
        parts = str(sample.key_expr).split("/")
        try:
            msg = codec.decode(sample.payload.to_bytes(), "X", parts[3] if len(parts) > 3 else None)
        except codec.WireError:
            self.rejected += 1
            return
        assert isinstance(msg, codec.Act)
        got = self.acts.setdefault(msg.tick, {})
        got[msg.id] = msg
        tick, count = self.need
        if msg.tick == tick and len(got) >= count:  # wake the loop once, when its tick is complete
            self.changed.set()

    def _on_telemetry(self, sample: zenoh.Sample) -> None:
        try:
            msg = codec.decode(sample.payload.to_bytes(), "T", keys.id_from_key(str(sample.key_expr)))
        except codec.WireError:
            self.rejected += 1
            return
        assert isinstance(msg, codec.Telemetry)
        self.telemetry.setdefault(msg.seq, {})[msg.id] = msg
        self.changed.set()

    def _on_alive(self, sample: zenoh.Sample) -> None:
        node = keys.id_from_key(str(sample.key_expr))
        if node is not None:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(node)
            else:
                self.alive.discard(node)
            self.changed.set()
