"""What the nodes of the in-process engine exchange in a tick: the state each publishes, a leader as
each of its followers sees it, and the supervisor's traffic advisories on those states.

`sim_harness.engine.run` calls these once a tick, between measuring the hulls and the followers'
control, in the order a lockstep run keeps: a node's state reaches its followers in the same tick,
a cut link carries nothing, and an advisory is heard from the next tick.
"""

from __future__ import annotations

from collections.abc import Mapping, Set
from typing import Protocol

from formation_config.instant import Reference, Sample, body_state_of
from formation_config.model import Formation
from formation_config.references import kinematics
from sim_harness.engine_live import World as LiveWorld
from sim_harness.plant import Measurement
from swarm.core.fleet_pilot import body_of
from swarm.core.leaders import Seen, seen_reference
from swarm.core.lost import LostHulls
from swarm.core.traffic import TrafficBook, TrafficRule
from vessel.control.stack import ControlStack
from vessel.model.dynamics import BodyAcceleration, HullState

Published = dict[str, tuple[HullState, BodyAcceleration, Reference | None]]  # a node's state, its reference


class World(LiveWorld, Protocol):
    """What this module needs of the engine's world (`sim_harness.engine.SimWorld`, which imports
    this module): its hulls, the vessels whose computers are dead, and the nodes whose link is cut."""

    @property
    def dead(self) -> set[str]: ...

    @property
    def cut(self) -> Set[str]: ...


def published_states(world: World, formation: Formation, samples: Mapping[str, Sample],
                     measured: Mapping[str, Measurement], refs: Mapping[str, Reference], order: list[str],
                     references: bool, shifted: bool = False) -> Published:
    """What each node publishes this tick, as its followers see it: virtual leaders their
    trajectories (their references, where the fleet's shift has moved them: `shifted`), vessels (in
    evaluation order) their measured states with their references. A dead computer publishes
    nothing; its card goes neutral."""
    published: Published = {}
    for leader in formation.leaders:
        lead = refs[leader.id]
        body = body_of(kinematics(lead)) if shifted else body_state_of(samples[leader.id])
        published[leader.id] = (*body, lead)
    for vid in order:
        if vid in world.dead:
            continue
        m = measured[vid]
        # The vessel's reference from its leaders' as received (a node without one of them has
        # none); that is the chain's, already computed, to the bit.
        ref = refs.get(vid)
        received = all(x in published and published[x][2] is not None and x not in world.cut
                       for x in world.boats[vid].vessel.follow.leaders) and vid not in world.cut
        own = ref if ref is not None and received and references else None
        published[vid] = (m.state, m.accel, own)
    return published


def seen_leader(views: dict[tuple[str, float], Seen], published: Published, formation: Formation, x: str,
                feedback: float) -> Seen:
    """Leader x as a follower with `feedback` sees it this tick (`seen_reference`'s view, once per
    tick for every follower that sees it the same way)."""
    got = views.get((x, feedback))
    if got is None:
        got = views[x, feedback] = seen_reference(*published[x], 0.0, formation.control_distance(x), feedback)
    return got


def advise(rule: TrafficRule, books: dict[str, TrafficBook], lost: LostHulls, world: World,
           ctls: dict[str, ControlStack], published: Published, t: float) -> None:
    """The supervisor's traffic rule at one of its sampling ticks, on what it hears of the tick's
    states: each advisory goes into the book of the boat that gives way, heard from the next tick."""
    sampled = {x: (t, p[0]) for x, p in published.items() if x not in world.cut}
    for advisory in rule.advise(sampled, None, {x: ctls[x].state.mode.value for x in sampled if x in ctls},
                                lost.update(sampled, world.dead, _forces(ctls, sampled))):
        books.setdefault(advisory.give_way, TrafficBook()).offer(advisory)


def _forces(ctls: dict[str, ControlStack], sampled: Mapping[str, object]) -> dict[str, tuple[float, float]]:
    """The sampled vessels' disturbance estimates (surge, sway [N]), where they have an observer:
    a lost hull's drift is predicted from its last one (`swarm.core.lost`)."""
    return {x: (o.estimate.surge_n, o.estimate.sway_n) for x in sampled if x in ctls
            and (o := ctls[x].observer) is not None}
