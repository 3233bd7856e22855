"""The vessel node: one boat's process on Zenoh.

Tick pipeline (DESIGN.md), at the formation rate:
read navigation -> own state -> latest leader states (aged, predicted to now) -> mode machine ->
controller -> (n, alpha) with limits -> hardware -> publish state and telemetry.

The node subscribes to exactly its leaders' state keys. Callbacks only decode, validate and store
the newest state; a bad payload is counted and dropped. A leader is stale when its last state is
older than `stale_periods` periods (default 3); its liveliness token going away is a second signal.
Commands arrive on a queryable, are answered with an ack and take effect on the next tick.
Shutdown commands thrust to zero first, publishes a last state and telemetry, then undeclares.
"""

from __future__ import annotations

import contextlib
import math
import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from formation_config.model import Formation
from swarm import codec, keys
from swarm.hardware import Hardware, NavigationFix
from swarm.session import direct, wait_for_tokens
from vessel.control.modes import Command, Mode
from vessel.control.stack import Telemetry
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics, leader_kinematics
from vessel.model.propulsion import ActuatorCommand

# How far past the staleness bound the loop wakes to look (so that the age is over the bound).
STALE_SLACK_S = 0.001
# Leader states kept by sequence number for lockstep (virtual leaders run up to LOCKSTEP_LEAD_TICKS ahead).
BY_SEQ_KEPT = 64

STATE_FLAGS = {"saturated": codec.FLAG_SATURATED, "sliding": codec.FLAG_SLIDING,
               "det_low": codec.FLAG_DET_LOW}


def _cause(problem: str) -> str:
    """A hardware problem without its numbers ("position is 0.61 s old" and "... 0.66 s old" are one
    cause), so that an age growing each tick raises one alert, not one a tick."""
    return re.sub(r"[-+]?\d+(\.\d+)?", "#", problem)


@dataclass
class LeaderSlot:
    """The newest valid state of one leader and when it arrived (monotonic seconds)."""

    id: str
    state: codec.VesselState | None = None
    received: float = -math.inf
    alive: bool = True
    stale: bool = True
    changed_at: float = -math.inf
    by_seq: dict[int, codec.VesselState] = field(default_factory=dict)  # lockstep: the last few, by tick

    def exact_at(self, seq: int) -> PointKinematics | None:
        """The leader's kinematics exactly as its state of tick `seq` gives them (lockstep)."""
        s = self.by_seq.get(seq)
        return None if s is None else leader_kinematics(*s.hull())

    def exact(self) -> PointKinematics | None:
        """The leader's kinematics exactly as its last state gives them."""
        return None if self.state is None else leader_kinematics(*self.state.hull())

    def kinematics(self, now: float) -> PointKinematics | None:
        """The leader's kinematics predicted to `now` from its last state (constant velocity and
        yaw rate over the age)."""
        s = self.state
        if s is None:
            return None
        age = max(0.0, now - self.received)
        k = self.exact()
        assert k is not None
        if age == 0.0:
            return k
        return PointKinematics(k.x + k.x_dot * age, k.y + k.y_dot * age, k.x_dot, k.y_dot, k.x_ddot,
                               k.y_ddot, k.theta + k.theta_dot * age, k.theta_dot, k.theta_ddot)


@dataclass
class NodeCounters:
    received: int = 0
    rejected: int = 0
    commands: int = 0


