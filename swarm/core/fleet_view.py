"""What the supervisor knows of each node of the fleet: its newest state and telemetry, when the
state came, its presence, whether it is stale, and the last few alerts raised for it.

The supervisor's bus hands over states, the world's truth and telemetry as bytes; they are decoded
and stored here, nothing more (the bus may call from the transport's thread). A state is stored
only when it passes the sender's epoch and sequence rule (`swarm.core.sequence`), so that a
replayed or forged far-future state cannot stand for a vessel (and raise a false separation
alert) once its real states are in. In lockstep the vessels' states come from the world's truth
instead: one message a tick with every vessel's true hull and the mode, flags and reference of
its act. A payload that cannot be decoded is counted in `rejected` and told as `input.rejected`
(`swarm.core.rejections`); so is a state of a node the formation does not have, or one the rule refuses.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from formation_config.model import Formation
from swarm.core.rejections import Rejections
from swarm.core.sequence import SequenceGate
from swarm.wire import codec, keys
from vessel.model.dynamics import HullState


@dataclass
class NodeView:
    """One node as the supervisor sees it; `received` is on the supervisor's monotonic clock [s]."""

    id: str
    kind: str
    leaders: tuple[str, ...] = ()
    alive: bool = False
    state: codec.VesselState | None = None
    received: float = -math.inf
    telemetry: codec.Telemetry | None = None
    stale: bool = False
    flags: int = 0
    alerts: deque[str] = field(default_factory=lambda: deque(maxlen=5))
    gate: SequenceGate | None = None


class FleetView:
    """Every leader and vessel of `formation` (see the module docstring). `clock` is monotonic seconds."""

    def __init__(self, formation: Formation, clock: Callable[[], float]) -> None:
        self.fleet = formation.fleet
        self.clock = clock
        self.nodes: dict[str, NodeView] = {n.id: NodeView(n.id, "leader") for n in formation.leaders}
        for v in formation.vessels:
            self.nodes[v.id] = NodeView(v.id, "vessel", v.follow.leaders)
        for view in self.nodes.values():
            view.gate = SequenceGate(1.0 / formation.rate_hz)
        self.rejected = 0
        self.rejections = Rejections()  # the undecodable payloads, by key, told at most once a while

    def _decoded(self, key: str, payload: bytes, tag: str, node_id: str | None = None) -> codec.Message | None:
        """The message of `payload` (tag `tag`), or None, the undecodable one counted and told (`_drop`)."""
        try:
            return codec.decode(payload, tag, node_id)
        except Exception as exc:
            self._drop(key, exc)
            return None

    def on_state(self, key: str, payload: bytes) -> None:
        node_id = keys.id_from_key(key)
        view = self.nodes.get(node_id or "")
        msg = self._decoded(key, payload, "S", node_id)
        if msg is None:
            return
        if view is None:
            self.rejected += 1
            return
        assert isinstance(msg, codec.VesselState)
        now = self.clock()
        if view.gate is not None and not view.gate.offer(msg, now):
            self.rejected += 1  # old, replayed, too far ahead, or of another epoch
            return
        view.state = msg
        view.received = now

    def on_truth(self, payload: bytes) -> None:
        """Lockstep: each vessel's state of the truth's tick, from its true hull and its act's record."""
        msg = self._decoded(keys.world_truth(self.fleet), payload, "W")
        if msg is None:
            return
        assert isinstance(msg, codec.WorldTruth)
        now, records = self.clock(), {a.id: a for a in msg.records}
        for hull in msg.hulls:
            view, rec = self.nodes.get(hull.id), records.get(hull.id)
            if view is not None and view.kind == "vessel" and rec is not None:
                view.state = codec.VesselState(hull.id, msg.tick, msg.t, hull.state, hull.accel, rec.mode,
                                               rec.flags & ~codec.FLAG_RECORD, rec.ref)
                view.received = now

    def on_telemetry(self, key: str, payload: bytes) -> None:
        node_id = keys.id_from_key(key)
        view = self.nodes.get(node_id or "")
        msg = self._decoded(key, payload, "T", node_id)
        if msg is None:
            return
        if view is not None:
            assert isinstance(msg, codec.Telemetry)
            view.telemetry = msg

    def _drop(self, key: str, exc: Exception) -> None:
        """A payload that cannot be decoded: counted, and told as `input.rejected`."""
        self.rejected += 1
        self.rejections.note(key, str(exc))

    def vessel_hulls(self) -> dict[str, HullState]:
        """The hull of every vessel present with a state (where an applied version's paths start)."""
        return {v.id: v.state.state for v in list(self.nodes.values())
                if v.kind == "vessel" and v.alive and v.state is not None}

    def fresh(self) -> dict[str, codec.VesselState]:
        """The state of every node present whose state is not stale."""
        return {v.id: v.state for v in self.nodes.values() if v.state is not None and not v.stale and v.alive}

    def rows(self, now: float) -> list[dict[str, Any]]:
        """Each node's line of the status at `now` (monotonic): its mode, the age of its state,
        its error and rejections as its telemetry says, and its last alerts."""
        rows = []
        for view in self.nodes.values():
            tel = view.telemetry
            rows.append({
                "id": view.id, "kind": view.kind, "alive": view.alive, "leaders": list(view.leaders),
                "mode": (tel.mode if tel else (view.state.mode if view.state else None)),
                "state_age_s": (now - view.received) if view.state is not None else None,
                "error_m": (tel.error_m if tel and math.isfinite(tel.error_m) else None),
                "rejected": tel.rejected if tel else None,
                "alerts": list(view.alerts),
            })
        return rows
