"""A scenario's events on processes, as the world carries them out (`sim_harness.world`).

- kill: the vessel's (or the supervisor's) process gets SIGKILL, as a boat's computer dies;
- restart: the world asks its launcher to start the vessel's process again (a line `restart ID` on
  its stdout, which the launcher reads) and waits for its token before the tick's navigation, so
  that its subscriptions are in place for the states of that tick;
- cut, heal: the node's link emulator gets SIGUSR1 or SIGUSR2;
- apply: the supervisor is asked with the run's time, and announces the version to the vessels.

In lockstep the world also gives the traffic advisories (`swarm.core.traffic`) in the supervisor's
place, tick by tick as the in-process engine does, so that the two engines still agree bit for bit:
on every sampling tick, once the tick's acts are in, the rule on the states the vessels published
(the world's navigation of that tick) and the modes their acts carry; a `Traffic` message of that
tick goes out whether it names anyone or not (each lockstep node waits for it before the next tick),
empty once the supervisor is killed.

The world keeps its own copy of the live formation (the nodes repair and switch by the same rules),
only to take each record's slot and desired point from the version in force.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import zenoh

from formation_config.instant import body_state_of
from formation_config.live import LiveFormation
from formation_config.model import Formation
from sim_harness.engine import SimWorld, leader_samples
from sim_harness.environment import Event
from sim_harness.plant import Measurement
from sim_harness.world_bus import WORLD_ID, WorldBus
from swarm.core.lost import LostHulls
from swarm.core.traffic import TrafficRule, describe
from swarm.roles.versions import ask_apply
from swarm.wire import codec
from swarm.wire.keys import SUPERVISOR_ID
from swarm.wire.messages import Advisory
from vessel.errors import SwarmError
from vessel.model.geometry import control_point

RESTART = "restart"  # the world's request to its launcher: 'restart ID'


class WorldEvents:
    """The events part of the world process (mixed into `sim_harness.world.WorldProcess`)."""

    session: zenoh.Session
    fleet: str
    world: SimWorld
    live: LiveFormation
    pids: dict[str, int]
    timeout_s: float
    bus: WorldBus
    _stop: threading.Event
    _traffic: TrafficRule  # the supervisor's rule, applied here in lockstep
    _lost: LostHulls  # the dead vessels' hulls, kept clear of as the supervisor would

    def _wait(self, done: Any, what: Any, stop: threading.Event, timeout_s: float) -> None:
        raise NotImplementedError

    def _advise(self, k: int, t: float, formation: Formation, measured: dict[str, Measurement],
                acts: dict[str, codec.Act]) -> None:
        """Tick k's traffic advisories, published on the traffic key, with an alert per new pair."""
        w, rule = self.world, self._traffic
        if rule.formation is not formation:
            rule.set_formation(formation)
        advisories: list[Advisory] = []
        if SUPERVISOR_ID not in w.dead:
            samples = leader_samples(formation, t)
            heard = {x.id: (t, body_state_of(samples[x.id])[0]) for x in formation.leaders}
            heard.update({vid: (t, measured[vid].state) for vid in acts if vid not in w.dead})
            heard = {x: v for x, v in heard.items() if x not in w.cut}
            advisories = rule.advise(heard, dict.fromkeys(heard, k), {x: acts[x].mode for x in heard if x in acts},
                                     self._lost.update(heard, w.dead, _forces(acts, heard)))
            for a in rule.first_named:
                self.bus.alerts.put(codec.encode(codec.Alert(WORLD_ID, time.time(), "warning", "traffic",
                                                             describe(a, rule.separation_m))))
        self.bus.traffic.put(codec.encode(codec.Traffic(k, t, tuple(advisories))))

    def _carry_out(self, events: list[Event], t: float) -> Formation:
        """A scenario's events on processes: a killed vessel's process dies (SIGKILL), as a boat's
        computer would; a cut or healed link is its emulator's (SIGUSR1 cuts, SIGUSR2 heals). Returns
        the formation in force at t: the nodes repair the graph themselves, by the same rule."""
        changed: set[str] = set()
        for event in events:
            if event.kill is not None:
                self.live.lose(event.kill, t)
            if event.restart is not None:  # the launcher starts the vessel's process again
                vid = event.restart
                print(f"{RESTART} {vid}", flush=True)
                self._wait(lambda vid=vid: vid in self.bus.alive, lambda vid=vid: f"{vid} did not come back",
                           self._stop, self.timeout_s * 3)
                changed |= self.live.restart(vid, t)
            if event.apply is not None:
                self._apply(event.apply, t)
            for node, pid, sig in ((event.kill, self.pids.get(event.kill or ""), signal.SIGKILL),
                                   (event.cut, self.pids.get(f"{event.cut}-link"), signal.SIGUSR1),
                                   (event.heal, self.pids.get(f"{event.heal}-link"), signal.SIGUSR2)):
                if node is not None and pid is not None:
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(pid, sig)
        for vid in changed | self.live.tick(t):  # the relation the records measure each desired point with
            self.world.boats[vid].vessel = self.live.current.vessel(vid)
        return self.live.current

    def _apply(self, new: Formation, t: float) -> None:
        """An operator's new version at t: the supervisor is asked (with the run's time, so that its
        switch time is on the run's clock) and announces it to the vessels; the world's own copy of
        the live formation takes the same decision by the same rule, for the records' slots."""
        w = self.world
        points = {vid: control_point(b.plant.state, b.vessel.settings.d_m) for vid, b in w.boats.items()
                  if vid not in w.dead}
        accepted = self.live.apply(new, t, points)
        try:
            text = Path(new.source).read_text("utf-8")
        except OSError as exc:
            raise SwarmError(f"cannot read the applied formation '{new.source}': {exc}") from None
        answer = ask_apply(self.session, self.fleet, text, self.timeout_s, at=t)
        if answer is None or bool(answer.get("accepted")) != accepted:
            print(f"world: t = {t:.2f} s: the supervisor's answer to the applied version ({answer}) is not the "
                  f"world's ({'accepted' if accepted else 'refused'})", file=sys.stderr, flush=True)



def _forces(acts: dict[str, codec.Act], heard: Mapping[str, object]) -> dict[str, tuple[float, float]]:
    """The heard vessels' disturbance estimates, from their acts of the tick (`swarm.core.lost`)."""
    return {x: w for x in heard if x in acts and (w := acts[x].w_hat) is not None}
