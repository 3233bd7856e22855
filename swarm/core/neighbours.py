"""The boats a vessel does not follow: the traffic rule run in the node itself.

A vessel flies on its leaders' states alone, and the supervisor, which sees every boat, tells it of
the others it must keep clear of (`swarm.core.traffic`). Without a supervisor (it is down, or its
link is) a boat would be blind to every hull but its leaders'. So each real-time node also listens
to the fleet's telemetry, which carries each boat's hull at the telemetry rate (wire version 9,
`cg`), and to the fleet's presence, and runs the same rule over the pairs it is part of:

- each vessel's telemetry key has a budget (`swarm.core.flood`): beyond a few times the telemetry
  rate a payload is dropped undecoded, and ids that are not vessels of the formation are ignored;
- a neighbour's newest hull is carried on to now at constant velocity (its telemetry is up to a
  telemetry period old, plus the link's delay); one older than `STALE_S`, or whose boat has gone,
  is not a boat any more;
- a vessel whose presence has gone is a lost hull (`swarm.core.lost`), predicted from its last
  hull and its last disturbance estimate, until it is heard again or the operator clears it
  (`clear`);
- the rule's advisories naming this vessel as the one to give way go into the same book as the
  supervisor's (`swarm.core.advice`): the two agree (one rule, the same states give the same
  verdict), and whichever is newer holds.

A lockstep node does not run it: there the world runs the rule on the tick's true states for every
vessel (and the in-process engine does the same), so that lockstep equals in-process.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import replace

from formation_config.model import Formation
from swarm.core.flood import TELEMETRY_RATE_X, Budget
from swarm.core.lost import LostHulls
from swarm.core.traffic import TrafficBook, TrafficRule
from swarm.wire import codec, keys
from swarm.wire.messages import Advisory
from vessel.model.dynamics import HullState

STALE_S = 1.0  # a neighbour's hull older than this is not used [s]
LOOK_OUT = "look-out"  # who advised, in the mode's reason: "giving way to F2 (look-out)"


class Neighbours:
    """The other vessels of the formation as one vessel hears them, and the rule over its pairs."""

    def __init__(self, formation: Formation, vessel_id: str,
                 refused: Callable[[str, str], None] = lambda key, reason: None,
                 flooded: Callable[[str, str], None] = lambda key, reason: None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.vessel_id = vessel_id
        self.refused = refused  # (key, reason) of each telemetry payload dropped undecoded
        self.flooded = flooded  # ... and of each dropped beyond its key's budget, before decoding
        self.clock = clock
        self.rejected = 0
        self._budgets: dict[str, tuple[str, Budget]] = {}  # each vessel's telemetry key and budget
        self._rate_hz = TELEMETRY_RATE_X * formation.telemetry_hz
        self.rule = TrafficRule(formation)
        self.lost = LostHulls(formation)
        self._vessels = {v.id for v in formation.vessels}
        self._heard: dict[str, codec.Telemetry] = {}  # each other vessel's newest telemetry with a hull
        self._gone: set[str] = set()  # vessels whose presence has gone
        self._lock = threading.Lock()

    def set_formation(self, formation: Formation) -> None:
        """The version in force changed (the node's live relation)."""
        with self._lock:
            self.rule.set_formation(formation)
            self.lost.formation = formation
            self._vessels = {v.id for v in formation.vessels}

    def on_telemetry(self, node: str, payload: bytes) -> None:
        """From the transport's thread: a vessel's telemetry, kept when it is that vessel's newest."""
        if node == self.vessel_id or node not in self._vessels:
            return  # (any id under the wildcard: no key of it is kept, so a flood of ids costs nothing)
        key, budget = self._budgets.get(node) or self._budgets.setdefault(
            node, (keys.telemetry(self.rule.formation.fleet, node), Budget.of(self._rate_hz)))
        if not budget.take(self.clock()):
            self.rejected += 1
            self.flooded(key, "beyond the key's budget, dropped undecoded")
            return
        try:
            msg = codec.decode(payload, "T", node)
        except codec.WireError as exc:
            self.rejected += 1
            self.refused(key, str(exc))
            return
        assert isinstance(msg, codec.Telemetry)
        if msg.cg is None:
            return
        with self._lock:
            old = self._heard.get(node)
            if old is None or msg.t > old.t:
                self._heard[node] = msg

    def on_alive(self, node: str, alive: bool) -> None:
        with self._lock:
            (self._gone.discard if alive else self._gone.add)(node)

    def clear(self, node: str) -> str:
        """The operator's `clear` of a lost hull (`swarm.core.lost.LostHulls.clear`): the answer's words."""
        with self._lock:
            return self.lost.clear(node)

    def look(self, now: float, own: HullState, mode: str, force: tuple[float, float] | None,
             book: TrafficBook) -> list[Advisory]:
        """Run the rule at `now` (the fleet's clock) with this vessel's hull, mode and disturbance
        estimate (surge, sway [N]; None without one); its advisories to give way go into `book`, and
        are returned."""
        with self._lock:
            heard = {x: m for x, m in self._heard.items() if x in self._vessels and x not in self._gone
                     and 0.0 <= now - m.t <= STALE_S}
            gone = self._gone & self._vessels
            states = {x: (now, carried(m, now)) for x, m in heard.items()}
            forces = {x: (m.w_hat[0], m.w_hat[1]) for x, m in heard.items()}
            states[self.vessel_id] = (now, own)
            if force is not None:
                forces[self.vessel_id] = force
            modes = {x: m.mode for x, m in heard.items()} | {self.vessel_id: mode}
            seqs = {x: m.seq for x, m in heard.items()}
            hulls = self.lost.update(states, gone, forces)
            mine = [replace(a, by=LOOK_OUT) for a in self.rule.advise(states, seqs, modes, hulls, only=self.vessel_id)
                    if a.give_way == self.vessel_id]
        for advisory in mine:
            book.offer(advisory)
        return mine


def carried(msg: codec.Telemetry, now: float) -> HullState:
    """A telemetry's hull carried on from its time to `now` at constant velocity."""
    assert msg.cg is not None
    x, y, theta, u, v, r = msg.cg
    age = now - msg.t
    c, s = math.cos(theta), math.sin(theta)
    return HullState(x + (c * u - s * v) * age, y + (s * u + c * v) * age, theta, u, v, r)
