"""The virtual leader process: its trajectory's state at the formation rate, on its state key.

Time starts at the leader's epoch: immediately, at a given wall-clock time (so that several leaders
share one origin), or at the `start` command when held, on the leader's own clock (a sender's time
is not trusted). Body accelerations are those of motion tangent to the path: u' along the path,
v' = 0, r' the yaw acceleration.

Started without an epoch (and not held), `swarm leader run` first listens for the fleet's other
virtual leaders (`join_wait_s`) and takes the plan time of the first one heard moving, so that a
leader restarted in the field does not fly its plan again from t = 0; alone, it starts now.

A held leader (before its start, and after `stop` or `abort`) stays where it is: it publishes the
point of its path where it stopped with zero speed, rates and accelerations, a reference that does
not move and mode idle. A later `start` resumes the path from there.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from formation_config.instant import body_state
from formation_config.model import Formation
from formation_config.references import leader_reference, to_numbers
from swarm.core.commands import refusal
from swarm.core.contact_tracks import ScriptedContact
from swarm.core.fleet_watch import FleetWatch, leader_state
from swarm.core.plan_time import plan_time_of
from swarm.core.realtime import paced
from swarm.runtime.session import Declared, direct, state_publisher, wait_for_tokens
from swarm.wire import codec, keys
from vessel.control.modes import Mode
from vessel.errors import InputError
from vessel.model.dynamics import BodyAcceleration, HullState

# Lockstep: the world announces its tick every CLOCK_EVERY_TICKS ticks and a virtual leader keeps
# LOCKSTEP_LEAD_TICKS of states published ahead of the newest announcement. Its states depend on
# time alone, so running ahead changes nothing downstream; it spares a message per leader per tick
# and lets zenoh batch a leader's states (each delivered sample costs about 0.1 ms of CPU here).
CLOCK_EVERY_TICKS = 10
LOCKSTEP_LEAD_TICKS = 2 * CLOCK_EVERY_TICKS
# The first states wait for the world's first clock, which the world puts once the recorder and the
# supervisor are present; a leader that hears none this long after its followers are present
# publishes anyway, so that a first clock lost on the way cannot stall the run.
LOCKSTEP_FIRST_CLOCK_S = 5.0
JOIN_WAIT_S = 2.0  # a leader started with no epoch listens this long for the fleet's plan time [s]


def _still(ref: tuple[float, ...]) -> tuple[float, ...]:
    """A reference (`formation_config.references.to_numbers`) with its value kept and every
    derivative zero: a point that does not move."""
    k = len(ref) // 3
    return tuple(x if i % k == 0 else 0.0 for i, x in enumerate(ref))


@dataclass
class LeaderNode:
    session: zenoh.Session
    formation: Formation
    leader_id: str
    epoch_wall: float | None = None  # wall-clock seconds of t = 0; None: now, unless held
    held: bool = False
    wall: Callable[[], float] = time.time
    join_wait_s: float = 0.0  # > 0, with no epoch given: first listen this long for the fleet's plan time
    contacts: tuple[ScriptedContact, ...] = ()  # a scenario's scripted craft (a simulation's leader)
    colregs: bool = True  # False: the leader flies its plan whatever craft are about

    @classmethod
    def started(cls, session: zenoh.Session, formation: Formation, leader_id: str, epoch_wall: float | None,
                held: bool, contacts: tuple[ScriptedContact, ...] = (), colregs: bool = True) -> LeaderNode:
        """The leader as `swarm leader run` starts it: with no epoch and not held, it first listens
        `JOIN_WAIT_S` for the fleet's plan time (the module docstring)."""
        join = JOIN_WAIT_S if epoch_wall is None and not held else 0.0
        return cls(session, formation, leader_id, epoch_wall, held, join_wait_s=join, contacts=contacts,
                   colregs=colregs)

    def __post_init__(self) -> None:
        matches = [x for x in self.formation.leaders if x.id == self.leader_id]
        if not matches:
            known = ", ".join(x.id for x in self.formation.leaders) or "none"
            raise InputError(
                f"'{self.leader_id}' is not a virtual leader of this formation (leaders: {known})")
        self.leader = matches[0]
        self.trajectory = matches[0].trajectory
        self.period = 1.0 / self.formation.rate_hz
        if self.epoch_wall is None and not self.held:
            self.epoch_wall = self.wall()
        self._declared = Declared()  # undeclared together at the end
        self._seq = 0
        self.session_epoch = codec.new_epoch()  # this process's session number, in every state
        self.held_t = 0.0  # the trajectory time [s] where the leader holds while epoch_wall is None
        self.joined: tuple[str, float] | None = None  # (the leader it took the plan time from, its plan time)
        self._lock = threading.Lock()
        self.watch = FleetWatch(self.formation, self.contacts, self.colregs, heard=True)  # other craft
        self._lockstep = False
        self._shifted: tuple[float, tuple[HullState, BodyAcceleration, tuple[float, ...]] | None] | None = None
        self._alerts: zenoh.Publisher | None = None

    def start(self, lockstep: bool = False) -> None:
        """Declare everything, the liveliness token last (lockstep also listens to the clock first)."""
        f, me = self.formation.fleet, self.leader_id
        if self.join_wait_s > 0.0 and not self.held and not lockstep:
            self._join_plan_time()
        self._clock_latest = -1
        self._clock_event = threading.Event()
        self._lockstep = lockstep
        if not lockstep:  # in lockstep a scenario's scripted craft are the only ones, as in-process
            self._declared.add(self.session.declare_subscriber(keys.all_contacts(f), self._on_contact))
        self._alerts = self.session.declare_publisher(keys.alert(f, me))
        self._declared.add(self._alerts)
        if lockstep:
            self._declared.add(self.session.declare_subscriber(keys.sim_clock(f), direct(self._on_clock)))
        self._pub = state_publisher(self.session, keys.state(f, me), lockstep)
        self._declared.add(self._pub)
        self._declared.add(self.session.declare_queryable(keys.cmd(f, me), self._on_command))
        self._declared.add(self.session.liveliness().declare_token(keys.alive(f, me)))

    def _join_plan_time(self) -> None:
        """Take the fleet's plan time from another moving virtual leader, if one is heard within
        `join_wait_s`: its sender time less its plan time (`swarm.core.plan_time`), so that a
        leader started again without `--epoch` flies on where the fleet is, not from t = 0."""
        others = {x.id: x.trajectory for x in self.formation.leaders if x.id != self.leader_id}
        heard: list[codec.VesselState] = []
        got = threading.Event()

        def on_state(sample: zenoh.Sample) -> None:
            node_id = keys.id_from_key(str(sample.key_expr))
            if node_id not in others or got.is_set():
                return
            try:
                msg = codec.decode(sample.payload.to_bytes(), "S", node_id)
            except codec.WireError:
                return
            if isinstance(msg, codec.VesselState) and msg.mode == Mode.FORMATION.value:
                heard.append(msg)
                got.set()

        with Declared() as declared:
            for x in others:
                declared.add(self.session.declare_subscriber(keys.state(self.formation.fleet, x), on_state))
            got.wait(self.join_wait_s)
        if heard:
            msg = heard[0]
            tau = plan_time_of(others[msg.id], msg.state.x, msg.state.y)
            with self._lock:
                self.epoch_wall = msg.t - tau
            self.joined = (msg.id, tau)

    def _on_contact(self, sample: zenoh.Sample) -> None:
        self.watch.book.offer_payload(sample.payload.to_bytes())  # one that cannot be read is counted, never fatal

    def _on_command(self, query: zenoh.Query) -> None:
        try:
            msg = codec.decode(query.payload.to_bytes() if query.payload is not None else b"", "C")
            assert isinstance(msg, codec.CommandMessage)
            refused = refusal(msg.target, msg.sender, self.leader_id)
            if refused:
                raise codec.WireError(refused)
            if msg.command != codec.CLEAR:  # a virtual leader keeps no lost hulls
                self.command(msg.command)
            ack = codec.Ack(self.leader_id, msg.command, True, self.mode().value, "leader")
        except codec.WireError as exc:
            ack = codec.Ack(self.leader_id, "?", False, "idle", f"refused: {exc}")
        except Exception as exc:
            ack = codec.Ack(self.leader_id, "?", False, "idle", f"refused: {type(exc).__name__}")
        query.reply(keys.cmd(self.formation.fleet, self.leader_id), codec.encode(ack))

    def command(self, name: str) -> None:
        """`start` moves on from where the leader holds (t = 0 the first time), on this leader's
        own clock; `stop` and `abort` hold it where it is; `hold` changes nothing here."""
        with self._lock:
            if name == "start" and self.epoch_wall is None:
                self.epoch_wall = self.wall() - self.held_t
            elif name in ("stop", "abort") and self.epoch_wall is not None:
                self.held_t = self._moving_t(self.epoch_wall)
                self.epoch_wall = None

    def mode(self) -> Mode:
        return Mode.FORMATION if self.epoch_wall is not None else Mode.IDLE

    def _moving_t(self, epoch_wall: float) -> float:
        return max(0.0, self.wall() - epoch_wall)

    def state_at(self, t: float, seq: int | None = None, moving: bool = True) -> codec.VesselState:
        """The state at trajectory time t; a leader not `moving` is still there (module docstring)."""
        self._seq = self._seq + 1 if seq is None else seq
        hull, accel = body_state(self.trajectory, t)
        ref = to_numbers(leader_reference(self.leader, t))
        shifted = self._fleet_shift(t) if moving else None
        if shifted is not None:
            hull, accel, ref = shifted
        if not moving:
            hull = HullState(hull.x, hull.y, hull.theta, 0.0, 0.0, 0.0)
            accel = BodyAcceleration(0.0, 0.0, 0.0)
            ref = _still(ref)
        return codec.VesselState(self.leader_id, self._seq, self.wall(), hull, accel,
                                 (Mode.FORMATION if moving else Mode.IDLE).value, codec.FLAG_VIRTUAL, ref,
                                 self.session_epoch)

    def _fleet_shift(self, t: float) -> tuple[HullState, BodyAcceleration, tuple[float, ...]] | None:
        """The state and reference under the fleet's shift while it gives way to a craft
        (`swarm.core.fleet_watch`), once per plan time: None, the plan's own, while there is none."""
        if self._shifted is not None and t <= self._shifted[0]:
            return self._shifted[1]
        got = leader_state(self.watch, self.leader_id, t, None if self._lockstep else self.wall())
        self._shifted = (t, got)
        pilot = self.watch.pilot
        if pilot is not None and pilot.events:  # what the crew is told: the first leader of the file tells it
            events, pilot.events = pilot.events, []
            if self.leader_id == self.formation.leaders[0].id and self._alerts is not None:
                for _, level, code, text in events:
                    self._alerts.put(codec.encode(codec.Alert(self.leader_id, self.wall(), level, code, text)))
        return got

    def plan_time(self) -> float:
        """Where the leader is on its path [s]: where it holds, or where it is moving now."""
        with self._lock:
            epoch_wall, held_t = self.epoch_wall, self.held_t
        return held_t if epoch_wall is None else self._moving_t(epoch_wall)

    def current_state(self, seq: int | None = None) -> codec.VesselState:
        """The state to publish now: moving along the path, or still where it holds."""
        with self._lock:
            moving = self.epoch_wall is not None
        return self.state_at(self.plan_time(), seq, moving=moving)

    def tick(self) -> None:
        self._pub.put(codec.encode(self.current_state()))

    def _on_clock(self, sample: zenoh.Sample) -> None:
        try:
            msg = codec.decode(sample.payload.to_bytes(), "Z")
        except codec.WireError:
            return
        assert isinstance(msg, codec.Clock)
        self._clock_latest = max(self._clock_latest, msg.tick)
        self._clock_event.set()

    def run_lockstep(self, stop: threading.Event, first_clock_s: float = LOCKSTEP_FIRST_CLOCK_S) -> None:
        """Publish the state of tick k when the world's clock says k (t = k / rate); needs
        `start(lockstep=True)`. Nothing goes out before the world's first clock (or `first_clock_s`
        after the followers are present): the world puts it once the recorder and the supervisor are
        present, so that they hear the first states too."""
        self.epoch_wall = 0.0  # moving: the mode reads formation
        followers = [keys.alive(self.formation.fleet, f) for f in self.formation.followers_of(self.leader_id)]
        wait_for_tokens(self.session, followers, stop)  # so that our state of tick 0 is not lost
        anyway_at = time.monotonic() + first_clock_s
        arrived = self._clock_event
        done = -1
        try:
            while not stop.is_set():
                arrived.wait(0.05)
                arrived.clear()
                if self._clock_latest < 0 and time.monotonic() < anyway_at:
                    continue
                # A virtual leader's state depends on time alone: publish ahead of the world's clock,
                # so that a follower has it when the world's navigation for that tick arrives.
                while done < self._clock_latest + LOCKSTEP_LEAD_TICKS:
                    done += 1
                    self._pub.put(codec.encode(self.state_at(done * self.period, seq=done)))
        finally:
            self._declared.close()

    def run(self, stop: threading.Event, max_ticks: int | None = None) -> None:
        def rest(next_time: float) -> None:
            delay = next_time - time.monotonic()
            if delay > 0:
                stop.wait(delay)

        try:
            paced(self.tick, self.period, stop, rest, max_ticks=max_ticks)
        finally:
            self._declared.close()
