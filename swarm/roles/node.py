"""The vessel node on Zenoh: a `NodeCore` (`swarm.core.node`) on a `ZenohBus`.

The bus declares subscribers on exactly the leaders' state keys (direct callbacks on zenoh's
thread that only hand the payload to the core; `follow` changes them when the formation is
repaired), one liveliness subscriber on the fleet's tokens (a repair needs to know which boats are
gone), subscribers on the formation's announcements, the traffic advisories and, in real time, the
fleet's telemetry (the hulls of the boats it does not follow, `swarm.core.neighbours`), the node's
command queryable, its three publishers and its own token. Alerts are put with congestion control
BLOCK, so that they are not dropped under load.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from formation_config.model import Formation
from swarm.core.boat import Hardware
from swarm.core.bus import NodeSink
from swarm.core.control import ControlOptions
from swarm.core.leaders import Freshness, LeaderSlot
from swarm.core.node import NodeCore, NodeCounters
from swarm.core.waiting import Waiting
from swarm.runtime.session import Declared, direct, state_publisher, tokens_seen, wait_for_tokens
from swarm.wire import keys

PRESENT_WAIT_S = 2.0  # how long a rejoining node waits to hear each node of the fleet [s]

__all__ = ["LeaderSlot", "NodeCounters", "VesselNode", "ZenohBus"]


class ZenohBus:
    """The bus of one vessel on a Zenoh session (`lockstep`: set before `open`, see `state_publisher`)."""

    lockstep = False

    def __init__(self, session: zenoh.Session, fleet: str, vessel_id: str) -> None:
        self.session = session
        self.fleet = fleet
        self.vessel_id = vessel_id
        self.subscribed_keys: list[str] = []
        self._declared = Declared()  # undeclared together at the end
        self._states: dict[str, Any] = {}  # leader id -> its state subscriber
        self._sink: NodeSink | None = None
        self._pub_state: Any = None
        self._pub_telemetry: Any = None
        self._pub_alert: Any = None

    def open(self, sink: NodeSink) -> None:
        s, f, me = self.session, self.fleet, self.vessel_id
        self._sink = sink
        self.follow(sink.leader_ids)

        def on_alive(sample: zenoh.Sample) -> None:
            node = keys.id_from_key(str(sample.key_expr))
            if node is not None:
                sink.on_alive(node, sample.kind == zenoh.SampleKind.PUT)

        def on_command(query: zenoh.Query) -> None:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            query.reply(keys.cmd(f, me), sink.on_command(payload))

        self._declared.add(s.liveliness().declare_subscriber(keys.all_alive(f), on_alive, history=True))
        self._declared.add(s.declare_subscriber(keys.formation(f), direct(
            lambda sample: sink.on_formation(sample.payload.to_bytes()))))
        self._declared.add(s.declare_subscriber(keys.traffic(f), direct(
            lambda sample: sink.on_traffic(sample.payload.to_bytes()))))
        if not self.lockstep:  # the boats it does not follow (swarm.core.neighbours); the world's rule in lockstep
            self._declared.add(s.declare_subscriber(keys.all_telemetry(f), direct(self._on_telemetry_for(sink))))
            # ... and the craft about (in lockstep, the scenario's scripted ones, `swarm vessel run --contacts`)
            self._declared.add(s.declare_subscriber(keys.all_contacts(f), direct(
                lambda sample: sink.on_contact(sample.payload.to_bytes()))))
        self._declared.add(s.declare_queryable(keys.cmd(f, me), on_command))
        self._pub_state = self._declared.add(state_publisher(s, keys.state(f, me), self.lockstep))
        self._pub_telemetry = self._declared.add(s.declare_publisher(keys.telemetry(f, me)))
        self._pub_alert = self._declared.add(s.declare_publisher(keys.alert(f, me),
                                                                 congestion_control=zenoh.CongestionControl.BLOCK))
        self._declared.add(s.liveliness().declare_token(keys.alive(f, me)))

    def follow(self, leader_ids: tuple[str, ...]) -> None:
        assert self._sink is not None, "open the bus first"
        for leader in [x for x in self._states if x not in leader_ids]:
            with contextlib.suppress(zenoh.ZError):
                self._states.pop(leader).undeclare()
        for leader in leader_ids:
            if leader not in self._states:
                # Direct callbacks (on zenoh's thread): they only hand over the bytes, and save a thread hop.
                self._states[leader] = self.session.declare_subscriber(
                    keys.state(self.fleet, leader), direct(self._on_state_for(self._sink, leader)))
        self.subscribed_keys = [keys.state(self.fleet, x) for x in self._states]

    @staticmethod
    def _on_state_for(sink: NodeSink, leader: str) -> Callable[[zenoh.Sample], None]:
        def on_state(sample: zenoh.Sample) -> None:
            sink.on_state(leader, sample.payload.to_bytes())

        return on_state

    @staticmethod
    def _on_telemetry_for(sink: NodeSink) -> Callable[[zenoh.Sample], None]:
        def on_telemetry(sample: zenoh.Sample) -> None:
            node = keys.id_from_key(str(sample.key_expr))
            if node is not None:
                sink.on_telemetry(node, sample.payload.to_bytes())

        return on_telemetry

    def put_state(self, payload: bytes) -> None:
        self._pub_state.put(payload)

    def put_telemetry(self, payload: bytes) -> None:
        self._pub_telemetry.put(payload)

    def put_alert(self, payload: bytes) -> None:
        with contextlib.suppress(zenoh.ZError):
            self._pub_alert.put(payload)

    def present_ids(self, expect: tuple[str, ...] = ()) -> set[str]:
        # Each token is waited for (a session just opened hears them one by one); one that has not come
        # within PRESENT_WAIT_S is absent.
        seen = tokens_seen(self.session, [keys.alive(self.fleet, x) for x in expect], threading.Event(),
                           PRESENT_WAIT_S)
        return {x for x in (keys.id_from_key(k) for k in seen) if x}

    def wait_for(self, node_ids: list[str], stop: threading.Event) -> bool:
        return wait_for_tokens(self.session, [keys.alive(self.fleet, x) for x in node_ids], stop)

    def links(self) -> int | None:
        info = self.session.info
        return len(list(info.routers_zid())) + len(list(info.peers_zid()))

    def close(self) -> None:
        with Declared() as states:  # the leaders' subscribers first, then the rest (already gone with a closed session)
            for sub in self._states.values():
                states.add(sub)
        self._states.clear()
        self._declared.close()


class VesselNode(NodeCore):
    """One follower on Zenoh: the node core on a `ZenohBus`. `clock` is monotonic seconds."""

    def __init__(self, session: zenoh.Session, formation: Formation, vessel_id: str, hardware: Hardware,
                 clock: Callable[[], float] = time.monotonic, auto_start: bool = False,
                 control: ControlOptions = ControlOptions(),
                 freshness: Freshness | None = None, rejoin: bool = False) -> None:
        self.zenoh_bus = ZenohBus(session, formation.fleet, vessel_id)
        super().__init__(formation, vessel_id, hardware, self.zenoh_bus, clock, auto_start, control,
                         freshness=freshness, rejoin=rejoin)
        self.waiting = Waiting(vessel_id, lambda line: print(line, file=sys.stderr, flush=True))

    @property
    def subscribed_keys(self) -> list[str]:
        return self.zenoh_bus.subscribed_keys
