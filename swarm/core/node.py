"""The vessel node's tick pipeline, without a transport (DESIGN.md, the vessel node).

read navigation -> own state -> latest leader states (aged, predicted to now) -> mode machine ->
controller -> (n, alpha), limits applied once by the stack -> hardware -> publish state, telemetry.

The core talks to the network through a `Bus` (`swarm.core.bus`) and to the boat through
`Hardware` (`swarm.core.boat`). Bus callbacks only store; a bad payload is counted and dropped. The
leaders listened to, and the states taken from them, are the node's book (`swarm.core.book`). A
leader's age is the synchronised clock now minus its state's sender time, and it is predicted over
that age; it is stale past the file's `stale_periods` periods plus its `link_latency_s`, or when its
presence has gone, and fresh again after a hold (`swarm.core.leaders`). States are accepted by
`swarm.core.sequence`'s rule. Commands wait in a bounded queue (`swarm.core.commands`) and take
effect one a tick. Alerts are raised once per cause, not once per tick. The node keeps its place in
the live formation itself (`swarm.core.relation`): it repairs the graph when a leader is lost and
switches at an announced version's time, re-entering formation through the planner. What goes
out each tick, and in what order (its reference, record, state, command, alerts and telemetry), is
the node's publication (`swarm.core.publication`).

Two tick sources drive a core: `run` on its own clock (real time, the field), and `run_lockstep`
on the ticks of a simulation world (`LockstepSource`: a tick is computed once its navigation and
every living leader's state of that tick are in).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from formation_config.model import Formation
from swarm.core.advice import TrafficInbox
from swarm.core.announcements import Checker
from swarm.core.boat import Hardware, NavigationFix
from swarm.core.book import LeaderBook
from swarm.core.bus import Bus, LockstepSource, Wake
from swarm.core.commands import CommandQueue, answer_command
from swarm.core.control import ControlOptions, control_stack
from swarm.core.leaders import Freshness, LeaderSlot, Seen
from swarm.core.lockstep import run_lockstep
from swarm.core.neighbours import Neighbours
from swarm.core.publication import Publication
from swarm.core.realtime import run_realtime
from swarm.core.rejections import Rejections
from swarm.core.relation import LiveRelation
from swarm.core.report import HardwareWatch
from swarm.core.waiting import Waiting
from swarm.wire import codec, keys
from vessel.control.modes import Command, Mode
from vessel.control.stack import ControlStack, TickReport
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.propulsion import ActuatorCommand


@dataclass
class NodeCounters:
    received: int = 0
    rejected: int = 0
    commands: int = 0


class NodeCore:
    """One follower's node. `clock` is monotonic seconds (injectable for tests)."""

    def __init__(self, formation: Formation, vessel_id: str, hardware: Hardware, bus: Bus,
                 clock: Callable[[], float] = time.monotonic, auto_start: bool = False,
                 control: ControlOptions = ControlOptions(), wall_clock: Callable[[], float] = time.time,
                 freshness: Freshness | None = None, rejoin: bool = False) -> None:
        self.formation = formation
        self.wall_clock = wall_clock  # the synchronised clock that senders stamp their states with
        self.vessel_id = vessel_id
        self.hardware = hardware
        self.bus = bus
        self.clock = clock
        self.auto_start = auto_start
        self.counters = NodeCounters()
        self.rejections = Rejections()  # undecodable payloads, told as `input.rejected` (swarm.core.rejections)
        self.floods = Rejections()  # ... and payloads dropped undecoded beyond a key's budget, as `input.flood`
        self.vessel = formation.vessel(vessel_id)
        self.period = 1.0 / formation.rate_hz
        self.freshness = freshness or Freshness.of_formation(formation)  # the file's, unless given
        self._measured_at: float | None = None  # the synchronised time of this tick's navigation
        self.rejoin = rejoin  # a boat whose computer came back: it takes the slot the join rule gives
        self._control = control
        self.controller = self._control_stack()
        self._open = False
        self.relation = LiveRelation(formation, vessel_id)  # the live formation, repaired here (swarm.core.relation)
        self.relation.refused = lambda reason: self.rejections.note(keys.formation(formation.fleet), reason)
        self.relation.checker = self.announcements = Checker(self.relation, self.relation.refused, clock)
        # Every leader listened to: the relation's, and the next repair's (swarm.core.book).
        self.book = LeaderBook(formation, self.period, self.freshness, self.rejections, self.floods)
        self._subscribe(self.vessel.follow.leaders)
        self.book.activate(self.vessel.follow.leaders)
        self.commands = CommandQueue()  # bounded: newest of each kind, abort first (swarm.core.commands)
        traffic_key = keys.traffic(formation.fleet)
        self.traffic = TrafficInbox(vessel_id, self.period, formation.telemetry_every, lambda: self.arrived.set(),
                                    lambda why: self.rejections.note(traffic_key, why),
                                    lambda why: self.floods.note(traffic_key, why), clock)
        self.traffic.vessels, self.traffic.separation_m = (frozenset(v.id for v in formation.vessels),
                                                           formation.checks.min_separation_m)
        self.neighbours = Neighbours(formation, vessel_id, self.rejections.note, self.floods.note, clock)
        self._seq = 0
        self._t0 = self.clock()
        self.hardware_watch = HardwareWatch()  # `hardware`, once per cause (swarm.core.report)
        self.last: TickReport | None = None
        # What the node sends out each tick, in its order: reference, record, state, command, alerts, telemetry.
        self.publication = Publication(formation, vessel_id, bus, hardware, self._alert, lambda: self.rejected)
        self.arrived = Wake()  # set whenever a leader state comes in (lockstep: once its tick can go)
        self.alive_changed = threading.Event()  # set on presence changes (wakes the real-time loop)
        self.waiting: Waiting | None = None  # what it waits for, said where the process says (real time)
        self.fix_missing = True

    # --- wiring ---------------------------------------------------------------------------------

    @property
    def slots(self) -> dict[str, LeaderSlot]:
        """Every leader listened to (`swarm.core.book`)."""
        return self.book.slots

    @property
    def active(self) -> tuple[LeaderSlot, ...]:
        """The relation's leaders, in its order: the ones a tick waits for and measures from."""
        return self.book.active

    @property
    def leader_ids(self) -> tuple[str, ...]:
        return self.book.ids

    def _control_stack(self) -> ControlStack:
        """The control stack of this vessel's entry (`swarm.core.control`)."""
        return control_stack(self.vessel, self.formation.rate_hz, self._control,
                             min_separation_m=self.formation.checks.min_separation_m)

    def _subscribe(self, leaders: tuple[str, ...]) -> None:
        """Listen to exactly the relation's leaders and `leaders` (slots kept for those that stay)."""
        if (self.book.want(self.vessel.follow.leaders, leaders, self.vessel.settings.leader_feedback,
                           self.relation.live.lost_at) and self._open):
            self.bus.follow(self.book.ids)

    def follow_live(self, t: float) -> bool:
        """Losses and repairs at t (`swarm.core.relation`): subscribe ahead to the leaders a repair
        will give, and switch to them when it is due. True when the relation changed at t."""
        for level, text in self.relation.read_announcements():
            self._alert(level, "formation.version", text)
        self.relation.lose({s.id for s in self.active if not s.alive}, t)
        ahead = self.relation.upcoming()
        if set(ahead) - set(self.slots):
            self._subscribe(ahead)
        switched, entries = self.relation.tick(t)
        for entry in entries:
            self._alert(entry.level, "formation.version", entry.text)
        if entries and not self.relation.in_force:
            self._alert("warning", "formation.version", f"{self.vessel_id} has no place in version "
                                                        f"{self.relation.version}: holding")
        if not switched:
            return False
        self.vessel = self.relation.vessel
        self.neighbours.set_formation(self.relation.live.current)
        known = self.traffic.vessels or frozenset()
        self.traffic.vessels = known | {v.id for v in self.relation.live.current.vessels}
        self._subscribe(ahead if set(ahead) != set(self.vessel.follow.leaders) else ())
        self.book.activate(self.vessel.follow.leaders)
        self.controller.switch(self.vessel.follow_spec())
        return True

    def start(self) -> None:
        said = self.relation.rejoin(self.bus.present_ids(self.relation.others)) if self.rejoin else []  # before a token
        if self.rejoin and self.relation.in_force:
            self.vessel = self.relation.vessel
            self.controller = self._control_stack()
            self._subscribe(())
            self.book.activate(self.vessel.follow.leaders)
        self.bus.open(self)
        self._open = True
        for entry in said:
            self._alert(entry.level, "formation.version", entry.text)
        if self.auto_start:
            self.commands.push(Command.START)

    def on_state(self, leader: str, payload: bytes) -> None:
        if self.book.receive(leader, payload, self.clock(), self.wall_clock(), self.traffic.lockstep):
            self.counters.received += 1
            self.arrived.set()
        else:
            self.counters.rejected += 1

    def on_formation(self, payload: bytes) -> None:
        """An announced version: checked on the checker's thread (`swarm.core.announcements`), or in
        the tick in lockstep (parsing a file is not for the transport's thread)."""
        (self.relation.inbox.append if self.traffic.lockstep else self.announcements.offer)(payload)

    def on_traffic(self, payload: bytes) -> None:
        self.traffic.on_payload(payload)

    def on_telemetry(self, node: str, payload: bytes) -> None:
        self.neighbours.on_telemetry(node, payload)

    def on_contact(self, payload: bytes) -> None:
        self.traffic.craft.offer(payload)  # another craft (`swarm.core.fleet_watch.CraftLookout`)

    def on_alive(self, node: str, alive: bool) -> None:
        self.relation.heard(node, alive)
        self.neighbours.on_alive(node, alive)
        if self.book.presence(node, alive):
            self.arrived.set()
            self.alive_changed.set()

    def on_command(self, payload: bytes) -> bytes:
        mode = self.last.mode.value if self.last else Mode.IDLE.value
        answer, taken = answer_command(payload, self.vessel_id, self.commands, mode, self.neighbours.clear)
        self.counters.commands += taken
        return answer

    @property
    def rejected(self) -> int:
        """Payloads dropped: leader states, advisories (and craft's reports), neighbours' telemetry."""
        return self.counters.rejected + self.traffic.rejected + self.neighbours.rejected

    def stale_deadline(self) -> float:
        """When the first fresh leader goes stale if nothing arrives (just past the bound)."""
        return self.book.stale_deadline(self.clock(), self.wall_clock())

    # --- the tick -------------------------------------------------------------------------------

    def tick(self) -> TickReport:
        """One tick on the node's own clock (real time)."""
        now = self.clock()
        self._measured_at = now_wall = self.wall_clock()
        fix = self.hardware.read()
        self.fix_missing = fix is None
        if fix is not None and self.last is not None and (self._seq + 1) % self.publication.telemetry_every == 0:
            w = self.last.disturbance  # the boats it does not follow, on the telemetry ticks
            force = None if w is None else (w.surge_n, w.sway_n)
            self.neighbours.look(now_wall, fix.state, self.last.mode.value, force, self.traffic.book)
        self.follow_live(now_wall)  # losses and switch times on the fleet's synchronised clock
        self.watch(now)
        seen, ages = self.book.seen(now, now_wall)
        return self.step(now - self._t0, fix, seen, ages)

    def step(self, t: float, fix: NavigationFix | None,
             seen: tuple[Seen | None, ...],
             ages: dict[str, float], seq: int | None = None) -> TickReport:
        """Modes, control, hardware, publication for time t (lockstep passes t, leaders and seq).
        `seen` holds each leader as its relation sees it and its reference (None where stale)."""
        fleet_now = t if self._measured_at is None else self._measured_at  # real time: the fleet's clock
        leaders = tuple(None if x is None else x[0] for x in seen)
        hulls = tuple(x[2] for x, boat in zip(seen, self.book.boats, strict=True) if x is not None and boat)
        for code, told in (("input.rejected", self.rejections), ("input.flood", self.floods)):
            for text in told.due(self.clock()):  # each key at most once per REJECTED_EVERY_S
                self._alert("warning", code, text)
        command = self.commands.pop()
        if command is None and not self.relation.in_force:
            command = Command.HOLD  # no place in the version in force
        health = self.hardware.health()
        said = self.hardware_watch.update(health)
        if said is not None:
            self._alert(said[0], "hardware", said[1])
        if fix is None:
            tel = self.controller.tick(t, self.period, HullState(0, 0, 0, 0, 0, 0),
                                       BodyAcceleration(0.0, 0.0, 0.0), leaders, command,
                                       navigation_ok=False, manual_switch=health.manual,
                                       actuators_ok=health.actuators_ok)
        else:
            tel = self.controller.tick(t, self.period, fix.state, fix.accel, leaders, command,
                                       manual_switch=health.manual, actuators_ok=health.actuators_ok, hulls=hulls,
                                       traffic=self.traffic.take(fleet_now, fix.state), filter_rates=fix.accel_measured)
        self._seq = number = self._seq + 1 if seq is None else seq
        self.publication.publish(t, fix, tel, number, self.vessel, self.active, seen, ages,
                                 self._measured_at)  # reference, errors, record, state, command, alerts, telemetry
        self.last = tel
        return tel

    def watch(self, now: float | None = None) -> None:
        """Mark leaders stale or back (cheap; the run loop calls it between ticks too, so that a
        silent leader is noticed within a few milliseconds of the bound, not a whole period)."""
        now = self.clock() if now is None else now
        self.book.watch(now, self.wall_clock(), self._alert)

    def _alert(self, level: str, code: str, text: str) -> None:
        if self._open:
            self.bus.put_alert(codec.encode(codec.Alert(self.vessel_id, time.time(), level, code, text)))

    # --- the tick sources -----------------------------------------------------------------------

    def run(self, stop: threading.Event, max_ticks: int | None = None) -> None:
        """Tick at the formation rate until `stop` is set (or `max_ticks`), then shut down (`realtime`)."""
        run_realtime(self, stop, max_ticks)

    def run_lockstep(self, stop: threading.Event, source: LockstepSource, timeout_s: float = 30.0) -> None:
        """Tick k once the world's navigation for k and every leader's state for k are in
        (DESIGN.md, lockstep; `swarm.core.lockstep`). Gives up after `timeout_s` without progress."""
        run_lockstep(self, stop, source, timeout_s)

    def ready_for(self, nav: codec.Nav | None, k: int) -> bool:
        """Whether tick k can be computed: its navigation is in, and every leader's state of it (a
        leader whose process is gone, by presence, is not waited for: it is lost), and in lockstep the
        traffic advisories of the sampling tick before it."""
        return nav is not None and nav.tick >= k and self.book.ready(k) and self.traffic.ready(k)

    def shutdown(self) -> None:
        """Thrust to zero first, tell the others, then close the bus."""
        self.announcements.close()
        try:
            self.hardware.command(ActuatorCommand(0.0, 0.0))
            self.hardware.close()
            if self._open:
                self.publication.shutdown(self._seq + 1)  # an alert, and the last telemetry
        finally:
            if self._open:
                self.bus.close()
            self._open = False
