"""The supervisor on Zenoh: a `SupervisorCore` (`swarm.core.supervision`) on a `ZenohSupervisorBus`.

The bus declares, on swarm/<fleet>/...: the alert publisher (vessel/supervisor/alert) and the
traffic advisories' (traffic), both with congestion control BLOCK, so that they are not dropped
under load; the queryables of the formation, of apply requests (answered off zenoh's thread,
`swarm.roles.versions.ApplyChecker`), of the status and of the supervisor's command key; direct
subscribers (on zenoh's thread: they only hand the bytes to the core) on every node's state or, in
lockstep, the world's truth, and on every vessel's telemetry; a liveliness subscriber on the fleet's
tokens and the supervisor's own token. Then it puts the formation.

The supervisor samples the fleet's states rather than taking each one (`sampling`: zenoh drops the
rest as they arrive, before any Python runs): at most the formation's `telemetry_hz` per node. In
lockstep (`--clock lockstep`) it takes the world's truth instead, sampled the same way, where each
node's state cost a delivery a tick even when zenoh dropped it (a virtual leader, whose state
depends on time alone, then has none); and it samples the vessels' telemetry too.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from typing import Any

import zenoh

from formation_config.model import Formation
from swarm.core.supervision import SupervisorCore
from swarm.core.supervisor_bus import SupervisorSink
from swarm.roles.versions import ApplyChecker
from swarm.runtime.session import Declared, direct
from swarm.wire import keys
from swarm.wire.keys import SUPERVISOR_ID

BLOCK = zenoh.CongestionControl.BLOCK


def sampling(formation: Formation, hz: float | None = None, lockstep: bool = False) -> dict[str, Any]:
    """The zenoh settings of an observer that takes at most `hz` states a second of each node (default
    the formation's telemetry rate): one ingress downsampling rule per node's state key; in lockstep
    one on the world's truth and one per vessel's telemetry key (telemetry of the telemetry's ticks
    comes as fast as the run goes, thousands a second; in real time it comes at that rate already,
    and a mode change's extra one must not be dropped)."""
    rate, fleet = formation.telemetry_hz if hz is None else hz, formation.fleet
    rules = [{"key_expr": keys.state(fleet, x), "freq": rate} for x in formation.node_ids()]
    if lockstep:
        rules = [{"key_expr": keys.world_truth(fleet), "freq": rate}]
        rules += [{"key_expr": keys.telemetry(fleet, v.id), "freq": rate} for v in formation.vessels]
    return {"downsampling": [{"flows": ["ingress"], "messages": ["put"], "rules": rules}]}


class ZenohSupervisorBus:
    """The supervisor's bus on a Zenoh session (see the module docstring)."""

    def __init__(self, session: zenoh.Session, fleet: str) -> None:
        self.session = session
        self.fleet = fleet
        self._declared = Declared()  # undeclared together at the end
        self._sink: SupervisorSink | None = None
        self._pub_alert: Any = None
        self._pub_traffic: Any = None
        self.checker = ApplyChecker(keys.formation_apply(fleet), self._apply)  # off zenoh's thread

    def _apply(self, payload: bytes) -> bytes:
        assert self._sink is not None, "open the bus first"
        return self._sink.on_apply(payload)

    def open(self, sink: SupervisorSink) -> None:
        s, f, add = self.session, self.fleet, self._declared.add
        self._sink = sink
        self._pub_alert = add(s.declare_publisher(keys.alert(f, SUPERVISOR_ID), congestion_control=BLOCK))
        self._pub_traffic = add(s.declare_publisher(keys.traffic(f), congestion_control=BLOCK))

        def on_command(query: zenoh.Query) -> None:
            answer = sink.on_command(query.payload.to_bytes() if query.payload is not None else b"")
            if answer is not None:
                query.reply(keys.cmd(f, SUPERVISOR_ID), answer)

        def on_alive(sample: zenoh.Sample) -> None:
            node = keys.id_from_key(str(sample.key_expr))
            if node is not None:
                sink.on_alive(node, sample.kind == zenoh.SampleKind.PUT)

        add(s.declare_queryable(keys.formation(f), lambda query: query.reply(keys.formation(f),
                                                                             sink.formation_payload())))
        add(s.declare_queryable(keys.formation_apply(f), self.checker.on_query))
        add(s.declare_queryable(keys.status(f), lambda query: query.reply(keys.status(f), sink.status_payload())))
        add(s.declare_queryable(keys.cmd(f, SUPERVISOR_ID), on_command))
        # Direct callbacks: they hand the bytes over, nothing more (no Python thread per message).
        if sink.lockstep:
            add(s.declare_subscriber(keys.world_truth(f), direct(
                lambda sample: sink.on_truth(sample.payload.to_bytes()))))
        else:
            add(s.declare_subscriber(keys.all_states(f), direct(
                lambda sample: sink.on_state(str(sample.key_expr), sample.payload.to_bytes()))))
        add(s.declare_subscriber(keys.all_telemetry(f), direct(
            lambda sample: sink.on_telemetry(str(sample.key_expr), sample.payload.to_bytes()))))
        add(s.liveliness().declare_subscriber(keys.all_alive(f), on_alive, history=True))
        add(s.liveliness().declare_token(keys.alive(f, SUPERVISOR_ID)))
        s.put(keys.formation(f), sink.formation_payload(), congestion_control=BLOCK)

    def put_alert(self, payload: bytes) -> None:
        with contextlib.suppress(zenoh.ZError):
            self._pub_alert.put(payload)

    def put_traffic(self, payload: bytes) -> None:
        with contextlib.suppress(zenoh.ZError):
            self._pub_traffic.put(payload)

    def put_formation(self, payload: bytes) -> None:
        with contextlib.suppress(zenoh.ZError):
            self.session.put(keys.formation(self.fleet), payload, congestion_control=BLOCK)

    def close(self) -> None:
        self.checker.close()
        self._declared.close()


class Supervisor(SupervisorCore):
    """The supervisor on Zenoh: the supervisor core on a `ZenohSupervisorBus`. `clock` is monotonic seconds."""

    def __init__(self, session: zenoh.Session, formation: Formation, formation_text: str,
                 stale_periods: float | None = None, clock: Callable[[], float] = time.monotonic,
                 wall_clock: Callable[[], float] = time.time, traffic_advice: bool = True,
                 lockstep: bool = False) -> None:
        self.zenoh_bus = ZenohSupervisorBus(session, formation.fleet)
        super().__init__(formation, formation_text, self.zenoh_bus, stale_periods, clock, wall_clock,
                         traffic_advice, lockstep)

    @property
    def checker(self) -> ApplyChecker:
        """Where apply requests wait for their check (`swarm.roles.versions.ApplyChecker`)."""
        return self.zenoh_bus.checker
