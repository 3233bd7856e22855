"""The simulation world as the boat: navigation from `sim/<id>/nav`, commands to `sim/<id>/act`."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import zenoh

from swarm.core.boat import HEALTHY, HardwareHealth, NavigationFix
from swarm.core.bus import Settable
from swarm.runtime.session import Declared, direct
from swarm.wire import codec, keys
from vessel.model.propulsion import ActuatorCommand


class WorldLink:
    """The simulation world as the boat: navigation from `sim/<id>/nav`, commands to `sim/<id>/act`.

    In real time `read` returns the newest navigation; in lockstep the node takes the navigation of
    each tick with `take`. Either way the next act carries the tick of the navigation last handed
    out, so that the world applies it to the right tick. The node hands over the record of its tick
    first (`note`): the act carries it, and the world records the tick from it."""

    def __init__(self, session: zenoh.Session, fleet: str, vessel_id: str,
                 on_nav: Callable[[codec.Nav], None] | None = None) -> None:
        self.vessel_id = vessel_id
        self.on_nav = on_nav  # called on zenoh's thread with each valid navigation sample
        self.latest: codec.Nav | None = None
        self.rejected = 0
        self.arrived = threading.Event()
        self._notify: list[Settable] = [self.arrived]
        self._tick = 0
        self._record: codec.Act | None = None
        self._declared = Declared()
        self._declared.add(session.declare_subscriber(keys.sim_nav(fleet, vessel_id), direct(self._on_nav)))
        self._pub = self._declared.add(session.declare_publisher(keys.sim_act(fleet, vessel_id),
                                                                 congestion_control=zenoh.CongestionControl.BLOCK))

    def _on_nav(self, sample: Any) -> None:
        try:
            msg = codec.decode(sample.payload.to_bytes(), "N", self.vessel_id)
        except Exception:
            self.rejected += 1
            return
        assert isinstance(msg, codec.Nav)
        self.latest = msg
        for event in self._notify:
            event.set()
        if self.on_nav is not None:
            self.on_nav(msg)

    def notify(self, event: Settable) -> None:
        """Set `event` too whenever a navigation sample arrives."""
        self._notify.append(event)

    def take(self, nav: codec.Nav) -> NavigationFix:
        """The fix of `nav`; the next act answers its tick."""
        self._tick = nav.tick
        return NavigationFix(*nav.hull())

    def read(self) -> NavigationFix | None:
        nav = self.latest
        return None if nav is None else self.take(nav)

    def note(self, record: codec.Act) -> None:
        """What the world records of the tick whose command comes next (its mode, outputs, ...)."""
        self._record = record

    def command(self, command: ActuatorCommand) -> None:
        self.send(command, self._tick)

    def send(self, command: ActuatorCommand, tick: int) -> None:
        """Put `command` as the act of `tick` (with the record noted for it, if any)."""
        record, self._record = self._record, None
        if record is None:
            act = codec.Act(self.vessel_id, tick, command.n_rps, command.alpha_rad)
        else:
            act = replace(record, tick=tick, n_rps=command.n_rps, alpha_rad=command.alpha_rad)
        self._pub.put(codec.encode(act))

    def advance(self, dt: float) -> None:
        pass

    def health(self) -> HardwareHealth:
        return HEALTHY

    def close(self) -> None:
        self._declared.close()
