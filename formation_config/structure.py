"""Findings, and the structure checks of a formation (ids, leaders, cycles, relations, settings).

A finding has a code, a severity, its subject (a vessel, an edge "F2->F1" or a pair "F1~F2"), a
message with the numbers and a hint. The physics checks are in `formation_config.checks`, which
runs both families.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import Literal

from formation_config.model import LL, Formation, LPsi, Vessel

Severity = Literal["error", "warning"]
RATE_RANGE_HZ = (1.0, 50.0)
# Ids the fleet's own processes take on the network (their liveliness tokens, alert keys and the
# sender of commands): a leader or vessel of one of these names would share their keys. The swarm
# package's key module uses this list (`swarm.wire.keys.RESERVED_IDS`).
RESERVED_IDS = ("supervisor", "recorder", "view", "operator", "world")


@dataclass(frozen=True, slots=True)
class Finding:
    code: str
    severity: Severity
    subject: str
    message: str
    hint: str

    def as_dict(self) -> dict[str, str]:
        return asdict(self)


def error(code: str, subject: str, message: str, hint: str) -> Finding:
    return Finding(code, "error", subject, message, hint)


def warning(code: str, subject: str, message: str, hint: str) -> Finding:
    return Finding(code, "warning", subject, message, hint)


# --- structure -------------------------------------------------------------------------------------


def _strongly_connected(edges: dict[str, set[str]]) -> list[set[str]]:
    """Tarjan's algorithm (iterative), components of more than one node or with a self-loop."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found: list[set[str]] = []
    counter = 0
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            advanced = False
            for child in children:
                if child not in edges:
                    continue
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges[child]))))
                    advanced = True
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == node:
                        break
                if len(component) > 1 or node in edges[node]:
                    found.append(component)
    return found


def check_structure(formation: Formation) -> list[Finding]:
    findings: list[Finding] = []
    lo, hi = RATE_RANGE_HZ
    if not lo <= formation.rate_hz <= hi:
        findings.append(error(
            "structure.rate", "formation",
            f"the formation rate is {formation.rate_hz:g} Hz, outside {lo:g}..{hi:g} Hz",
            "set rate_hz between 1 and 50 (the paper's controller ran at 20 Hz)"))
    ids = formation.node_ids()
    seen: set[str] = set()
    for node_id in ids:
        if node_id in seen:
            findings.append(error("structure.duplicate-id", node_id,
                                   f"the id '{node_id}' is used {ids.count(node_id)} times",
                                   "give every leader and vessel its own id"))
        seen.add(node_id)
    for node_id in sorted(set(ids) & set(RESERVED_IDS)):
        findings.append(error("structure.reserved-id", node_id,
                               f"the id '{node_id}' is one of the {len(RESERVED_IDS)} ids reserved for "
                               f"the fleet's own processes (it would share the '{node_id}' process's keys)",
                               f"rename it; these ids are reserved: {', '.join(RESERVED_IDS)}"))
    virtual = {leader.id for leader in formation.leaders}
    if not formation.leaders:
        findings.append(error("structure.no-virtual-leader", "formation",
                               f"none of the {len(formation.vessels)} vessels can follow a path: "
                               "the formation has no virtual leader",
                               "add a [[leaders]] table with a trajectory"))
    edges: dict[str, set[str]] = {v.id: set() for v in formation.vessels}
    for vessel in formation.vessels:
        findings.extend(_follow_structure(vessel, set(ids)))
        edges[vessel.id] = {x for x in vessel.follow.leaders if x in edges or x in virtual}
        if vessel.settings.d_m <= 0.0:
            findings.append(error(
                "structure.distance", vessel.id,
                f"vessel {vessel.id} has a control-point distance d = {vessel.settings.d_m:g} m",
                "d must be positive: the control point sits ahead of the CG (the paper uses 2 m)"))
    cyclic: set[str] = set()
    vessel_edges = {k: {x for x in v if x in edges} for k, v in edges.items()}
    for component in _strongly_connected(vessel_edges):
        cyclic |= component
        for member in component:
            others = sorted(component - {member})
            findings.append(error(
                "structure.cycle", member,
                f"vessel {member} follows itself through a cycle"
                + (f" with {', '.join(others)}" if others else ""),
                "break the cycle: every chain of leaders must end at a virtual leader"))
    reaches: dict[str, bool] = {}

    def reaches_virtual(node: str, path: frozenset[str]) -> bool:
        if node in virtual:
            return True
        if node in reaches:
            return reaches[node]
        if node in path or node not in edges:
            return False
        result = any(reaches_virtual(x, path | {node}) for x in edges[node]) if edges[node] else False
        reaches[node] = result
        return result

    for vessel in formation.vessels:
        if vessel.id not in cyclic and not reaches_virtual(vessel.id, frozenset()):
            findings.append(error(
                "structure.unreachable", vessel.id,
                f"vessel {vessel.id} does not reach a virtual leader through its leaders",
                "follow a virtual leader, or a vessel that reaches one"))
    return findings


def _follow_structure(vessel: Vessel, ids: set[str]) -> Iterable[Finding]:
    follow = vessel.follow
    vid = vessel.id
    for leader in follow.leaders:
        if leader == vid:
            yield error("structure.self-follow", vid, f"vessel {vid} follows itself",
                         "name another vessel or a virtual leader")
        elif leader not in ids:
            yield error("structure.unknown-leader", f"{vid}->{leader}",
                         f"vessel {vid} follows '{leader}', which is neither a leader nor a vessel",
                         "check the spelling, or add that leader")
    if isinstance(follow, LPsi):
        if len(follow.leaders) != 1:
            yield error("structure.leader-count", vid,
                         f"vessel {vid} has an l-psi relation with {len(follow.leaders)} leaders",
                         "l-psi follows exactly one leader; use l-l for two")
        if follow.l_m <= 0.0:
            yield error("structure.distance", vid,
                         f"vessel {vid} has l = {follow.l_m:g} m to {follow.leader}",
                         "distances must be positive")
        return
    assert isinstance(follow, LL)
    if len(follow.leaders) != 2:
        yield error("structure.leader-count", vid,
                     f"vessel {vid} has an l-l relation with {len(follow.leaders)} leaders",
                     "l-l follows exactly two distinct leaders")
    elif follow.leaders[0] == follow.leaders[1]:
        yield error("structure.same-leader", vid,
                     f"vessel {vid} names {follow.leaders[0]} as both of its l-l leaders",
                     "l-l needs two distinct leaders; use l-psi to follow one")
    if len(follow.l_m) != 2:
        yield error("structure.distance-count", vid,
                     f"vessel {vid} gives {len(follow.l_m)} distances for its l-l relation",
                     "give l_m = [l13, l23], one per leader")
    for leader, value in zip(follow.leaders, follow.l_m, strict=False):
        if value <= 0.0:
            yield error("structure.distance", vid,
                         f"vessel {vid} has l = {value:g} m to {leader}", "distances must be positive")


