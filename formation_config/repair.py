"""Repair and join: the pure, deterministic rules that change a formation's graph when a boat is lost
or comes back, so that every node that applies them gets the same graph without asking anyone.

Repair (`repair(formation, lost)`): the lost vessels leave the graph, and every remaining vessel
that followed one of them follows its *stand-in* instead: the lost vessel's first leader, or that
one's first leader while it is lost too (a virtual leader is never lost). Each repaired follower
keeps its slot: its new relation puts its control point where the steady formation had it at t = 0
(`relation_from_geometry`). Two leaders make an l-l relation when they are seen from the slot at an
angle whose sine is above sin 20 deg, else the first of them makes an l-psi relation, since an l-l
pair nearly in line with the slot is near the det(b_hat) = 0 singularity. The remaining vessels keep
their order in the file, so the result depends only on the formation and the set of lost ids.

Join (`join(formation, vessel)`): a vessel that comes back (or a new one) takes an l-psi slot
`spacing_m` astern of a tail of the graph: the candidates are the vessels no one follows, deepest
first, then in file order, each tried astern and then 45 deg to either side of astern; the first
that passes `swarm formation check` without an error is taken.

`swarm formation remove --reassign` uses `relation_from_geometry`, so the file at the dock and the
fleet on the water repair a graph the same way.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace

from formation_config.checks import check_formation, has_errors
from formation_config.model import LL, Follow, Formation, LPsi, Vessel
from formation_config.steady import NodeState, evaluation_order, steady_at

WELL_APART_SIN = math.sin(math.radians(20.0))  # two leaders seen from the slot at least this far apart


def relation_from_geometry(leaders: list[str], point: tuple[float, float], states: Mapping[str, NodeState]) -> Follow:
    """l-l on two leaders seen well apart from `point`, else l-psi on the first, that puts a
    control point at `point` given the leaders' steady states (their CGs and headings)."""
    if len(leaders) == 2:
        q1, q2 = states[leaders[0]].cg, states[leaders[1]].cg
        a1 = math.atan2(point[1] - q1[1], point[0] - q1[0])
        a2 = math.atan2(point[1] - q2[1], point[0] - q2[0])
        if abs(math.sin(a2 - a1)) > WELL_APART_SIN:
            ex, ey = q2[0] - q1[0], q2[1] - q1[1]
            right = (point[0] - q1[0]) * (-ey) + (point[1] - q1[1]) * ex > 0.0
            return LL((leaders[0], leaders[1]), (math.dist(point, q1), math.dist(point, q2)),
                      "right" if right else "left")
    lead = states[leaders[0]]
    psi = math.remainder(math.atan2(point[1] - lead.cg[1], point[0] - lead.cg[0]) - lead.heading, math.tau)
    return LPsi(leaders[0], math.dist(point, lead.cg), psi)


@dataclass(frozen=True, slots=True)
class Change:
    """A change of the graph, for the alert that announces it: the vessel and what it does now."""

    vessel: str
    text: str


def _stand_in(formation: Formation, node: str, lost: frozenset[str]) -> str:
    seen = set()
    while node in lost:
        if node in seen:  # a cycle of lost vessels cannot be, the graph is acyclic; stay safe
            break
        seen.add(node)
        node = formation.vessel(node).follow.leaders[0]
    return node


def _describe(follow: Follow) -> str:
    if isinstance(follow, LL):
        return (f"l-l on {follow.leaders[0]} and {follow.leaders[1]} at {follow.l_m[0]:.2f} m and "
                f"{follow.l_m[1]:.2f} m, {follow.side}")
    return f"l-psi on {follow.leader} at {follow.l_m:.2f} m, {math.degrees(follow.psi_rad):.1f} deg"


def repair(formation: Formation, lost: Iterable[str]) -> tuple[Formation, tuple[Change, ...]]:
    """The formation without the `lost` vessels, their followers re-attached (see the module
    docstring), and what changed. Ids that are not vessels of the formation are ignored."""
    vessel_ids = {v.id for v in formation.vessels}
    gone = frozenset(x for x in lost if x in vessel_ids)
    if not gone:
        return formation, ()
    states = steady_at(formation, 0.0)
    kept: list[Vessel] = []
    changes = [Change(x, "lost: left the formation") for x in sorted(gone)]
    for vessel in formation.vessels:
        if vessel.id in gone:
            continue
        old = list(vessel.follow.leaders)
        if not gone.intersection(old):
            kept.append(vessel)
            continue
        new = list(dict.fromkeys(_stand_in(formation, x, gone) for x in old))
        follow = relation_from_geometry(new, states[vessel.id].point, states)
        kept.append(replace(vessel, follow=follow))
        changes.append(Change(vessel.id, f"now {_describe(follow)} (it followed {', '.join(old)})"))
    return replace(formation, vessels=tuple(kept)), tuple(changes)


def possible_leaders(formation: Formation, vessel_id: str) -> tuple[str, ...]:
    """Every node `repair` can make `vessel_id` follow, whatever is lost: its leaders and, up from
    each, the chain of first leaders that stand in for them (the grants of a secured site)."""
    out: list[str] = []
    boats = {v.id for v in formation.vessels}
    for node in formation.vessel(vessel_id).follow.leaders:
        while node not in out:
            out.append(node)
            if node not in boats:
                break
            node = formation.vessel(node).follow.leaders[0]
    return tuple(out)


def _depths(formation: Formation) -> dict[str, int]:
    depth: dict[str, int] = {leader.id: 0 for leader in formation.leaders}
    for vessel in evaluation_order(formation):
        depth[vessel.id] = 1 + max(depth.get(x, 0) for x in vessel.follow.leaders)
    return depth


def join(formation: Formation, vessel: Vessel, spacing_m: float) -> tuple[Formation, Change] | None:
    """The formation with `vessel` at the first free tail slot (see the module docstring), and the
    change; None when no candidate slot passes the checks."""
    followed = {x for v in formation.vessels for x in v.follow.leaders}
    depth = _depths(formation)
    order = {v.id: k for k, v in enumerate(formation.vessels)}
    tails = sorted((v.id for v in formation.vessels if v.id not in followed and v.id != vessel.id),
                   key=lambda x: (-depth[x], order[x]))
    others = tuple(v for v in formation.vessels if v.id != vessel.id)
    for tail in tails:
        for psi_deg in (180.0, 135.0, -135.0):
            follow = LPsi(tail, spacing_m, math.radians(psi_deg))
            candidate = replace(formation, vessels=(*others, replace(vessel, follow=follow)))
            if not has_errors(check_formation(candidate)):
                return candidate, Change(vessel.id, f"joined: {_describe(follow)}")
    return None
