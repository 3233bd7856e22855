"""The supervisor core's seam to the network, as `swarm.core.bus` is the node core's.

A supervisor bus carries bytes; the core (`swarm.core.supervision`) encodes and decodes them with
`swarm.wire.codec`. When opened, it subscribes to every node's state (in lockstep, to the world's
truth instead), to every vessel's telemetry and to the fleet's presence, and routes them to
`SupervisorSink.on_state` / `on_truth` / `on_telemetry` / `on_alive`; it answers the formation and
status queries with what the sink holds then, the supervisor's command key with what `on_command`
returns (nothing where it returns None), and apply requests with what `on_apply` returns, off the
transport's thread (a check takes up to seconds). It declares the supervisor present and puts the
formation last, so that the version in force is out before anything else. `put_alert`,
`put_traffic` and `put_formation` publish; an alert, an advisory and an announcement are delivered
reliably.

`LoopbackSupervisorBus` is the test double: what is put is kept in lists, and a test delivers
states, telemetry, presence and requests by calling it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from swarm.wire import keys


class SupervisorSink(Protocol):
    """What a supervisor bus calls on the supervisor (from any thread; the state, truth, telemetry
    and presence calls only decode and store)."""

    @property
    def lockstep(self) -> bool:
        """Whether the vessels' states come from the world's truth (`on_truth`) rather than their keys."""

    def on_state(self, key: str, payload: bytes) -> None:
        """A state put on `key` (one node's state key)."""

    def on_truth(self, payload: bytes) -> None:
        """Lockstep: the world's truth of one tick."""

    def on_telemetry(self, key: str, payload: bytes) -> None:
        """A telemetry message put on `key` (one vessel's telemetry key)."""

    def on_alive(self, node: str, alive: bool) -> None: ...

    def on_command(self, payload: bytes) -> bytes | None:
        """The ack of a command for the supervisor; None for a command it does not take (no answer)."""

    def on_apply(self, payload: bytes) -> bytes:
        """The verdict on an apply request (slow: never called on the transport's own thread)."""

    def formation_payload(self) -> bytes:
        """The version in force, encoded, as served to a late joiner."""

    def status_payload(self) -> bytes:
        """The status of the fleet (JSON), as `swarm status` reads it."""


class SupervisorBus(Protocol):
    def open(self, sink: SupervisorSink) -> None:
        """Subscribe, serve the queries and the command key, declare the supervisor present, put the formation."""

    def put_alert(self, payload: bytes) -> None: ...

    def put_traffic(self, payload: bytes) -> None: ...

    def put_formation(self, payload: bytes) -> None:
        """Announce a version (a repair, or one applied)."""

    def close(self) -> None:
        """Undeclare everything (the supervisor is gone)."""


@dataclass
class LoopbackSupervisorBus:
    """A supervisor bus inside the process: puts are appended to lists, deliveries are method calls."""

    fleet: str
    alerts: list[bytes] = field(default_factory=list)
    traffic: list[bytes] = field(default_factory=list)
    formations: list[bytes] = field(default_factory=list)
    sink: SupervisorSink | None = None
    closed: bool = False

    def open(self, sink: SupervisorSink) -> None:
        self.sink = sink
        self.formations.append(sink.formation_payload())

    def put_alert(self, payload: bytes) -> None:
        self.alerts.append(payload)

    def put_traffic(self, payload: bytes) -> None:
        self.traffic.append(payload)

    def put_formation(self, payload: bytes) -> None:
        self.formations.append(payload)

    def close(self) -> None:
        self.closed = True

    # --- the network's side ---------------------------------------------------------------------

    def _opened(self) -> SupervisorSink:
        assert self.sink is not None, "open the bus first"
        return self.sink

    def deliver_state(self, node: str, payload: bytes) -> None:
        """A state on `node`'s state key (in real time; in lockstep the supervisor takes the truth)."""
        sink = self._opened()
        if not sink.lockstep:
            sink.on_state(keys.state(self.fleet, node), payload)

    def deliver_truth(self, payload: bytes) -> None:
        """The lockstep world's truth of one tick."""
        sink = self._opened()
        if sink.lockstep:
            sink.on_truth(payload)

    def deliver_telemetry(self, node: str, payload: bytes) -> None:
        self._opened().on_telemetry(keys.telemetry(self.fleet, node), payload)

    def set_alive(self, node: str, alive: bool) -> None:
        self._opened().on_alive(node, alive)

    def command(self, payload: bytes) -> bytes | None:
        """An operator's command to the supervisor; the encoded ack, or None where it gives none."""
        return self._opened().on_command(payload)

    def apply(self, payload: bytes) -> bytes:
        """An operator's apply request; the verdict (on the caller's thread here)."""
        return self._opened().on_apply(payload)

    def query_formation(self) -> bytes:
        return self._opened().formation_payload()

    def query_status(self) -> bytes:
        return self._opened().status_payload()
