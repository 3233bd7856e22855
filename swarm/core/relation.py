"""A vessel node's place in a live formation: whom it follows now, and whom it will follow once a
lost boat's repair is due (`formation_config.live`, `formation_config.repair`).

Every node keeps its own `LiveFormation` and applies the repair rule itself, so that the fleet
closes ranks without a coordinator (the supervisor, when up, reaches the same graph and announces
it). A vessel is *lost* when its presence (liveliness token) has gone:

- a leader of this node is lost at the first tick it is gone (in lockstep: the first tick whose
  state it never sent, which is the tick it was killed at, the same tick the in-process engine
  takes); the loss is due `repair_delay_s` later (a formation setting, default 3 s);
- any other vessel of the formation is lost at the first tick after this node heard it go (its
  loss matters to this node only as a stand-in: `repair` re-attaches only the followers of lost
  vessels).

From the tick a loss is seen the node also subscribes to the leaders the repair will give it, so
that their states are fresh when it switches (in lockstep: their states of the switch tick are in);
until then it subscribes to at most four leaders, two of which are gone.
"""

from __future__ import annotations

from formation_config.live import LiveFormation, LogEntry
from formation_config.model import Formation, Vessel
from formation_config.repair import repair


class LiveRelation:
    """The live formation as one node sees it (see the module docstring)."""

    def __init__(self, formation: Formation, vessel_id: str) -> None:
        self.live = LiveFormation(formation, formation)
        self.vessel_id = vessel_id
        self._gone: set[str] = set()  # vessels heard leaving, not yet marked lost

    @property
    def vessel(self) -> Vessel:
        return self.live.current.vessel(self.vessel_id)

    @property
    def version(self) -> int:
        return self.live.version

    def heard(self, node: str, alive: bool) -> None:
        """A presence change from the bus (any node of the fleet)."""
        if alive:
            self._gone.discard(node)
        else:
            self._gone.add(node)

    def lose(self, lost: set[str], t: float) -> None:
        """Mark `lost` (this node's leaders that are gone at t) and every vessel heard gone as lost at t."""
        boats = {v.id for v in self.live.current.vessels}
        for node in (lost | self._gone) & boats:
            if node != self.vessel_id:
                self.live.lose(node, t)
        self._gone.clear()

    def upcoming(self) -> tuple[str, ...]:
        """The leaders this node will have once every loss seen so far is repaired (empty: no loss)."""
        boats = {v.id for v in self.live.current.vessels}
        lost = set(self.live.lost_at) & boats
        if not lost:
            return ()
        repaired, _ = repair(self.live.current, lost)
        ids = {v.id for v in repaired.vessels}
        return repaired.vessel(self.vessel_id).follow.leaders if self.vessel_id in ids else ()

    def tick(self, t: float) -> tuple[bool, list[LogEntry]]:
        """Apply what is due at t: whether this node's relation changed, and what the change says."""
        seen = len(self.live.log)
        changed = self.live.tick(t)
        return self.vessel_id in changed, self.live.log[seen:]
