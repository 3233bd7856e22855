"""Traffic: the supervisor's rule for boats that do not see each other.

A vessel sees its leaders only, and keeps clear of them by itself (`vessel.control.giveway`, in
course keeping and rejoin). Two boats that are not linked in the graph (neither leads the other)
can still meet: entering formation from a scattered start, recovering a side, rejoining, passing a
lost boat's hull. The supervisor sees every state, so it predicts each pair's closest point of
approach (CPA) at constant velocity over `horizon_s`:

- only vessels take part: a virtual leader is a point of the plan, not a boat, as the formation
  check has it (`formation_config.checks`: separation is between vessels), so nobody gives way to
  one;
- a pair of which one flies a transition and the other a transition or formation is left out: the
  transition's paths were checked for the separation before the version was announced, and a
  constant-velocity prediction would carry a boat past the end of its path;
- a pair whose CPA is under the minimum separation is a *conflict* (for two boats both flying their
  slots the look ahead is `PLANNED_HORIZON_S`, 2.5 s: the formation's law stops a sideways drift
  within seconds, and over 5 s at constant velocity two boats 3 m abeam crabbing under a side force
  were named again and again, each time leaving formation for rejoin). Between a vessel manoeuvring
  (course keeping, rejoin, failsafe: not `PLANNED`) and one flying its slot, the manoeuvring one
  gives way: the other keeps a course the plan foresaw. Of two manoeuvring vessels, one coming up
  on the other from astern (more than 22.5 deg abaft its beam, as rule 13 of the collision
  regulations has it) gives way alone, whatever their depths: a slow boat ahead cannot clear a fast
  one from astern; crossing, the one that has the other on her starboard side gives way alone
  (rule 15: two boats giving way each to the other, each predicting the other to hold its course,
  met where neither expected); otherwise both give way, each to the other. Between
  two flying their slots, the deeper one in the graph (more hops from the virtual leaders: its slot
  depends on the other's, rarely the other way round), and between two of the same depth the later
  one in the file. The give-way vessel leaves formation for rejoin or course keeping with the other
  among the hulls it keeps clear of (`vessel.control.modes`: `give_way`), and enters formation
  again through the planner when the conflict lapses (`hold_s` after the last advisory naming it);
- a manoeuvring vessel is also told of a hull whose CPA is within `NEAR_M` beyond the separation
  (an advisory that is not a conflict): it steers round it, and it does not keep the vessel out of
  formation. A boat that swerves round one hull would otherwise swerve blind into a boat that is
  not its leader. Of a hull coming up on it from astern (rule 13), though, it is told only while it
  gives way in a conflict of its own: a boat that is only course keeping holds its course, and one
  that turned away from a neighbour closing on its slot from behind would drift out of its lane
  (as a 9-boat grid's did at start-up); should the two close to a conflict, the rule names it;
- a lost boat's hull (`swarm.core.lost`) is kept clear of by every vessel, with the room of its
  doubt beyond the separation (`Advisory.extra_m`); it never gives way;
- an advisory names the other boat with its state, and a pair stays named, and in conflict, while
  its CPA stays under the bound plus `release_margin_m` (hysteresis, so that it does not flicker).

The rule is pure: the supervisor process and the in-process engine apply it to the states they
sample (every `telemetry_every` ticks), and a vessel node and the engine's stacks act on it the same
way. In the many-process run the supervisor samples states as they arrive, so a run in which an
advisory is given can differ from the in-process engine by the tick on which it arrives.
"""

from __future__ import annotations

import math

from formation_config.model import Formation
from formation_config.steady import evaluation_order
from swarm.core.lost import LostHull
from swarm.wire.messages import Advisory, velocity
from vessel.control.giveway import Keep, approach
from vessel.model.dynamics import HullState

HORIZON_S = 5.0  # how far ahead a closest approach counts [s]
RELEASE_MARGIN_M = 1.0  # an advisory holds until the CPA is this much beyond the minimum separation [m]
HOLD_S = 1.0  # a vessel acts on an advisory this long after the state it was made from [s]
PLANNED_HORIZON_S = 2.5  # ... the look ahead for two boats both flying their slots [s]
NEAR_M = 1.0  # a manoeuvring vessel is told of a hull whose CPA is this much beyond the separation [m]
# A boat in transition flies a straight path to its new slot, checked against every other boat's path
# and slot before the version was announced (`formation_config.live`); at constant velocity it
# would be carried past its slot. Pairs of such boats, or of one and a boat in formation, are left
# to the plan.
PLANNED = {"transition", "formation"}


