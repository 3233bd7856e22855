"""The node core's seam to the network: encoded payloads out, leader states, presence and commands in.

A bus carries bytes; the core encodes and decodes them (`swarm.wire.codec`), so that every transport
delivers exactly the same messages. When opened, a bus subscribes to the states of the core's
leaders only (`follow` changes them when the formation is repaired) and to the presence of every
node of the fleet, to the formation's announcements, to the traffic advisories and (in real time)
to every vessel's telemetry, whose hull tells the node of the boats it does not follow
(`swarm.core.neighbours`); it routes them to `NodeSink.on_state` / `on_alive` / `on_formation` /
`on_traffic` / `on_telemetry`, and answers commands on the core's command key with what
`on_command` returns.

`LoopbackBus` is the test double: everything published is kept in lists, and a test delivers
leader states, presence and commands by calling it.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from swarm.core.boat import NavigationFix
    from swarm.wire import codec


class NodeSink(Protocol):
    """What a bus calls on the node (from any thread; each call only decodes and stores)."""

    @property
    def leader_ids(self) -> tuple[str, ...]: ...

    def on_state(self, leader: str, payload: bytes) -> None: ...

    def on_alive(self, node: str, alive: bool) -> None: ...

    def on_formation(self, payload: bytes) -> None: ...

    def on_traffic(self, payload: bytes) -> None: ...

    def on_telemetry(self, node: str, payload: bytes) -> None: ...

    def on_contact(self, payload: bytes) -> None: ...

    def on_command(self, payload: bytes) -> bytes: ...


class Settable(Protocol):
    """Anything set to wake a waiting thread (a threading.Event, a `Wake`)."""

    def set(self) -> None: ...


class Wake:
    """A wake-up for one waiting thread that a setter gives only once `awaiting()` holds (None:
    always), so that a thread waiting for a whole tick wakes once, not at every state of a leader
    running ahead. A lock held while there is no news: `set` releases it, `wait` takes it back (and
    so clears it), each one call into C where a threading.Event runs a Condition in Python."""

    def __init__(self) -> None:
        self._news = threading.Lock()
        self._news.acquire()
        self.awaiting: Callable[[], bool] | None = None

    def set(self) -> None:
        check = self.awaiting
        if check is None or check():
            try:  # noqa: SIM105 - contextlib.suppress costs a Python context manager a call
                self._news.release()
            except RuntimeError:  # already given and not yet taken
                pass

    def wait(self, timeout: float) -> bool:
        """Whether news came within `timeout` seconds; taking it clears it."""
        return self._news.acquire(timeout=timeout)


class LockstepSource(Protocol):
    """The tick source of a lockstep node: the world's navigation, one sample per tick
    (`swarm.roles.world_link.WorldLink`)."""

    latest: codec.Nav | None

    def notify(self, event: Settable) -> None:
        """Set `event` whenever a navigation sample arrives."""

    def take(self, nav: codec.Nav) -> NavigationFix:
        """The fix of `nav`; the next command answers its tick."""


class Bus(Protocol):
    def open(self, sink: NodeSink) -> None:
        """Subscribe to the sink's leaders and serve its commands; declare the node present."""

    def put_state(self, payload: bytes) -> None: ...

    def put_telemetry(self, payload: bytes) -> None: ...

    def put_alert(self, payload: bytes) -> None:
        """Alerts are delivered reliably (they are rare and must not be dropped)."""

    def follow(self, leader_ids: tuple[str, ...]) -> None:
        """Subscribe to the states of exactly `leader_ids` from now on (a live formation's repair)."""

    def present_ids(self, expect: tuple[str, ...] = ()) -> set[str]:
        """Which of `expect` are present now (their liveliness tokens): each is waited for a short
        while, so that a session just opened has heard them."""

    def wait_for(self, node_ids: list[str], stop: threading.Event) -> bool:
        """Block until every one of `node_ids` is present (so that the first put reaches it)."""

    def links(self) -> int | None:
        """How many routers and peers the node is linked to now (None: the bus cannot tell)."""

    def close(self) -> None:
        """Undeclare everything (the node is gone)."""


@dataclass
class LoopbackBus:
    """A bus inside the process: puts are appended to lists, deliveries are method calls."""

    states: list[bytes] = field(default_factory=list)
    telemetry: list[bytes] = field(default_factory=list)
    alerts: list[bytes] = field(default_factory=list)
    present: set[str] = field(default_factory=set)
    sink: NodeSink | None = None
    closed: bool = False
    followed: list[tuple[str, ...]] = field(default_factory=list)  # each `follow` call's leaders

    def open(self, sink: NodeSink) -> None:
        self.sink = sink

    def put_state(self, payload: bytes) -> None:
        self.states.append(payload)

    def put_telemetry(self, payload: bytes) -> None:
        self.telemetry.append(payload)

    def put_alert(self, payload: bytes) -> None:
        self.alerts.append(payload)

    def follow(self, leader_ids: tuple[str, ...]) -> None:
        self.followed.append(leader_ids)

    def wait_for(self, node_ids: list[str], stop: threading.Event) -> bool:
        return set(node_ids) <= self.present

    def present_ids(self, expect: tuple[str, ...] = ()) -> set[str]:
        return set(expect) & self.present

    def links(self) -> int | None:
        return None  # no network: nothing to be linked to

    def close(self) -> None:
        self.closed = True

    # --- the network's side ---------------------------------------------------------------------

    def deliver_state(self, leader: str, payload: bytes) -> None:
        """A state of `leader` arrives (only a subscribed leader's, as on a real bus)."""
        assert self.sink is not None, "open the bus first"
        if leader in self.sink.leader_ids:
            self.sink.on_state(leader, payload)

    def set_alive(self, node: str, alive: bool) -> None:
        assert self.sink is not None, "open the bus first"
        (self.present.add if alive else self.present.discard)(node)
        self.sink.on_alive(node, alive)  # the presence of every node of the fleet, as on a real bus

    def announce(self, payload: bytes) -> None:
        """The supervisor announces a version of the formation."""
        assert self.sink is not None, "open the bus first"
        self.sink.on_formation(payload)

    def advise(self, payload: bytes) -> None:
        """The supervisor's traffic advisories (`swarm.core.traffic`)."""
        assert self.sink is not None, "open the bus first"
        self.sink.on_traffic(payload)

    def deliver_telemetry(self, node: str, payload: bytes) -> None:
        """Another vessel's telemetry (every vessel's, as on a real bus in real time)."""
        assert self.sink is not None, "open the bus first"
        self.sink.on_telemetry(node, payload)

    def command(self, payload: bytes) -> bytes:
        """An operator's command; returns the encoded ack."""
        assert self.sink is not None, "open the bus first"
        return self.sink.on_command(payload)
