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

A new version applied by the operator reaches the node as the supervisor's announcement (checked
there, with a switch time on the fleet's clock). The node checks it again as a `--formation` file is
(`formation_config.live.version_problems`: without a site, any peer can put on the formation key) and
refuses it with an alert, or replays it (`formation_config.live.replay`) and switches at that time,
repairing it at once for the losses it knows. A node that has no place in the version in force
holds (`in_force` is False) and says so.

From the tick a loss or an announcement is seen the node also subscribes to the leaders the repair will give it, so
that their states are fresh when it switches (in lockstep: their states of the switch tick are in);
until then it subscribes to at most four leaders, two of which are gone.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from pathlib import Path

from formation_config.fileformat import parse_formation
from formation_config.live import LiveFormation, LogEntry, replay, version_problems
from formation_config.model import Formation, Vessel
from formation_config.repair import repair
from swarm import codec
from vessel.errors import SwarmError

REFUSALS_KEPT = 64  # refused announcements remembered, so that the same one is not checked again


class LiveRelation:
    """The live formation as one node sees it (see the module docstring)."""

    def __init__(self, formation: Formation, vessel_id: str) -> None:
        self.live = LiveFormation(formation, formation)
        self.vessel_id = vessel_id
        self._gone: set[str] = set()  # vessels heard leaving, not yet marked lost
        self._back: set[str] = set()  # lost vessels heard coming back, not yet joined
        self._announced: set[int] = set()  # versions scheduled from announcements
        self._refused: set[tuple[int, int]] = set()  # (version, digest of its text) refused, a bounded few
        self.inbox: deque[bytes] = deque(maxlen=8)  # announcements received, not yet read
        self.rejected = 0  # announcements that did not decode
        self.refused: Callable[[str], None] = lambda reason: None  # ... each told with why (a node sets it)

    @property
    def in_force(self) -> bool:
        """Whether this vessel has a place in the version in force."""
        return self.vessel_id in {v.id for v in self.live.current.vessels}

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
            if node in self.live.lost_at:
                self._back.add(node)
        else:
            self._gone.add(node)
            self._back.discard(node)

    @property
    def others(self) -> tuple[str, ...]:
        """Every other node of the original formation: its virtual leaders and vessels."""
        f = self.live.original
        return tuple(x for x in [*(n.id for n in f.leaders), *(v.id for v in f.vessels)] if x != self.vessel_id)

    def rejoin(self, present: set[str]) -> list[LogEntry]:
        """This node's computer came back: the vessels absent now (and this one) are lost and the graph
        repaired without them, as the fleet did; then this vessel joins at the slot the join rule gives.
        The node does this before it declares its token, so that its new leader's states reach it."""
        absent = {v.id for v in self.live.current.vessels} - present
        seen = len(self.live.log)
        for node in sorted(absent | {self.vessel_id}):
            self.live.lose(node, 0.0)
        self.live.tick(self.live.current.repair_delay_s)
        self.live.restart(self.vessel_id, 0.0)
        return self.live.log[seen:]

    def lose(self, lost: set[str], t: float) -> None:
        """Mark `lost` (this node's leaders that are gone at t) and every vessel heard gone as lost at t."""
        if not (lost or self._gone or self._back):
            return
        boats = {v.id for v in self.live.current.vessels}
        for node in (lost | self._gone) & boats:
            if node != self.vessel_id:
                self.live.lose(node, t)
        self._gone.clear()
        for node in sorted(self._back):
            self.live.restart(node, t)  # it joins at the slot the rule gives (its own node says so too)
        self._back.clear()

    def read_announcements(self) -> list[tuple[str, str]]:
        """Read the announcements received since the last tick; what to say about them (level, text).
        At most one new version is parsed and checked a tick (some milliseconds each): the rest wait
        for the next ticks, so that a burst of announcements cannot overrun the control period."""
        out = []
        while self.inbox:
            try:
                msg = codec.decode(self.inbox.popleft(), "F")
            except codec.WireError as exc:
                self.rejected += 1
                self.refused(str(exc))
                continue
            assert isinstance(msg, codec.FormationMessage)
            said = self.announce(msg)
            if said:  # it was parsed and checked
                out.append(said)
                break
        return out

    def announce(self, msg: codec.FormationMessage) -> tuple[str, str] | None:
        """A version the supervisor announced: scheduled at its switch time; what to say about it,
        (level, text) (None: nothing new, such as the supervisor's own copy of a repair this node made)."""
        refusal = (msg.version, hash((msg.toml, msg.changes)))  # a refused text; another under its number is read
        if (msg.fleet != self.live.current.fleet or msg.switch_at <= 0.0 or msg.version <= self.live.version
                or msg.version in self._announced or refusal in self._refused):
            return None
        if len(self._refused) >= REFUSALS_KEPT:
            self._refused.clear()
        try:
            base = parse_formation(msg.toml, f"announced version {msg.version}", Path.cwd())
            problems = version_problems(base, self.live.current)  # checked as --formation is: see above
            if problems:
                self._refused.add(refusal)
                return "warning", f"announced version {msg.version} refused: " + "; ".join(problems)
            new = replay(base, msg.changes, self.live.original)
        except (SwarmError, ValueError, KeyError) as exc:
            self._refused.add(refusal)
            return "warning", f"announced version {msg.version} cannot be used: {exc}"
        self._announced.add(msg.version)
        self.live.schedule(msg.switch_at, new)
        return "info", f"version {msg.version} announced: switching at {msg.switch_at:.2f} s"

    def upcoming(self) -> tuple[str, ...]:
        """The leaders this node will have once every loss seen so far is repaired, and once the
        next announced version is in force (empty: neither)."""
        if not self.live.lost_at and not self.live.pending:
            return ()
        boats = {v.id for v in self.live.current.vessels}
        lost = set(self.live.lost_at)
        nexts = [repair(self.live.current, lost & boats)[0]] if lost & boats else []
        if self.live.pending:
            coming = self.live.pending[0][1]
            nexts.append(repair(coming, lost)[0] if lost & {v.id for v in coming.vessels} else coming)
        out: list[str] = []
        for f in nexts:
            if self.vessel_id in {v.id for v in f.vessels}:
                out += f.vessel(self.vessel_id).follow.leaders
        return tuple(dict.fromkeys(out))

    def tick(self, t: float) -> tuple[bool, list[LogEntry]]:
        """Apply what is due at t: whether this node's relation changed, and what the change says."""
        seen = len(self.live.log)
        changed = self.live.tick(t)
        return self.vessel_id in changed, self.live.log[seen:]