def closest_approach(a: HullState, b: HullState, horizon_s: float) -> tuple[float, float]:
    """The least CG distance [m] of two hulls at constant velocity over [0, horizon_s], and when [s]."""
    (ax, ay), (bx, by) = velocity(a), velocity(b)
    return approach(b.x - a.x, b.y - a.y, bx - ax, by - ay, horizon_s)


def _ranks(formation: Formation) -> dict[str, tuple[int, int]]:
    """(depth, place in the file) of every node; virtual leaders at depth 0."""
    rank = {leader.id: (0, k) for k, leader in enumerate(formation.leaders)}
    order = {v.id: k for k, v in enumerate(formation.vessels)}
    for vessel in evaluation_order(formation):
        rank[vessel.id] = (1 + max(rank[x][0] for x in vessel.follow.leaders), order[vessel.id])
    return rank


class TrafficRule:
    """The rule with its memory of the pairs in conflict (for the hysteresis) for one formation."""

    def __init__(self, formation: Formation, horizon_s: float = HORIZON_S,
                 release_margin_m: float = RELEASE_MARGIN_M) -> None:
        self.horizon_s = horizon_s
        self.release_margin_m = release_margin_m
        self._named: set[tuple[str, str]] = set()  # the pairs named at the last sampling
        self._conflicts: set[tuple[str, str]] = set()  # ... and those of them in conflict
        self.first_named: list[Advisory] = []  # of the last `advise`: the conflicts not in conflict the time before
        self.set_formation(formation)

    def set_formation(self, formation: Formation) -> None:
        self.formation = formation
        self.separation_m = formation.checks.min_separation_m
        self._rank = _ranks(formation)
        self._vessels = {v.id for v in formation.vessels}

    def advise(self, states: dict[str, tuple[float, HullState]], seqs: dict[str, int] | None = None,
               modes: dict[str, str] | None = None, obstacles: dict[str, LostHull] | None = None,
               only: str | None = None) -> list[Advisory]:
        """The advisories for the states sampled now: node id -> (time of the state, CG state), and
        each state's sequence number and, for vessels, mode where known. Nodes not in the formation
        in force are left out, and so are pairs flying a transition's planned paths (`PLANNED`).
        `obstacles`, the hulls of lost boats (`swarm.core.lost`): every vessel keeps clear of each,
        which never gives way. `only`: the pairs of that vessel alone (a node's own look,
        `swarm.core.neighbours`). See the module docstring for conflicts and near hulls."""
        ids = sorted(i for i in states if i in self._rank)
        modes = modes or {}
        seqs = seqs or {}
        out: list[Advisory] = []
        named: set[tuple[str, str]] = set()
        conflicts: set[tuple[str, str]] = set()
        first: list[Advisory] = []
        astern: list[Advisory] = []  # near hulls coming up from astern on a manoeuvring boat

        def judge(pair: tuple[str, str], cpa: float, room: float, near: bool) -> bool | None:
            """None: nothing to say; else whether the pair is in conflict (see the module docstring)."""
            conflict = cpa < self.separation_m + room + (self.release_margin_m if pair in self._conflicts else 0.0)
            reach = self.separation_m + room + (NEAR_M if near else 0.0)
            if not conflict and cpa >= reach + (self.release_margin_m if pair in self._named else 0.0):
                return None
            named.add(pair)
            if conflict:
                conflicts.add(pair)
            return conflict

        for k, a in enumerate(ids):
            for b in ids[k + 1:]:
                if only is not None and only not in (a, b):
                    continue
                if a not in self._vessels or b not in self._vessels:
                    continue  # a virtual leader is a point of the plan, not a boat: nothing to pass
                pair_modes = {modes.get(a), modes.get(b)}
                if "transition" in pair_modes and pair_modes <= PLANNED:
                    continue
                (ta, sa), (tb, sb) = states[a], states[b]
                free = [x for x in (a, b) if x in modes and modes[x] not in PLANNED]
                # Two boats flying their slots: a sideways drift is stopped by the formation's law
                # within a few seconds, so the constant-velocity look is shorter (`PLANNED_HORIZON_S`).
                flying = all(modes.get(x) in PLANNED for x in (a, b))
                horizon = min(self.horizon_s, PLANNED_HORIZON_S) if flying else self.horizon_s
                cpa, when = closest_approach(sa, sb, horizon)
                conflict = judge((a, b), cpa, 0.0, bool(free))
                if conflict is None:
                    continue
                sides = self._give_way(a, b, free, sa, sb) if conflict else [(x, b if x == a else a) for x in free]
                for give, stand in sides:
                    t, state = (ta, sa) if stand == a else (tb, sb)
                    advisory = Advisory(give, stand, t, state, cpa, when, seqs.get(stand, 0), 0.0, conflict)
                    if not conflict and overtaking(state, sb if give == b else sa):
                        astern.append(advisory)  # told only to a boat giving way itself (below)
                        continue
                    out.append(advisory)
                    if conflict and (a, b) not in self._conflicts:
                        first.append(out[-1])
        hulls = list((obstacles or {}).values())
        for a in ids if hulls else ():
            if a not in self._vessels or (only is not None and a != only):
                continue
            ta, sa = states[a]
            for lost in hulls:
                if lost.id in states:
                    continue  # heard again: a boat, not a hull
                there = lost.at(ta)
                cpa, when = closest_approach(sa, there, self.horizon_s)
                doubt = lost.doubt(ta)
                conflict = judge((a, lost.id), cpa, doubt, modes.get(a) not in PLANNED)
                if conflict is not None:
                    # Stamped with the give-way vessel's sample (its tick, in lockstep): the hull sends none.
                    out.append(Advisory(a, lost.id, ta, there, cpa, when, seqs.get(a, 0), doubt, conflict))
                    if conflict and (a, lost.id) not in self._conflicts:
                        first.append(out[-1])
        giving = {x.give_way for x in out if x.conflict}
        out += [x for x in astern if x.give_way in giving]
        self.first_named = first
        self._named, self._conflicts = named, conflicts
        return out

    def _give_way(self, a: str, b: str, free: list[str], sa: HullState, sb: HullState) -> list[tuple[str, str]]:
        """The (give-way, stand-on) of a pair of vessels in conflict, of which `free` manoeuvre:
        see the module docstring."""
        if len(free) == 2:
            if overtaking(sa, sb):
                return [(a, b)]
            if overtaking(sb, sa):
                return [(b, a)]
            a_yields, b_yields = on_starboard(sa, sb), on_starboard(sb, sa)
            if a_yields != b_yields:  # crossing (rule 15): the one with the other on her starboard side
                return [(a, b)] if a_yields else [(b, a)]
            return [(a, b), (b, a)]
        if len(free) == 1:
            return [(free[0], b if free[0] == a else a)]
        return [(a, b) if self._rank[a] > self._rank[b] else (b, a)]