@dataclass
class VesselNode:
    """One follower on Zenoh. `clock` is monotonic seconds (injectable for tests)."""

    session: zenoh.Session
    formation: Formation
    vessel_id: str
    hardware: Hardware
    clock: Callable[[], float] = time.monotonic
    stale_periods: float = 3.0
    auto_start: bool = False
    counters: NodeCounters = field(default_factory=NodeCounters)

    def __post_init__(self) -> None:
        self.vessel = self.formation.vessel(self.vessel_id)
        self.period = 1.0 / self.formation.rate_hz
        self.controller = self.vessel.controller(self.formation.rate_hz)
        self.slots = {x: LeaderSlot(x) for x in self.vessel.follow.leaders}
        self.fleet = self.formation.fleet
        self._pending: list[Command] = []
        self._lock = threading.Lock()
        self._declared: list[Any] = []
        self.subscribed_keys: list[str] = []
        self._seq = 0
        self._t0 = self.clock()
        self._last_mode: Mode | None = None
        self._hw_problem = ""
        self._hw_cause = ""
        self.last: Telemetry | None = None
        self._pub_state: Any = None
        self._pub_telemetry: Any = None
        self._pub_alert: Any = None
        self.arrived = threading.Event()  # set whenever a leader state comes in (lockstep waits on it)
        self._alive_changed = threading.Event()  # set on liveliness changes (wakes the real-time loop)

    # --- wiring ---------------------------------------------------------------------------------

    def start(self) -> None:
        s = self.session
        f, me = self.fleet, self.vessel_id
        for leader in self.slots:
            key = keys.state(f, leader)
            # Direct callbacks (on zenoh's thread): they only decode and store, and save a thread hop.
            self._declared.append(s.declare_subscriber(key, direct(self._on_state_for(leader))))
            self.subscribed_keys.append(key)
        watch = [keys.alive(f, x) for x in self.slots]
        for key in watch:
            self._declared.append(s.liveliness().declare_subscriber(key, self._on_alive, history=True))
        self._declared.append(s.declare_queryable(keys.cmd(f, me), self._on_command))
        self._pub_state = s.declare_publisher(keys.state(f, me))
        self._pub_telemetry = s.declare_publisher(keys.telemetry(f, me))
        self._pub_alert = s.declare_publisher(keys.alert(f, me),
                                              congestion_control=zenoh.CongestionControl.BLOCK)
        self._declared += [self._pub_state, self._pub_telemetry, self._pub_alert]
        self._declared.append(s.liveliness().declare_token(keys.alive(f, me)))
        if self.auto_start:
            self._pending.append(Command.START)

    def _on_state_for(self, leader: str) -> Callable[[zenoh.Sample], None]:
        slot = self.slots[leader]

        def on_state(sample: zenoh.Sample) -> None:
            try:
                msg = codec.decode(sample.payload.to_bytes(), "S", leader)
            except codec.WireError:
                self.counters.rejected += 1
                return
            except Exception:  # never let anything escape into zenoh's thread
                self.counters.rejected += 1
                return
            assert isinstance(msg, codec.VesselState)
            if slot.state is not None and msg.seq <= slot.state.seq and msg.t <= slot.state.t:
                self.counters.rejected += 1  # an old or replayed sample
                return
            slot.state = msg
            slot.received = self.clock()
            slot.by_seq[msg.seq] = msg
            if len(slot.by_seq) > BY_SEQ_KEPT:
                del slot.by_seq[min(slot.by_seq)]
            self.counters.received += 1
            self.arrived.set()

        return on_state

    def _on_alive(self, sample: zenoh.Sample) -> None:
        node = keys.id_from_key(str(sample.key_expr))
        if node in self.slots:
            self.slots[node].alive = sample.kind == zenoh.SampleKind.PUT
            self.arrived.set()
            self._alive_changed.set()

    def _stale_deadline(self) -> float:
        """When the first fresh leader goes stale if nothing arrives (just past the bound)."""
        bound = self.stale_periods * self.period
        fresh = [slot.received + bound + STALE_SLACK_S for slot in self.slots.values() if not slot.stale]
        return min(fresh, default=math.inf)

    def _on_command(self, query: zenoh.Query) -> None:
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            msg = codec.decode(payload, "C")
            assert isinstance(msg, codec.CommandMessage)
            if msg.target not in ("*", self.vessel_id):
                raise codec.WireError(f"command for {msg.target!r}")
            with self._lock:
                self._pending.append(Command(msg.command))
            self.counters.commands += 1
            mode = self.last.mode.value if self.last else Mode.IDLE.value
            ack = codec.Ack(self.vessel_id, msg.command, True, mode, "queued for the next tick")
        except (codec.WireError, ValueError) as exc:
            ack = codec.Ack(self.vessel_id, "?", False, "idle", f"refused: {exc}")
        except Exception as exc:  # keep the queryable alive
            ack = codec.Ack(self.vessel_id, "?", False, "idle", f"refused: {type(exc).__name__}")
        query.reply(keys.cmd(self.fleet, self.vessel_id), codec.encode(ack))

    # --- the tick -------------------------------------------------------------------------------

    def tick(self) -> Telemetry:
        """One tick on the node's own clock (real time)."""
        now = self.clock()
        fix = self.hardware.read()
        leaders: list[PointKinematics | None] = []
        ages: dict[str, float] = {}
        self.watch(now)
        for slot in self.slots.values():
            age = now - slot.received
            ages[slot.id] = age if math.isfinite(age) else math.nan
            leaders.append(None if slot.stale else slot.kinematics(now))
        return self.step(now - self._t0, fix, tuple(leaders), ages)

    def step(self, t: float, fix: NavigationFix | None, leaders: tuple[PointKinematics | None, ...],
             ages: dict[str, float], seq: int | None = None) -> Telemetry:
        """Modes, control, hardware, publication for time t (lockstep passes t, leaders and seq)."""
        with self._lock:
            command = self._pending.pop(0) if self._pending else None
        health = self.hardware.health()
        cause = _cause(health.problem)
        if cause != self._hw_cause:  # a new problem, or one gone: not every change of an age in it
            if health.problem:
                self._alert("error" if not health.actuators_ok else "warning", "hardware", health.problem)
            else:
                self._alert("info", "hardware", f"hardware problem cleared: {self._hw_problem}")
            self._hw_cause = cause
        self._hw_problem = health.problem
        if fix is None:
            tel = self.controller.tick(t, self.period, HullState(0, 0, 0, 0, 0, 0),
                                       BodyAcceleration(0.0, 0.0, 0.0), leaders, command,
                                       navigation_ok=False, manual_switch=health.manual,
                                       actuators_ok=health.actuators_ok)
        else:
            tel = self.controller.tick(t, self.period, fix.state, fix.accel, leaders, command,
                                       manual_switch=health.manual, actuators_ok=health.actuators_ok)
        if fix is not None:  # followers first (in lockstep they wait for it), then the hull
            self._publish_state(fix, tel, seq)
        self.hardware.command(tel.command)
        if tel.mode != self._last_mode:
            self._alert("warning" if tel.mode in (Mode.FAILSAFE, Mode.DEGRADED) else "info", "mode",
                        f"mode {tel.mode.value}: {tel.reason}")
            self._last_mode = tel.mode
        if tel.sliding_violation:
            self._alert("warning", "sliding-condition", "s s' > -eta |s| for over a second")
        self._publish_telemetry(fix, tel, ages, seq)
        self.last = tel
        return tel

    def watch(self, now: float | None = None) -> None:
        """Mark leaders stale or back (cheap; the run loop calls it between ticks too, so that a
        silent leader is noticed within a few milliseconds of the bound, not a whole period)."""
        now = self.clock() if now is None else now
        bound = self.stale_periods * self.period
        for slot in self.slots.values():
            age = now - slot.received
            stale = slot.state is None or age > bound or not slot.alive
            if stale == slot.stale:
                continue
            slot.stale = stale
            slot.changed_at = now
            if stale:
                detail = f": last state {age:.3f} s ago" if math.isfinite(age) else ""
                self._alert("warning", "leader.stale", f"leader {slot.id} stale{detail}")
            else:
                self._alert("info", "leader.back", f"leader {slot.id} back")

    @staticmethod
    def _flags(tel: Telemetry) -> int:
        flags = 0
        if tel.command.saturated:
            flags |= codec.FLAG_SATURATED
        if tel.sliding_violation:
            flags |= codec.FLAG_SLIDING
        if tel.det_margin_low:
            flags |= codec.FLAG_DET_LOW
        return flags

    def _publish_state(self, fix: Any, tel: Telemetry, seq: int | None) -> None:
        s, a = fix.state, fix.accel
        self._pub_state.put(codec.encode(codec.VesselState(
            self.vessel_id, self._seq + 1 if seq is None else seq, time.time(), s.x, s.y, s.theta, s.u, s.v,
            s.r, a.u_dot, a.v_dot, a.r_dot, tel.mode.value, self._flags(tel))))

    def _publish_telemetry(self, fix: Any, tel: Telemetry, ages: dict[str, float],
                           seq: int | None = None) -> None:
        self._seq = self._seq + 1 if seq is None else seq
        flags = self._flags(tel)
        wall = time.time()
        error = math.nan
        if fix is not None and tel.desired_point is not None:
            d = self.vessel.settings.d_m
            px = fix.state.x + d * math.cos(fix.state.theta)
            py = fix.state.y + d * math.sin(fix.state.theta)
            error = math.hypot(px - tel.desired_point[0], py - tel.desired_point[1])
        smc = tel.smc
        nan2 = (math.nan, math.nan)
        w = self.controller.observer.estimate if self.controller.observer else None
        self._pub_telemetry.put(codec.encode(codec.Telemetry(
            self.vessel_id, self._seq, wall, tel.mode.value, tel.reason[:200], tel.command.n_rps,
            tel.command.alpha_rad, smc.y if smc else nan2, smc.y_d if smc else nan2,
            smc.s if smc else nan2, smc.k if smc else nan2, error, flags, self.counters.rejected,
            ages, (w.surge_n, w.sway_n, w.yaw_nm) if w else (0.0, 0.0, 0.0))))

    def _alert(self, level: str, code: str, text: str) -> None:
        if self._pub_alert is not None:
            with contextlib.suppress(zenoh.ZError):
                self._pub_alert.put(codec.encode(codec.Alert(self.vessel_id, time.time(), level, code, text)))

    # --- the loop -------------------------------------------------------------------------------

    def run(self, stop: threading.Event, max_ticks: int | None = None) -> None:
        """Tick at the formation rate until `stop` is set (or `max_ticks`), then shut down."""
        next_time = self.clock()
        count = 0
        try:
            while not stop.is_set() and (max_ticks is None or count < max_ticks):
                self.tick()
                self.hardware.advance(self.period)
                count += 1
                next_time += self.period
                delay = next_time - self.clock()
                if delay < -self.period:  # fell behind: do not try to catch up in a burst
                    next_time = self.clock()
                while delay > 0.0 and not stop.is_set():
                    # Sleep to the next tick, or to the moment a leader would go stale, or until a
                    # liveliness change: no polling, so an idle node costs nothing between ticks.
                    wait = min(delay, self._stale_deadline() - self.clock())
                    self._alive_changed.wait(max(0.0, wait))
                    self._alive_changed.clear()
                    self.watch()
                    delay = next_time - self.clock()
        finally:
            self.shutdown()

    def run_lockstep(self, stop: threading.Event, link: Any, timeout_s: float = 30.0) -> None:
        """Tick k once the world's navigation for k and every leader's state for k are in
        (DESIGN.md, lockstep). Gives up after `timeout_s` without progress; then shuts down."""
        link.arrived = self.arrived  # one event for navigation and leader states
        followers = [keys.alive(self.fleet, f) for f in self.formation.followers_of(self.vessel_id)]
        wait_for_tokens(self.session, followers, stop)  # so that our state of tick 0 is not lost
        k = 0
        try:
            while not stop.is_set():
                deadline = self.clock() + timeout_s
                while not stop.is_set():
                    nav = link.latest
                    # A leader whose process is gone (liveliness) is not waited for: it is lost.
                    ready = nav is not None and nav.tick >= k and all(
                        k in s.by_seq or not s.alive for s in self.slots.values())
                    if ready:
                        break
                    if self.clock() > deadline:
                        missing = [s.id for s in self.slots.values() if k not in s.by_seq]
                        self._alert("error", "lockstep.timeout",
                                    f"tick {k}: no {'navigation' if nav is None or nav.tick < k else ''} "
                                    f"{'states of ' + ', '.join(missing) if missing else ''}".strip())
                        return
                    self.arrived.wait(0.05)
                    self.arrived.clear()
                if stop.is_set():
                    break
                nav = link.latest
                k = nav.tick
                leaders = tuple(s.exact_at(k) if s.alive or k in s.by_seq else None
                                for s in self.slots.values())
                link._tick = k
                ages = {s.id: 0.0 for s in self.slots.values()}
                self.step(k * self.period, link.fix_of(nav), leaders, ages, seq=k)
                k += 1
        finally:
            self.shutdown()

    def shutdown(self) -> None:
        """Thrust to zero first, tell the others, then undeclare everything."""
        try:
            self.hardware.command(ActuatorCommand(0.0, 0.0))
            self.hardware.close()
            self._alert("info", "shutdown", "node stopping: thrust zero, rudder centred")
            if self._pub_telemetry is not None:
                self._pub_telemetry.put(codec.encode(codec.Telemetry(
                    self.vessel_id, self._seq + 1, time.time(), Mode.IDLE.value, "shut down", 0.0, 0.0,
                    (math.nan, math.nan), (math.nan, math.nan), (math.nan, math.nan),
                    (math.nan, math.nan), math.nan, 0, self.counters.rejected, {}, (0.0, 0.0, 0.0))))
        finally:
            for item in reversed(self._declared):
                with contextlib.suppress(Exception):  # already gone with the session
                    item.undeclare()
            self._declared.clear()


