"""The world process: every hull of a scenario in one shared environment, over Zenoh.

Lockstep (DESIGN.md): for tick k the world publishes each vessel's navigation on sim/<id>/nav and
the clock on sim/clock (the virtual leaders publish their states of tick k on it); each vessel node
computes tick k once its leaders' states for k are in and answers on sim/<id>/act; once every act
(and telemetry) of tick k is in, the world integrates to k + 1. A vessel that does not answer within
the timeout is named and the run stops. The arithmetic is `sim_harness.engine.SimWorld`'s, so a
lockstep run equals the in-process engine for the same scenario and seed.

A vessel's act carries what the world records of its tick (mode, outputs, s, k, flags: codec
version 5), so the world takes no telemetry in lockstep (telemetry goes out at the formation's
lower `telemetry_hz`); in real time it takes the vessels' telemetry for their leader ages, and for
the records of a boat whose acts carry none (a hardware-in-the-loop card).

In lockstep the world also publishes, once a tick is recorded, one `WorldTruth` on vessel/world/truth:
every hull's true state and accelerations, every vessel's true propeller speed and rudder angle, and
the act it recorded of each living vessel. The recorder keeps it as it comes (one message a tick),
so that a report of the recording computes from the same quantities as `series.npz`. A lockstep
vessel's act also carries its state of the tick as it put it on its key (codec version 7), and the
truth carries it on in that vessel's record, undecoded: the recorder then takes the vessels' states
from the truth, not a delivery of each (up to `codec.TRUTH_STATES_MAX_VESSELS` vessels; with more,
the truth carries none, so that it stays within a payload's bound).

At the end the world writes `series.npz` and `metrics.json` into its output folder.

`WorldProcess` is what the world is on either clock and `LockstepWorld` how it ticks in lockstep;
`sim_harness.world_realtime.RealtimeWorld` ticks on the wall clock. What the world declares on its
session and what comes in is `sim_harness.world_bus`; a scenario's kill, restart, cut, heal and
apply events, and the lockstep traffic advisories, are `sim_harness.world_events`.
"""

from __future__ import annotations

import json
import math
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import zenoh

from formation_config.live import LiveFormation
from sim_harness.engine import CHANNELS, MODES, RunSettings, SimWorld, Truth, planned
from sim_harness.metrics import run_metrics
from sim_harness.scenarios import Scenario
from sim_harness.world_bus import WORLD_ID, WorldBus
from sim_harness.world_events import WorldEvents
from swarm.core.contact_tracks import contacts_at
from swarm.core.fleet_watch import FleetWatch, report_of
from swarm.core.lost import LostHulls
from swarm.core.traffic import TrafficRule
from swarm.roles.leader import CLOCK_EVERY_TICKS
from swarm.wire import codec, keys
from vessel.control.modes import Mode
from vessel.errors import SwarmError
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.propulsion import ActuatorCommand

PROGRESS = "simulated"  # the world's progress lines: 'simulated T of TOTAL s'


def link_metrics(series: dict[str, Any], reported: list[float] | None) -> dict[str, Any]:
    """Mode changes a minute after the first entry into formation, and (real time) the mean error
    the vessel reported against the true one over its formation ticks from 10 s after that entry."""
    modes = np.asarray(series["mode"])
    t = np.asarray(series["t"])
    formation = modes == float(MODES.index(Mode.FORMATION))
    if not formation.any():
        return {"mode_changes_per_min": None, "true_error_mean_m": None, "reported_error_mean_m": None}
    entry = int(np.argmax(formation))
    span_min = max(1e-9, (t[-1] - t[entry]) / 60.0)
    changes = int(np.count_nonzero(np.diff(modes[entry:]) != 0))
    out: dict[str, Any] = {"mode_changes_per_min": changes / span_min, "true_error_mean_m": None,
                           "reported_error_mean_m": None}
    if reported is not None and len(reported) == len(t):
        rep = np.asarray(reported, dtype=float)
        err = np.asarray(series["error"], dtype=float)
        use = formation & (t >= t[entry] + 10.0) & np.isfinite(rep) & np.isfinite(err)
        if use.any():
            out["true_error_mean_m"] = float(err[use].mean())
            out["reported_error_mean_m"] = float(rep[use].mean())
    return out


class LockstepTimeout(SwarmError, TimeoutError):
    """A vessel did not answer a tick in time."""


@dataclass(frozen=True, slots=True)
class _Pending:
    """A lockstep tick whose acts are in and whose records wait (done while the vessels compute the next)."""
    k: int
    t: float
    alive: list[str]
    truth: Truth
    snaps: dict[str, tuple[float, ...]]
    slots: dict[str, tuple[float, float]]
    accels: dict[str, BodyAcceleration]
    acts: dict[str, codec.Act]


def has_record(act: codec.Act) -> bool:
    """Whether the act carries its node's record of the tick (a vessel node's does; a card bridge's not)."""
    return bool(act.flags & codec.FLAG_RECORD)