OVERTAKING_RAD = math.radians(112.5)  # abaft the beam by more than 22.5 deg: the overtaking sector of rule 13
AHEAD_RAD = math.radians(67.5)  # ... and the other boat seen within this of the bow


def overtaking(own: HullState, other: HullState) -> bool:
    """Whether `own` comes up on `other` from astern (rule 13 of the collision regulations): `own`
    more than 22.5 deg abaft `other`'s beam, and `other` within 67.5 deg of `own`'s bow."""
    dx, dy = other.x - own.x, other.y - own.y
    if dx == 0.0 and dy == 0.0:
        return False
    seen_from_other = abs(math.remainder(math.atan2(-dy, -dx) - other.theta, math.tau))
    seen_from_own = abs(math.remainder(math.atan2(dy, dx) - own.theta, math.tau))
    return seen_from_other > OVERTAKING_RAD and seen_from_own < AHEAD_RAD


def on_starboard(own: HullState, other: HullState) -> bool:
    """Whether `own` has `other` on her starboard side, forward of 22.5 deg abaft her beam (the
    crossing situation of rule 15, in which `own` keeps out of the way)."""
    bearing = math.remainder(math.atan2(other.y - own.y, other.x - own.x) - own.theta, math.tau)
    return 0.0 < bearing < OVERTAKING_RAD


def describe(advisory: Advisory, separation_m: float) -> str:
    """The alert's words for a pair named for the first time."""
    a = advisory
    return (f"{a.give_way} gives way to {a.stand_on}: closest approach {a.cpa_m:.2f} m in {a.cpa_in_s:.1f} s "
            f"(minimum {separation_m:g} m)")


class TrafficBook:
    """The advisories one vessel holds: the newest naming each stand-on boat, until `hold_s` after
    the state it was made from."""

    def __init__(self, hold_s: float = HOLD_S) -> None:
        self.hold_s = hold_s
        self._held: dict[str, Advisory] = {}

    def offer(self, advisory: Advisory) -> None:
        old = self._held.get(advisory.stand_on)
        if old is None or advisory.t >= old.t:
            self._held[advisory.stand_on] = advisory

    def current(self, now: float) -> tuple[Keep, ...]:
        """The hulls to keep clear of at `now`, by id, each carried on to `now`, with the room to
        keep beyond the separation and whether it is a conflict."""
        if not self._held:
            return ()
        self._held = {x: a for x, a in self._held.items() if now - a.t <= self.hold_s}
        return tuple(Keep(x, a.kinematics(now), a.extra_m, a.conflict, a.by) for x, a in sorted(self._held.items()))
