"""References down the graph: each node's place in the steady formation, passed leader to follower.

A virtual leader's reference is its trajectory; a vessel's is the steady node its relation gives
when its leaders are on theirs (`formation_config.steady.follower_node`): the CG and heading as
Taylor jets, so that every derivative a follower needs is exact, however deep the graph. A vessel
computes its own reference from its leaders' references alone and publishes it beside its measured
state (`NUMBERS` floats); its followers take the feed-forward terms of their models from it
(`vessel.model.reference.leader_view`). Built this way, every reference equals the steady formation
of the virtual leaders (a test holds them equal), and no measurement noise enters any of them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from formation_config import jets
from formation_config.jets import Jet
from formation_config.model import Formation, Leader, Vessel
from formation_config.steady import NodeJet, evaluation_order, follower_node, leader_node
from vessel.model.geometry import PointKinematics

NUMBERS = 3 * (jets.ORDER + 1)  # cg_x, cg_y, heading: each value and its first ORDER derivatives / j!


def to_numbers(node: NodeJet) -> tuple[float, ...]:
    """A node at one instant as `NUMBERS` floats (for the wire)."""
    return tuple(float(x) for part in (node.cg_x, node.cg_y, node.heading) for x in part.c[:, 0])


def from_numbers(numbers: Sequence[float]) -> NodeJet:
    """The node `to_numbers` wrote."""
    k = jets.ORDER + 1
    c = np.asarray(numbers, dtype=float).reshape(3, k, 1)
    return NodeJet(Jet(c[0].copy()), Jet(c[1].copy()), Jet(c[2].copy()))


def advanced(node: NodeJet, age_s: float) -> NodeJet:
    """The node `age_s` seconds later along its Taylor series (exact for the jets' polynomial)."""
    if age_s == 0.0:
        return node
    k = jets.ORDER + 1
    shift = np.array([[math.comb(i, j) * age_s ** (i - j) if i >= j else 0.0 for i in range(k)]
                      for j in range(k)])
    return NodeJet(*(Jet(shift @ part.c) for part in (node.cg_x, node.cg_y, node.heading)))


def kinematics(node: NodeJet) -> PointKinematics:
    """The CG's position, velocity and acceleration and the heading's rates of a node at one instant."""
    x, y, h = node.cg_x, node.cg_y, node.heading
    return PointKinematics(float(x.value[0]), float(y.value[0]), float(x.rate[0]), float(y.rate[0]),
                           float(x.acceleration[0]), float(y.acceleration[0]), float(h.value[0]),
                           float(h.rate[0]), float(h.acceleration[0]))


def leader_reference(leader: Leader, t: float) -> NodeJet:
    """A virtual leader's reference at time t of its trajectory."""
    return leader_node(leader, np.array([t]))[1]


def vessel_reference(vessel: Vessel, leaders: Mapping[str, NodeJet | None]
                     ) -> tuple[NodeJet, tuple[float, float]] | None:
    """A vessel's reference and its reference control point, from its leaders' references (None
    where one is missing or the relation has no point there)."""
    refs = {x: leaders.get(x) for x in vessel.follow.leaders}
    if any(r is None for r in refs.values()):
        return None
    node, px, py, realisable = follower_node(vessel, refs)  # type: ignore[arg-type]
    if not bool(realisable[0]):
        return None
    return node, (float(px.value[0]), float(py.value[0]))


def formation_references(formation: Formation, t: float) -> tuple[dict[str, NodeJet], dict[str, tuple[float, float]]]:
    """Every node's reference at t, built leader to follower exactly as the vessels build theirs
    (through the wire's numbers), and every vessel's reference control point."""
    refs: dict[str, NodeJet | None] = {x.id: leader_reference(x, t) for x in formation.leaders}
    points: dict[str, tuple[float, float]] = {}
    for vessel in evaluation_order(formation):
        got = vessel_reference(vessel, refs)
        if got is None:
            refs[vessel.id] = None
            continue
        refs[vessel.id] = from_numbers(to_numbers(got[0]))
        points[vessel.id] = got[1]
    return {k: v for k, v in refs.items() if v is not None}, points