class WorldProcess(WorldEvents, ABC):
    """What the world process is on either clock: the scenario's hulls (`SimWorld`) and live
    formation, its session (`WorldBus`), the records of each tick, the run's files at the end. How
    it ticks is its kind's: `LockstepWorld` below, or `sim_harness.world_realtime.RealtimeWorld`."""

    clock_mode: ClassVar[str]

    def __init__(self, session: zenoh.Session, scenario: Scenario, settings: RunSettings, out: Path,
                 timeout_s: float = 10.0, wait_for: tuple[str, ...] = (), pids: dict[str, int] | None = None) -> None:
        self.pids = pids or {}  # vessel processes, for kill events
        # The formation in force, as the nodes repair it after a kill (formation_config.live): the
        # slots that truth and shape errors are taken against, and the version log of the result.
        self.live = LiveFormation(scenario.formation, scenario.formation)
        self._traffic = TrafficRule(scenario.formation)  # lockstep: the supervisor's traffic rule (world_events)
        self._lost = LostHulls(scenario.formation)  # ... and the dead vessels' hulls it keeps boats clear of
        self.session = session
        self.scenario = scenario
        self.world = SimWorld(scenario.formation, settings)
        self.watch = FleetWatch(scenario.formation, settings.contacts, settings.colregs)  # other craft, as in-process
        self.out = out
        self.timeout_s = timeout_s
        self.fleet = scenario.formation.fleet
        self.vessels = [v.id for v in scenario.formation.vessels]
        self.truth_states = len(self.vessels) <= codec.TRUTH_STATES_MAX_VESSELS  # the vessels' states in the truth
        self.wait_for = wait_for
        self.completed_ticks = 0
        self.loop_wall_s = 0.0
        self.missed_ticks = 0  # realtime: ticks whose period had already passed when they were due
        self.leader_ages: list[float] = []  # realtime: the oldest leader state a vessel saw, per telemetry
        self.reported: dict[str, list[float]] = {}  # realtime: each vessel's own error_m, a row per record
        self._next_progress = 0.0

    def start(self) -> None:
        self.bus = WorldBus(self.session, self.fleet, self.vessels, telemetry=self.clock_mode == "realtime")

    def _wait(self, done: Any, what: Any, stop: threading.Event, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not done():
            if stop.is_set():
                raise LockstepTimeout("stopped")
            if time.monotonic() > deadline:
                raise LockstepTimeout(what())
            self.bus.changed.wait(0.05)
            self.bus.changed.clear()

    def run(self, stop: threading.Event) -> None:
        self._stop = stop
        try:
            self._ticks(stop)
        finally:
            self.bus.close()

    @abstractmethod
    def _ticks(self, stop: threading.Event) -> None:
        """Wait for every node, run every tick of the scenario, then `_end`."""

    def _needed(self) -> set[str]:
        """The nodes to wait for before tick 0: every leader and vessel, and the launcher's others."""
        return {x.id for x in self.scenario.formation.leaders} | set(self.vessels) | set(self.wait_for)

    def _record(self, vid: str, t: float, rec: codec.Act | codec.Telemetry, truth: Truth,
                snap: tuple[float, ...] | None, slots: dict[str, tuple[float, float]]) -> None:
        flags = rec.flags
        self.world.record(vid, t, Mode(rec.mode), rec.n_rps, rec.alpha_rad, bool(flags & codec.FLAG_SATURATED),
                          rec.outputs, rec.desired, rec.s, rec.k, bool(flags & codec.FLAG_SLIDING),
                          bool(flags & codec.FLAG_DET_LOW), truth, snap, slots)

    def tell_contacts(self, t: float) -> None:
        """The scenario's scripted craft at t on the fleet's contact keys, for the live view and the
        recording (the leaders know them from the scenario itself)."""
        for c in contacts_at(self.watch.tracks, t):
            self.session.put(keys.contact(self.fleet, c.id), codec.encode(report_of(c, t)))

    def _announce(self, code: str) -> None:
        """The run's start (with the ticks it will run) and end, as alerts of the world: a recording
        then tells a run that ended from one that was cut."""
        w = self.world
        text = (f"{self.clock_mode} run of {w.ticks + 1} ticks at {self.scenario.formation.rate_hz:g} Hz "
                f"({w.ticks * w.dt:g} s)" if code == "sim.start" else f"{self.completed_ticks} ticks done")
        self.bus.alerts.put(codec.encode(codec.Alert(WORLD_ID, time.time(), "info", code, text)))

    def _progress(self, t: float) -> None:
        """A line on stdout (the launcher's log of the world, which it reads for its progress display)
        at most twice a second, and at the last tick."""
        now = time.monotonic()
        if now >= self._next_progress or self.completed_ticks > self.world.ticks:
            self._next_progress = now + 0.5
            print(f"{PROGRESS} {t:.3f} of {self.world.ticks * self.world.dt:.3f} s", flush=True)

    def _advance(self, k: int, t: float, acts: Mapping[str, codec.Act]) -> bool:
        """Tick k done: counted and told; then (False at the run's last tick) the plants integrated
        over the period with each boat's act (a dead or silent boat's actuators at rest)."""
        world = self.world
        self.completed_ticks = k + 1
        self._progress(t)
        if k == world.ticks:
            return False
        world.integrate({vid: ActuatorCommand(acts[vid].n_rps, acts[vid].alpha_rad)
                         if vid in acts and vid not in world.dead else ActuatorCommand(0.0, 0.0)
                         for vid in self.vessels})
        return True

    def _end(self, began: float) -> None:
        self.loop_wall_s = time.monotonic() - began
        self._announce("sim.end")
        self.write()

    def write(self) -> None:
        result = replace(self.world.result(), formation=self.live.current)
        result.log.extend(self.live.log)
        self.out.mkdir(parents=True, exist_ok=True)
        np.savez(self.out / "series.npz", **{f"{vid}/{c}": result.series[vid][c]  # type: ignore[arg-type]
                                              for vid in result.series for c in CHANNELS})
        metrics = run_metrics(result)
        for vid, m in metrics.items():
            m.update(link_metrics(result.series[vid], self.reported.get(vid)))
        ages = sorted(self.leader_ages)
        (self.out / "metrics.json").write_text(json.dumps(
            {"followers": metrics, "ticks": self.completed_ticks, "rejected": self.bus.rejected,
             "loop_wall_s": self.loop_wall_s, "missed_ticks": self.missed_ticks,
             "leader_age_p99_s": ages[int(0.99 * (len(ages) - 1))] if ages else None},
            indent=2, default=lambda x: None if isinstance(x, float) and math.isnan(x) else x) + "\n")


class LockstepWorld(WorldProcess):
    """Tick k once every act of tick k - 1 is in (the module's docstring): a run equal to the
    in-process engine's for the same scenario and seed."""

    clock_mode = "lockstep"

    def _ticks(self, stop: threading.Event) -> None:
        needed = self._needed()
        self._wait(lambda: needed <= self.bus.alive,
                   lambda: f"not up after {self.timeout_s * 3:g} s: "
                   + ", ".join(sorted(needed - self.bus.alive)), stop, self.timeout_s * 3)
        world = self.world
        dt = world.dt
        began = time.monotonic()
        self._announce("sim.start")
        pending: _Pending | None = None
        for k in range(world.ticks + 1):
            t = k * dt
            f = self._carry_out(world.apply_events(t), t)
            alive = [v for v in self.vessels if v not in world.dead]
            measured = world.measure()
            for vid in alive:
                m = measured[vid]
                self.bus.nav[vid].put(codec.encode(codec.Nav(vid, k, t, m.state, m.accel)))
            if k % CLOCK_EVERY_TICKS == 0:
                self.bus.clock.put(codec.encode(codec.Clock(k, t)))
            if k % round(f.rate_hz) == 0:
                self.tell_contacts(t)
            # While the vessels compute tick k: finish the records of tick k-1 and take tick k's
            # truth and snapshot (the hulls do not move before every act of k is in), so that once the
            # acts are in only the integration stands between them and the next navigation.
            if pending is not None:
                self._finish(pending, stop)
            refs, slots, virtual, _, _ = planned(self.watch, f, t)
            truth = world.truth(virtual, refs)
            snaps = {vid: world.snapshot(vid, truth) for vid in self.vessels}
            accels = {vid: world.boats[vid].plant.acceleration() for vid in self.vessels}
            self.bus.need = (k, len(alive))
            self._wait(lambda k=k, alive=alive: all(v in self.bus.acts.get(k, {}) for v in alive),
                       lambda k=k, alive=alive: f"tick {k}: no command from "
                       + ", ".join(v for v in alive if v not in self.bus.acts.get(k, {})), stop, self.timeout_s)
            acts = self.bus.acts.pop(k, {})
            if k % f.telemetry_every == 0:  # the supervisor's traffic rule, at its sampling ticks
                self._advise(k, t, f, measured, acts)
            pending = _Pending(k, t, alive, truth, snaps, slots, accels, acts)
            if not self._advance(k, t, acts):
                break
        if pending is not None:
            self._finish(pending, stop)
        self._end(began)

    def _finish(self, p: _Pending, stop: threading.Event) -> None:
        """Record tick p.k from the vessels' acts, and publish its truth."""
        hulls, actuators, records = [], [], []
        for vid in self.vessels:
            snap = p.snaps[vid]
            hulls.append(codec.Nav(vid, p.k, p.t, HullState(*snap[:6]), p.accels[vid]))
            actuators.append(codec.Act(vid, p.k, snap[12], snap[13]))
            if vid not in p.alive:
                self.world.record_dead(vid, p.t, p.truth, p.snaps[vid], p.slots)
                continue
            act = p.acts[vid]
            records.append(act if self.truth_states or act.state_payload is None else replace(act, state_payload=None))
            self._record(vid, p.t, p.acts[vid], p.truth, snap, p.slots)
        self.bus.truth.put(codec.encode(codec.WorldTruth(p.k, p.t, tuple(hulls), tuple(actuators), tuple(records))))
