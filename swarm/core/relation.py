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
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from formation_config.fileformat import parse_formation
from formation_config.live import LiveFormation, LogEntry, replay, version_problems
from formation_config.model import Formation, Vessel
from formation_config.repair import repair
from swarm.wire import codec
from vessel.errors import SwarmError

REFUSALS_KEPT = 64  # refused announcements remembered, so that the same one is not checked again


@dataclass(frozen=True, slots=True)
class Judged:
    """An announcement and its verdict: the version to schedule (`new`), or why not (`problem`)."""

    msg: codec.FormationMessage
    refusal: tuple[int, int]  # how a refusal of it is remembered
    problem: str = ""
    new: Formation | None = None


class Checking(Protocol):
    """Where announcements checked off the tick come from (`swarm.core.announcements.Checker`)."""

    def take(self) -> list[Judged]: ...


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
        self.checker: Checking | None = None  # real time: announcements checked off the tick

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
        Those checked on the checker's thread (real time, `swarm.core.announcements`) are adopted
        as they are; those in the inbox (lockstep: checked in the tick, so that every run of the
        simulation is the same) are parsed and checked here, at most one new version a tick."""
        out = []
        for done in self.checker.take() if self.checker is not None else ():
            said = self.adopt(done)
            if said:
                out.append(said)
        while self.inbox:
            try:
                msg = codec.decode(self.inbox.popleft(), "F")
            except codec.WireError as exc:
                self.rejected += 1
                self.refused(str(exc))
                continue
            assert isinstance(msg, codec.FormationMessage)
            judged = self.judge(msg)
            said = None if judged is None else self.adopt(judged)
            if said:  # it was parsed and checked
                out.append(said)
                break
        return out

    def judge(self, msg: codec.FormationMessage) -> Judged | None:
        """A version the supervisor announced, parsed and checked as a `--formation` file is, against
        the version in force; None when there is nothing new in it. Changes nothing (the checker's
        thread calls it); `adopt` takes the verdict."""
        refusal = (msg.version, hash((msg.toml, msg.changes)))  # a refused text; another under its number is read
        if (msg.fleet != self.live.current.fleet or msg.switch_at <= 0.0 or msg.version <= self.live.version
                or msg.version in self._announced or refusal in self._refused):
            return None
        try:
            base = parse_formation(msg.toml, f"announced version {msg.version}", Path.cwd())
            problems = version_problems(base, self.live.current)  # checked as --formation is: see above
            if problems:
                return Judged(msg, refusal, f"announced version {msg.version} refused: " + "; ".join(problems))
            return Judged(msg, refusal, "", replay(base, msg.changes, self.live.original))
        except (SwarmError, ValueError, KeyError) as exc:
            return Judged(msg, refusal, f"announced version {msg.version} cannot be used: {exc}")

    def adopt(self, judged: Judged) -> tuple[str, str] | None:
        """A judged announcement taken in the tick: scheduled at its switch time, or remembered as
        refused; what to say about it (None: nothing new by now)."""
        msg = judged.msg
        if msg.version <= self.live.version or msg.version in self._announced or judged.refusal in self._refused:
            return None
        if judged.new is None:
            if len(self._refused) >= REFUSALS_KEPT:
                self._refused.clear()
            self._refused.add(judged.refusal)
            return "warning", judged.problem
        self._announced.add(msg.version)
        self.live.schedule(msg.switch_at, judged.new)
        return "info", f"version {msg.version} announced: switching at {msg.switch_at:.2f} s"

    def announce(self, msg: codec.FormationMessage) -> tuple[str, str] | None:
        """A version the supervisor announced, judged and adopted at once (see `judge`, `adopt`)."""
        judged = self.judge(msg)
        return None if judged is None else self.adopt(judged)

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
