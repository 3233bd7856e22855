"""The world process in real time (`swarm sim run --clock realtime`): the scenario's hulls tick on
the wall clock, each vessel's latest command taken as it stands when its period is up.

Tick k starts at the leaders' t = 0 plus k periods (sped up by `speed_up`): the world publishes
every living vessel's navigation and the clock, lets the period pass, takes the acts and telemetry
that came in meanwhile, records every vessel and integrates with the newest command of each (at
rest if it has sent none). A tick whose period had passed before it was due is counted as missed.
The world keeps the vessels' telemetry for their leader ages and for the records of a boat whose
acts carry none (a hardware-in-the-loop card), and each vessel's own error beside the true one.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import zenoh

from formation_config.model import Formation
from sim_harness.engine import RunSettings, planned
from sim_harness.scenarios import Scenario
from sim_harness.world import WorldProcess, has_record
from swarm.wire import codec
from vessel.control.modes import Mode

START_UP_TICKS = 40  # leader ages are taken from this tick on, past the start-up


class RealtimeWorld(WorldProcess):
    clock_mode = "realtime"

    def __init__(self, session: zenoh.Session, scenario: Scenario, settings: RunSettings, out: Path,
                 timeout_s: float = 10.0, wait_for: tuple[str, ...] = (), pids: dict[str, int] | None = None,
                 speed_up: float = 1.0, epoch_wall: float | None = None) -> None:
        super().__init__(session, scenario, settings, out, timeout_s, wait_for, pids)
        self.speed_up = speed_up
        self.epoch_wall = epoch_wall  # the leaders' t = 0 on the wall clock
        self._latest_act: dict[str, codec.Act] = {}
        self._latest_tel: dict[str, codec.Telemetry] = {}

    def _ticks(self, stop: threading.Event) -> None:
        needed = self._needed()
        self._wait(lambda: needed <= self.bus.alive,
                   lambda: "not up: " + ", ".join(sorted(needed - self.bus.alive)), stop, self.timeout_s * 3)
        world = self.world
        dt = world.dt
        start = time.monotonic()
        self._announce("sim.start")
        if self.epoch_wall is not None:  # tick 0 at the leaders' t = 0
            start += self.epoch_wall - time.time()
            stop.wait(max(0.0, start - time.monotonic()))
        self.reported = {vid: [] for vid in self.vessels}  # to set beside the true error
        for k in range(world.ticks + 1):
            if stop.is_set():
                break
            t = k * dt
            f = self._carry_out(world.apply_events(t), t)
            for vid, m in world.measure().items():
                if vid in world.dead:
                    continue
                self.bus.nav[vid].put(codec.encode(codec.Nav(vid, k, t, m.state, m.accel)))
            self.bus.clock.put(codec.encode(codec.Clock(k, t)))
            remaining = start + (k + 1) * dt / self.speed_up - time.monotonic()
            if remaining < 0.0:
                self.missed_ticks += 1
            stop.wait(max(0.0, remaining))
            self._take_news(k)
            self._record_tick(t, f)
            if not self._advance(k, t, self._latest_act):
                break
        self._end(start)

    def _take_news(self, k: int) -> None:
        """The acts and telemetry that came in during tick k's period: each vessel's newest kept,
        and (past start-up) the oldest leader state each telemetry saw."""
        for tick in sorted(self.bus.acts):
            self._latest_act.update(self.bus.acts.pop(tick))
        for tick in sorted(self.bus.telemetry):
            for tel in self.bus.telemetry.pop(tick).values():
                self._latest_tel[tel.id] = tel
                ages = [a for a in tel.leader_ages_s.values() if math.isfinite(a)]
                if ages and k > START_UP_TICKS:
                    self.leader_ages.append(max(ages))

    def _record_tick(self, t: float, f: Formation) -> None:
        """Every vessel's record at t: its act's record of its tick where it has one; else (a card
        bridge's) its newest telemetry; idle where it has sent neither, at rest where it is dead."""
        world = self.world
        nan2 = (math.nan, math.nan)
        refs, slots, virtual, _, _ = planned(self.watch, f, t)
        self.tell_contacts(t)
        truth = world.truth(virtual, refs)
        for vid in self.vessels:
            act = self._latest_act.get(vid)
            rec: codec.Act | codec.Telemetry | None = (act if act is not None and has_record(act)
                                                       else self._latest_tel.get(vid))
            self.reported[vid].append(math.nan if rec is None or vid in world.dead else rec.error_m)
            if vid in world.dead:
                world.record_dead(vid, t, truth, None, slots)
                continue
            if rec is None:
                world.record(vid, t, Mode.IDLE, 0.0, 0.0, False, nan2, nan2, nan2, nan2, False, False, truth,
                             None, slots)
                continue
            self._record(vid, t, rec, truth, None, slots)
