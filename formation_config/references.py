"""References down the graph: each node's place in the steady formation, passed leader to follower.

A virtual leader's reference is its trajectory; a vessel's is the steady node its relation gives
when its leaders are on theirs (`formation_config.instant.follower_instant`, the one-instant form of
`formation_config.steady.follower_node`): the CG and heading as Taylor jets, so that every
derivative a follower needs is exact, however deep the graph. A vessel computes its own reference
from its leaders' references alone and publishes it beside its measured state (`NUMBERS` floats);
its followers take the feed-forward terms of their models from it
(`vessel.model.reference.leader_view`). Built this way, every reference equals the steady formation
of the virtual leaders (a test holds them equal), and no measurement noise enters any of them.
References are jets on plain floats (`formation_config.instant.Reference`): a node builds one every
tick, and on one instant floats cost a tenth of one-sample arrays.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

from formation_config import jets
from formation_config.instant import Reference, Sample, follower_instant, leader_instant, numbers, sample_at
from formation_config.instant import from_numbers as _from_numbers
from formation_config.model import Formation, Leader, Vessel
from formation_config.steady import evaluation_order
from vessel.model.geometry import PointKinematics

NUMBERS = 3 * (jets.ORDER + 1)  # cg_x, cg_y, heading: each value and its first ORDER derivatives / j!


def to_numbers(node: Reference) -> tuple[float, ...]:
    """A node at one instant as `NUMBERS` floats (for the wire)."""
    return numbers(node)


def from_numbers(values: Sequence[float]) -> Reference:
    """The node `to_numbers` wrote."""
    return _from_numbers(values)


def _shift_matrix(age_s: float) -> tuple[tuple[float, ...], ...]:
    k = jets.ORDER + 1
    return tuple(tuple(math.comb(i, j) * age_s ** (i - j) for i in range(j, k)) for j in range(k))


def advanced(node: Reference, age_s: float) -> Reference:
    """The node `age_s` seconds later along its Taylor series (exact for the jets' polynomial)."""
    if age_s == 0.0:
        return node
    m = _shift_matrix(age_s)

    def carried(c: tuple[float, ...]) -> tuple[float, ...]:
        return tuple(math.fsum(w * c[j + i] for i, w in enumerate(row)) for j, row in enumerate(m))

    return Reference(carried(node.cg_x), carried(node.cg_y), carried(node.heading))


def kinematics(node: Reference) -> PointKinematics:
    """The CG's position, velocity and acceleration and the heading's rates of a node at one instant."""
    x, y, h = node.cg_x, node.cg_y, node.heading
    return PointKinematics(x[0], y[0], x[1], y[1], 2.0 * x[2], 2.0 * y[2], h[0], h[1], 2.0 * h[2])


def leader_reference(leader: Leader, t: float, sample: Sample | None = None) -> Reference:
    """A virtual leader's reference at time t of its trajectory (`sample`: its trajectory's sample
    at t, where the caller has it already)."""
    return leader_instant(leader, sample_at(leader.trajectory, t) if sample is None else sample)


def vessel_reference(vessel: Vessel, leaders: Mapping[str, Reference | None]
                     ) -> tuple[Reference, tuple[float, float]] | None:
    """A vessel's reference and its reference control point, from its leaders' references (None
    where one is missing or the relation has no point there)."""
    refs: dict[str, Reference] = {}
    for x in vessel.follow.leaders:
        ref = leaders.get(x)
        if ref is None:
            return None
        refs[x] = ref
    node, px, py, realisable = follower_instant(vessel, refs)
    if not realisable:
        return None
    return node, (px[0], py[0])


def formation_references(formation: Formation, t: float, samples: Mapping[str, Sample] | None = None,
                         order: Sequence[Vessel] | None = None,
                         moved: Callable[[dict[str, Reference]], dict[str, Reference]] | None = None
                         ) -> tuple[dict[str, Reference], dict[str, tuple[float, float]]]:
    """Every node's reference at t, built leader to follower exactly as the vessels build theirs
    (the wire carries the floats unchanged), and every vessel's reference control point.
    `samples`: the virtual leaders' trajectory samples at t, and `order` the formation's
    `evaluation_order`, where the caller has them; `moved`: what becomes of the virtual leaders'
    references (the fleet's shift from its plan while it gives way, `swarm.core.fleet_pilot`)."""
    planned = {x.id: leader_reference(x, t, None if samples is None else samples[x.id]) for x in formation.leaders}
    refs: dict[str, Reference | None] = dict(planned if moved is None else moved(planned))
    points: dict[str, tuple[float, float]] = {}
    for vessel in evaluation_order(formation) if order is None else order:
        got = vessel_reference(vessel, refs)
        if got is None:
            refs[vessel.id] = None
            continue
        refs[vessel.id] = got[0]
        points[vessel.id] = got[1]
    return {k: v for k, v in refs.items() if v is not None}, points
