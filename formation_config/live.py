"""Live formations: repair after a loss, a boat that comes back, and a new version applied at a time.

The same pure rules serve every place a formation lives: each vessel node (`swarm.core.node`), the
supervisor and the in-process engine keep a `LiveFormation` and ask `tick(t)` once per tick, after
the losses they have seen; it answers with the vessels whose relation changed, which switch
(`ControlStack.switch`: formation re-enters through the planner from where the boat is). Because
the rules depend only on the formation and the set of lost ids, every node that saw the same loss
gets the same graph without asking anyone.

- Loss and repair: a vessel killed at t_k is lost to its followers; at t_k + the formation's
  `repair_delay_s` every node applies `formation_config.repair.repair` to the set of lost ids (the
  same pure rule everywhere, so no coordinator is needed).
- Restart: the vessel's computer comes back; it joins at the slot `formation_config.repair.join`
  gives, at the spacing of the tail it joins.
- Apply: a new version is checked as the supervisor checks it (`check_formation` and the transition
  check below); refused, nothing changes and the refusal is logged with its findings; accepted, it
  switches `SWITCH_DELAY_S` later, the moment every node is told to switch at.

The transition check: every boat moves on a straight line from where it is to its new slot (its
place in the new steady formation at the switch time), all at once, over the same time; no two of
them may come nearer than the formation's minimum separation on the way (a vessel without a slot in
the new version holds where it is).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from formation_config.checks import check_formation
from formation_config.model import LL, Formation, LPsi, Vessel
from formation_config.repair import Change, join, repair
from formation_config.steady import steady_at

# An accepted version switches this long after it is announced [s]: time for every node to read the
# announcement and subscribe to its new leaders, and in lockstep more than the 1 s that virtual leaders
# publish ahead of the clock (a state published before its follower subscribed would never arrive).
SWITCH_DELAY_S = 2.0


@dataclass(frozen=True, slots=True)
class LogEntry:
    """What the supervisor would say: at t, a level and a sentence."""

    t: float
    level: str
    text: str


def transition_problems(old_points: Mapping[str, tuple[float, float]], new: Formation, t: float,
                        samples: int = 101) -> list[str]:
    """Pairs that would come nearer than `new`'s minimum separation moving in straight lines from
    `old_points` (each boat's control point now) to their slots in `new` at t (see the docstring)."""
    slots = steady_at(new, t)
    ids = sorted(old_points)
    start = np.array([old_points[x] for x in ids], dtype=float)
    end = np.array([slots[x].point if x in slots else old_points[x] for x in ids], dtype=float)
    s = np.linspace(0.0, 1.0, samples)[:, None, None]
    path = start[None] + s * (end - start)[None]  # (samples, boats, 2)
    minimum = new.checks.min_separation_m
    out = []
    for i in range(len(ids)):
        for j in range(i + 1, len(ids)):
            gap = float(np.min(np.hypot(*(path[:, i] - path[:, j]).T)))
            if gap < minimum:
                out.append(f"{ids[i]} and {ids[j]} would pass {gap:.2f} m apart on the way to their new slots "
                           f"(minimum {minimum:g} m)")
    return out


def _spacing(vessel: Vessel) -> float:
    follow = vessel.follow
    if isinstance(follow, LPsi):
        return follow.l_m
    assert isinstance(follow, LL)
    return min(follow.l_m)


def version_problems(new: Formation, current: Formation) -> list[str]:
    """Why `new` cannot follow `current` as a version of its formation: every error `check_formation`
    finds, another fleet, other virtual leaders or another rate (empty: none). The supervisor asks
    this of a version it is asked to apply, and every vessel of one it is announced (without a
    site, anyone on the network can announce)."""
    problems = [f"{f.subject}: {f.message}" for f in check_formation(new) if f.severity == "error"]
    if new.fleet != current.fleet:
        problems.insert(0, f"it is for fleet '{new.fleet}', not '{current.fleet}'")
    if new.leaders != current.leaders:
        problems.append("its virtual leaders differ from the fleet's: leaders fly the trajectories they were "
                        "launched with and cannot change in flight")
    if new.rate_hz != current.rate_hz:
        problems.append(f"its rate is {new.rate_hz:g} Hz, not the fleet's {current.rate_hz:g} Hz")
    return problems


@dataclass
class LiveFormation:
    """The formation in force during a run, and why it changed (see the module docstring)."""

    current: Formation
    original: Formation
    log: list[LogEntry] = field(default_factory=list)
    lost_at: dict[str, float] = field(default_factory=dict)
    pending: list[tuple[float, Formation]] = field(default_factory=list)
    version: int = 0
    base: Formation | None = None  # the file the changes are made to (None: `original`)
    changes: list[tuple[str, str]] = field(default_factory=list)  # ("lost", "ID ID..."), ("joined", ID)

    def lose(self, vessel_id: str, t: float) -> None:
        self.lost_at.setdefault(vessel_id, t)

    def restart(self, vessel_id: str, t: float) -> set[str]:
        """The vessel's computer is back: it joins at a free tail slot; the vessels that changed."""
        self.lost_at.pop(vessel_id, None)
        in_graph = {v.id for v in self.current.vessels}
        if vessel_id in in_graph:
            return set()
        got = _joined(self.current, self.original, vessel_id)
        if got is None:
            self.log.append(LogEntry(t, "warning", f"{vessel_id} is back but no free slot passes the checks: it holds"))
            return set()
        self._adopt(got[0], t, [f"{vessel_id}: {got[1].text}"], ("joined", vessel_id))
        return {vessel_id}

    def schedule(self, at: float, new: Formation) -> None:
        """A version the supervisor has checked and announced, to take over at `at`."""
        self.pending.append((at, new))
        self.pending.sort(key=lambda p: p[0])

    def apply(self, new: Formation, t: float, points: Mapping[str, tuple[float, float]],
              problems: list[str] | None = None) -> bool:
        """A new version requested at t: checked (`problems`, or `problems_of` where not given),
        then switched `SWITCH_DELAY_S` later, or refused."""
        problems = self.problems_of(new, t, points) if problems is None else problems
        number = self.next_version()
        if problems:
            self.log.append(LogEntry(t, "error", f"version {number} refused: " + "; ".join(problems)))
            return False
        self.pending.append((t + SWITCH_DELAY_S, new))
        self.log.append(LogEntry(t, "info", f"version {number} announced, switching {SWITCH_DELAY_S:g} s "
                                            f"later (t = {t + SWITCH_DELAY_S:.2f} s)"))
        return True

    def next_version(self) -> int:
        """The number the next version asked for takes: after the one in force and every one
        announced and not yet switched to (two applies in a row are two versions)."""
        return self.version + 1 + len(self.pending)

    def problems_of(self, new: Formation, t: float, points: Mapping[str, tuple[float, float]]) -> list[str]:
        """Why `new`, requested at t with the boats' control points at `points`, cannot follow the
        version in force (empty: it can); changes nothing."""
        return version_problems(new, self.current) or transition_problems(points, new, t + SWITCH_DELAY_S)

    def _adopt(self, new: Formation, t: float, texts: list[str], change: tuple[str, str] | None = None,
               base: Formation | None = None) -> set[str]:
        before = {v.id: v.follow for v in self.current.vessels}
        self.current = new
        self.version += 1
        if base is not None:
            self.base, self.changes = base, []
        if change is not None:
            self.changes.append(change)
        changed = {v.id for v in new.vessels if before.get(v.id) != v.follow}
        self.log.append(LogEntry(t, "info", f"version {self.version} in force: " + "; ".join(x for x in texts if x)))
        return changed

    def tick(self, t: float) -> set[str]:
        """The vessels whose relation changes at t (repairs due and versions whose switch time came)."""
        if not self.lost_at and not self.pending:
            return set()  # nothing lost, nothing announced: every tick of a quiet fleet
        changed: set[str] = set()
        due = {x for x, at in self.lost_at.items() if t >= at + self.current.repair_delay_s - 1e-9}
        in_graph = {v.id for v in self.current.vessels}
        if due & in_graph:
            repaired, changes = repair(self.current, due)
            changed |= self._adopt(repaired, t, [f"{c.vessel}: {c.text}" for c in changes],
                                   ("lost", " ".join(sorted(due & in_graph))))
        while self.pending and self.pending[0][0] <= t + 1e-9:
            _, new = self.pending.pop(0)
            lost = set(self.lost_at) & {v.id for v in new.vessels}
            target = repair(new, lost)[0] if lost else new
            changed |= self._adopt(target, t, ["applied as requested"], ("lost", " ".join(sorted(lost))) if lost
                                   else None, base=new)
        return changed


def _joined(current: Formation, original: Formation, vessel_id: str) -> tuple[Formation, Change] | None:
    """`current` with `vessel_id` (as `original` has it) at the free tail slot `join` gives, at the
    spacing of the tails it may join."""
    followed = {x for w in current.vessels for x in w.follow.leaders}
    tails = [v for v in current.vessels if v.id not in followed]
    spacing = min((_spacing(v) for v in tails), default=_spacing(original.vessel(vessel_id)))
    return join(current, original.vessel(vessel_id), spacing)


def replay(base: Formation, changes: Sequence[tuple[str, str]], original: Formation | None = None) -> Formation:
    """The graph `base` becomes through `changes` (a `LiveFormation`'s, as a formation message carries
    them): each loss repaired and each join made by the same rules, so the result is the announcer's."""
    current = base
    for kind, ids in changes:
        if kind == "lost":
            current = repair(current, ids.split())[0]
        elif kind == "joined":
            got = _joined(current, original or base, ids)
            if got is not None:
                current = got[0]
        else:
            raise ValueError(f"unknown formation change {kind!r}")
    return current
