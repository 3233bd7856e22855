"""The picture of a fleet, from the messages on its keys: where every hull is, its control point, the
slot its relation asks for and the links to its leaders, its mode and error, and the last alerts.

Fed with decoded messages (`add`), a `FleetPicture` answers `boats(tick)`. In lockstep every node's
state of one tick is drawn, a follower's slot from its leaders' states of that same tick (the
virtual leaders publish ahead of the clock, so pairing by arrival would be wrong). In real time the
newest state of each node is drawn and each leader is carried to its follower's time. The slot is
what the node's own relation computes: its leaders as `swarm.core.leaders.seen_leader` makes them
(the one place where states and references become what a relation measures from), then
`vessel.model.relation.desired_point`; so the distance from control point to slot is the error
the vessel reports in its telemetry.

The recorder's Foxglove scene, `swarm view`'s WebSocket channels and its web page all draw from it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from typing import Any

from formation_config.model import Formation
from swarm.core.leaders import seen_leader
from swarm.wire import codec
from vessel.model.geometry import control_point
from vessel.model.relation import desired_point

KEEP_TICKS = 256  # lockstep: states kept per node by tick (virtual leaders run 20 ticks ahead)
LAG_TICKS = 5  # lockstep: a node this far behind the newest tick has stopped (it is drawn where it stopped)
ALERTS_KEPT = 20


@dataclass(frozen=True, slots=True)
class Boat:
    """One node as drawn: `t` [s] on the run's clock, CG (x, y) [m; NED] and heading theta [rad],
    control point (the CG for a virtual leader), slot: the control point its relation asks for
    (None for a leader, or while a leader's state is missing), `error_m` from its telemetry."""

    id: str
    kind: str  # "vessel" or "leader"
    seq: int
    t: float
    x: float
    y: float
    theta: float
    mode: str
    flags: int
    point: tuple[float, float]
    slot: tuple[float, float] | None
    leaders: tuple[str, ...]
    error_m: float | None
    stopped: bool = False

    def as_json(self) -> dict[str, Any]:
        def r(v: float) -> float:
            return round(v, 4)

        return {"id": self.id, "kind": self.kind, "seq": self.seq, "t": r(self.t), "x": r(self.x),
                "y": r(self.y), "theta": r(self.theta), "mode": self.mode, "flags": self.flags,
                "point": [r(self.point[0]), r(self.point[1])],
                "slot": None if self.slot is None else [r(self.slot[0]), r(self.slot[1])],
                "leaders": list(self.leaders), "stopped": self.stopped,
                "error_m": None if self.error_m is None else r(self.error_m)}


@dataclass
class _Node:
    newest: codec.VesselState | None = None
    by_seq: dict[int, codec.VesselState] = field(default_factory=dict)
    telemetry: codec.Telemetry | None = None
    telemetry_by_seq: dict[int, codec.Telemetry] = field(default_factory=dict)


def _keep(table: dict[int, Any], seq: int, value: Any) -> None:
    table[seq] = value
    while len(table) > KEEP_TICKS:
        del table[next(iter(table))]


class FleetPicture:
    def __init__(self, formation: Formation, lockstep: bool) -> None:
        self.formation = formation
        self.lockstep = lockstep
        self.period = 1.0 / formation.rate_hz
        self.vessels = {v.id: v for v in formation.vessels}
        self.nodes: dict[str, _Node] = {n: _Node() for n in formation.node_ids()}
        self.alerts: deque[codec.Alert] = deque(maxlen=ALERTS_KEPT)

    def adopt(self, formation: Formation) -> None:
        """A new version of the formation: its vessels' relations from now on (a lost vessel keeps its
        last one, and is drawn stopped)."""
        self.vessels = {**self.vessels, **{v.id: v for v in formation.vessels}}

    def run_time(self, msg: codec.VesselState | codec.Telemetry) -> float:
        """The message's time on the run's clock [s]: its tick in lockstep, its sender's time else."""
        return msg.seq * self.period if self.lockstep else msg.t

    def add(self, msg: codec.Message) -> None:
        if isinstance(msg, codec.VesselState | codec.Telemetry):
            node = self.nodes.get(msg.id)
            if node is None:
                return
            if isinstance(msg, codec.VesselState):
                if node.newest is None or msg.seq >= node.newest.seq or not self.lockstep:
                    node.newest = msg
                if self.lockstep:
                    _keep(node.by_seq, msg.seq, msg)
            else:
                node.telemetry = msg
                if self.lockstep:
                    _keep(node.telemetry_by_seq, msg.seq, msg)
        elif isinstance(msg, codec.Alert):
            self.alerts.append(msg)

    def newest_tick(self) -> int | None:
        """Lockstep: the newest tick of any vessel's state (None before the first)."""
        ticks = [n.newest.seq for v, n in self.nodes.items() if v in self.vessels and n.newest is not None]
        return max(ticks, default=None)

    def complete_tick(self) -> int | None:
        """Lockstep: the newest tick whose state every running node (vessel or leader) has published."""
        newest = self.newest_tick()
        if newest is None:
            return None
        running = [n.newest.seq for n in self.nodes.values()
                   if n.newest is not None and n.newest.seq >= newest - LAG_TICKS]
        return min(running)

    def has_tick(self, tick: int, stopped: Collection[str] = ()) -> bool:
        """Lockstep: whether every node (vessels and leaders) has its state of `tick` here, but for
        those named in `stopped` (the caller's judgement: silent for long) that are behind it, and
        those already past it without it (that state was lost on the way: it will not come). A node
        not heard from yet, or behind and not stopped, is waited for: its states may come by another
        route than its followers', and late."""
        for node_id, node in self.nodes.items():
            if tick in node.by_seq:
                continue
            if node.newest is None:
                return False
            if node.newest.seq < tick and node_id not in stopped:
                return False
        return True

    def _state(self, node_id: str, tick: int | None) -> tuple[codec.VesselState | None, bool]:
        """A node's state to draw at `tick` (real time: its newest) and whether it has stopped there."""
        node = self.nodes[node_id]
        if tick is None or node.newest is None:
            return node.newest, False
        exact = node.by_seq.get(tick)
        if exact is not None:
            return exact, False
        if node.newest.seq < tick:
            return node.newest, True  # it stopped publishing before this tick
        earlier = [s for s in node.by_seq if s <= tick]
        return (node.by_seq[max(earlier)], False) if earlier else (None, False)

    def _slot(self, vessel_id: str, own: codec.VesselState, tick: int | None) -> tuple[float, float] | None:
        vessel = self.vessels[vessel_id]
        seen = []
        for lid in vessel.follow.leaders:
            if lid not in self.nodes:
                return None
            if tick is not None:
                lead = self.nodes[lid].by_seq.get(tick)
                age = 0.0
            else:
                lead = self.nodes[lid].newest
                age = 0.0 if lead is None else max(0.0, own.t - lead.t)
            if lead is None:
                return None
            seen.append(seen_leader(lead.state, lead.accel, lead.ref, age, self.formation.control_distance(lid),
                                    vessel.settings.leader_feedback)[0])
        got = desired_point(vessel.follow_spec(), tuple(seen))
        return None if got is None else got[0]

    def boats(self, tick: int | None = None) -> list[Boat]:
        """Every node that has published, as drawn at `tick` (lockstep) or now (real time: None)."""
        tick = tick if self.lockstep else None
        out = []
        for node_id in self.nodes:
            state, stopped = self._state(node_id, tick)
            if state is None:
                continue
            s = state.state
            vessel = self.vessels.get(node_id)
            node = self.nodes[node_id]
            tel = node.telemetry_by_seq.get(state.seq) if tick is not None else None
            tel = tel or node.telemetry
            error = tel.error_m if tel is not None and math.isfinite(tel.error_m) else None
            if vessel is None:
                out.append(Boat(node_id, "leader", state.seq, self.run_time(state), s.x, s.y, s.theta, state.mode,
                                state.flags, (s.x, s.y), None, (), None, stopped))
                continue
            slot = None if stopped else self._slot(node_id, state, tick)
            out.append(Boat(node_id, "vessel", state.seq, self.run_time(state), s.x, s.y, s.theta,
                            tel.mode if tel is not None else state.mode, state.flags,
                            control_point(s, vessel.settings.d_m), slot, vessel.follow.leaders, error, stopped))
        return out

    def snapshot(self, boats: list[Boat], t: float, status: dict[str, Any] | None = None,
                 contacts: Mapping[str, codec.ContactReport] | None = None) -> dict[str, Any]:
        """The picture for the web page (JSON), with the craft about (`contacts`)."""
        craft = [{"id": c.id, "name": c.name, "x": c.x, "y": c.y, "course": c.course_rad, "speed": c.speed_mps,
                  "source": c.source} for c in (contacts or {}).values()]
        return {"fleet": self.formation.fleet, "t": round(t, 4), "clock": "lockstep" if self.lockstep else "realtime",
                "boats": [b.as_json() for b in boats], "contacts": craft,
                "expected": self.formation.node_ids(),
                "alerts": [{"id": a.id, "level": a.level, "code": a.code, "text": a.text} for a in self.alerts],
                "status": status}
