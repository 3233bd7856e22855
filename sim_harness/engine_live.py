"""The in-process engine's live formation: what a tick's events and the repair rule do to the graph.

`sim_harness.engine` calls `live_changes` at the start of every tick: a killed vessel is lost (its
followers repair the graph once the formation's delay has passed, `formation_config.live`), a
restarted one joins at a free slot with a new control stack, an applied version is scheduled, and
every stack whose relation changed is switched to its new one.
"""

from __future__ import annotations

from collections.abc import Mapping, Set
from typing import Protocol

from formation_config.live import LiveFormation
from formation_config.model import Vessel
from sim_harness.environment import Event
from sim_harness.plant import Plant
from swarm.core.control import ControlOptions, control_stack
from vessel.control.stack import ControlStack
from vessel.model.geometry import control_point


class Hull(Protocol):
    """What this module needs of one of the engine's boats (`sim_harness.engine.Boat`)."""

    vessel: Vessel

    @property
    def plant(self) -> Plant: ...


class World(Protocol):
    """What this module needs of the engine's world (`sim_harness.engine.SimWorld`, which imports
    this module): its hulls by vessel id, and the vessels whose computers are dead."""

    @property
    def boats(self) -> Mapping[str, Hull]: ...

    @property
    def dead(self) -> Set[str]: ...


def formation_ids(live: LiveFormation) -> set[str]:
    return {v.id for v in live.current.vessels}


def live_changes(world: World, live: LiveFormation, ctls: dict[str, ControlStack], events: list[Event],
                 t: float, options: ControlOptions, repair: bool, starting: set[str]) -> bool:
    """Carry out what the tick's events and the repair rule do to the formation (`formation_config.live`):
    stacks switched to their new relations, a restarted vessel given a new stack and started (added
    to `starting`). True when the formation in force changed."""
    changed: set[str] = set()
    version = live.version
    for event in events:
        if event.kill is not None and repair:
            live.lose(event.kill, t)
        if event.restart is not None:
            vid = event.restart
            changed |= live.restart(vid, t)
            if vid in formation_ids(live):
                world.boats[vid].vessel = live.current.vessel(vid)
                ctls[vid] = control_stack(world.boats[vid].vessel, live.current.rate_hz, options,
                                          min_separation_m=live.current.checks.min_separation_m)
                starting.add(vid)
                changed.discard(vid)
        if event.apply is not None:
            points = {vid: control_point(b.plant.state, b.vessel.settings.d_m)
                      for vid, b in world.boats.items() if vid not in world.dead}
            live.apply(event.apply, t, points)
    changed |= live.tick(t)
    for vid in changed:
        if vid in formation_ids(live) and vid not in starting:
            world.boats[vid].vessel = live.current.vessel(vid)
            ctls[vid].switch(world.boats[vid].vessel.follow_spec())
    return live.version != version
