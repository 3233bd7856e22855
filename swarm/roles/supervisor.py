"""The supervisor: checks and publishes the formation, watches the fleet, raises alerts, answers
status. The formation flies without it.

Alerts it raises (on swarm/<fleet>/vessel/supervisor/alert): a node's liveliness lost or back, a
state older than `stale_periods` periods, a vessel's sliding-condition, det(b_hat)-margin or
saturation flags (on their rising edge), any two boats closer than the formation's minimum
separation, each pair the traffic rule names (`traffic`: one vessel gives way to another boat, see
`swarm.core.traffic`; the advisories go out on swarm/<fleet>/traffic), and each new version of
the formation (`formation.version`: a repair after a loss, or a version applied by the operator;
`formation.refused` for one it refused), which `swarm.core.versions` keeps; and a virtual leader that
is not where the fleet's plan time puts it (`plan.time`: one started without `--epoch`, which flies
its plan again from t = 0; `swarm.core.plan_time`), checked every half second in real time.

It is not in the control loop, but it is the one process that sees every boat: each sampling period
it applies the traffic rule to the fresh states and publishes who gives way to whom. Without it the
fleet flies on, each node running the rule for itself (`swarm.core.neighbours`). It checks a
version the operator applies on a thread of its own (`swarm.roles.versions.ApplyChecker`).

The supervisor samples the fleet's states rather than taking each one (`sampling`: zenoh drops the
rest as they arrive, before any Python runs): at most the formation's `telemetry_hz` per node, so a
state is stale after `stale_periods` sampling periods. In lockstep (`lockstep`, `--clock lockstep`)
it takes the world's truth instead, sampled the same way: one message a tick with every vessel's
true hull and the mode, flags and reference of its act (`_on_truth`), where each node's state
cost a delivery a tick even when zenoh dropped it (a virtual leader, whose state depends on time
alone, then has none); and it samples the vessels' telemetry too, so its flag alerts come from the
telemetry it keeps.

A state is stored only when it passes the sender's epoch and sequence rule (`swarm.core.sequence`),
so that a replayed or forged far-future state cannot stand for a vessel (and raise a false
separation alert) once its real states are in. The alerts kept in memory (`published_alerts`, the
last few per node in the status) are bounded.
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from formation_config.model import Formation
from swarm.core.commands import CommandQueue, answer_command
from swarm.core.lost import LostHulls
from swarm.core.plan_time import plan_time_problems
from swarm.core.rejections import Rejections
from swarm.core.sequence import SequenceGate
from swarm.core.traffic import TrafficRule, describe
from swarm.core.versions import Versions
from swarm.roles.versions import ApplyChecker
from swarm.runtime.session import Declared, direct
from swarm.wire import codec, keys
from swarm.wire.keys import SUPERVISOR_ID
from vessel.control.modes import Mode

PLAN_CHECK_EVERY = 10  # ticks between checks of the leaders' plan time (every 0.5 s at 20 Hz)
ALERTS_KEPT = 1000  # the newest alerts kept in `published_alerts` (the bus has them all)
FLAG_ALERTS = ((codec.FLAG_SLIDING, "sliding-condition", "sliding condition violated"),
               (codec.FLAG_DET_LOW, "det-margin", "det(b_hat) margin low"),
               (codec.FLAG_SATURATED, "saturation", "actuators saturated"))


def sampling(formation: Formation, hz: float | None = None, lockstep: bool = False) -> dict[str, Any]:
    """The zenoh settings of an observer that takes at most `hz` states a second of each node (default
    the formation's telemetry rate): one ingress downsampling rule per node's state key; in lockstep
    one on the world's truth and one per vessel's telemetry key (telemetry of the telemetry's ticks
    comes as fast as the run goes, thousands a second; in real time it comes at that rate already,
    and a mode change's extra one must not be dropped)."""
    rate, fleet = formation.telemetry_hz if hz is None else hz, formation.fleet
    rules = [{"key_expr": keys.state(fleet, x), "freq": rate} for x in formation.node_ids()]
    if lockstep:
        rules = [{"key_expr": keys.world_truth(fleet), "freq": rate}]
        rules += [{"key_expr": keys.telemetry(fleet, v.id), "freq": rate} for v in formation.vessels]
    return {"downsampling": [{"flows": ["ingress"], "messages": ["put"], "rules": rules}]}


@dataclass
class NodeView:
    id: str
    kind: str
    leaders: tuple[str, ...] = ()
    alive: bool = False
    state: codec.VesselState | None = None
    received: float = -math.inf
    telemetry: codec.Telemetry | None = None
    stale: bool = False
    flags: int = 0
    alerts: deque[str] = field(default_factory=lambda: deque(maxlen=5))
    gate: SequenceGate | None = None


@dataclass
class Supervisor:
    session: zenoh.Session
    formation: Formation
    formation_text: str
    stale_periods: float | None = None  # sampling periods of silence after which a state is stale (None: the file's)
    clock: Callable[[], float] = time.monotonic
    wall_clock: Callable[[], float] = time.time
    traffic_advice: bool = True  # False: a lockstep world gives the advisories, tick by tick (sim_harness.world)
    lockstep: bool = False  # the vessels' states from the world's truth (see the module docstring)

    def __post_init__(self) -> None:
        f = self.formation
        self.fleet = f.fleet
        self.period = 1.0 / f.rate_hz
        self.sample_period = f.telemetry_every * self.period  # states come at most this often (`sampling`)
        periods = f.stale_periods if self.stale_periods is None else self.stale_periods
        self.stale_bound_s = periods * self.sample_period + f.link_latency_s
        self.nodes: dict[str, NodeView] = {n.id: NodeView(n.id, "leader") for n in f.leaders}
        for v in f.vessels:
            self.nodes[v.id] = NodeView(v.id, "vessel", v.follow.leaders)
        for view in self.nodes.values():
            view.gate = SequenceGate(self.period)
        self.rejected = 0
        self.rejections = Rejections()  # the undecodable payloads, by key, told at most once a while
        self._declared = Declared()  # undeclared together at the end
        self._close_pairs: set[tuple[str, str]] = set()
        self.published_alerts: deque[codec.Alert] = deque(maxlen=ALERTS_KEPT)
        self._me = NodeView(SUPERVISOR_ID, "supervisor")  # where the supervisor's own alerts are kept
        self._closing = False
        self.versions = Versions(f, self.formation_text, self.wall_clock)
        self._payload = codec.encode(self.versions.message())
        self.traffic = TrafficRule(f)  # who gives way to whom (swarm.core.traffic), every sampling period
        self.lost_hulls = LostHulls(f)  # the hulls of vessels whose liveliness has gone, kept clear of
        self._traffic_version = self.versions.live.version
        self._pub_traffic: Any = None  # declared by `start`
        self._ticks = 0
        self._plan_problems: set[str] = set()  # virtual leaders off the fleet's plan time (`plan.time`)
        self.checker = ApplyChecker(keys.formation_apply(f.fleet), self._answer_apply)  # off zenoh's thread

    def start(self) -> None:
        s, f = self.session, self.fleet
        self._pub_alert = s.declare_publisher(keys.alert(f, SUPERVISOR_ID),
                                              congestion_control=zenoh.CongestionControl.BLOCK)
        self._declared.add(self._pub_alert)
        self._pub_traffic = s.declare_publisher(keys.traffic(f), congestion_control=zenoh.CongestionControl.BLOCK)
        self._declared.add(self._pub_traffic)
        self._declared.add(s.declare_queryable(keys.formation(f), self._on_formation_query))
        self._declared.add(s.declare_queryable(keys.formation_apply(f), self.checker.on_query))
        self._declared.add(s.declare_queryable(keys.status(f), self._on_status_query))
        self._declared.add(s.declare_queryable(keys.cmd(f, SUPERVISOR_ID), self._on_command))
        # Direct callbacks: they decode and store, nothing more (no Python thread per message).
        if self.lockstep:
            self._declared.add(s.declare_subscriber(keys.world_truth(f), direct(self._on_truth)))
        else:
            self._declared.add(s.declare_subscriber(keys.all_states(f), direct(self._on_state)))
        self._declared.add(s.declare_subscriber(keys.all_telemetry(f), direct(self._on_telemetry)))
        self._declared.add(s.liveliness().declare_subscriber(keys.all_alive(f), self._on_alive,
                                                                history=True))
        self._declared.add(s.liveliness().declare_token(keys.alive(f, SUPERVISOR_ID)))
        s.put(keys.formation(f), self._payload, congestion_control=zenoh.CongestionControl.BLOCK)

    # --- callbacks: decode, store ---------------------------------------------------------------

    def _on_formation_query(self, query: zenoh.Query) -> None:
        query.reply(keys.formation(self.fleet), self._payload)

    def _on_command(self, query: zenoh.Query) -> None:
        """The operator's `clear` of a lost hull; any other command is the nodes' (no answer here)."""
        payload = query.payload.to_bytes() if query.payload is not None else b""
        with contextlib.suppress(codec.WireError):
            if codec.decode(payload, "C").command != codec.CLEAR:  # type: ignore[union-attr]
                return
        answer, _ = answer_command(payload, SUPERVISOR_ID, CommandQueue(), "supervisor", self.lost_hulls.clear)
        query.reply(keys.cmd(self.fleet, SUPERVISOR_ID), answer)

    def _answer_apply(self, payload: bytes) -> bytes:
        """On the checker's thread (`swarm.roles.versions.ApplyChecker`): one apply request checked and answered."""
        states = {v.id: v.state.state for v in list(self.nodes.values())
                  if v.kind == "vessel" and v.alive and v.state is not None}
        answer, announcement = self.versions.apply(payload, states)
        if announcement is not None:
            self._publish(announcement)
            self._alert("info", "formation.version", self._me, answer["text"])
        else:
            self._alert("error", "formation.refused", self._me, "; ".join(answer["findings"]))
        return json.dumps(answer).encode("utf-8")

    def _publish(self, msg: codec.FormationMessage) -> None:
        self._payload = codec.encode(msg)
        if not self._closing:
            with contextlib.suppress(zenoh.ZError):
                self.session.put(keys.formation(self.fleet), self._payload,
                                 congestion_control=zenoh.CongestionControl.BLOCK)

    def _on_status_query(self, query: zenoh.Query) -> None:
        query.reply(keys.status(self.fleet), json.dumps(self.status()).encode("utf-8"))

    def _on_state(self, sample: zenoh.Sample) -> None:
        node_id = keys.id_from_key(str(sample.key_expr))
        view = self.nodes.get(node_id or "")
        try:
            msg = codec.decode(sample.payload.to_bytes(), "S", node_id)
        except Exception as exc:
            self._drop(sample, exc)
            return
        if view is None:
            self.rejected += 1
            return
        assert isinstance(msg, codec.VesselState)
        now = self.clock()
        if view.gate is not None and not view.gate.offer(msg, now):
            self.rejected += 1  # old, replayed, too far ahead, or of another epoch
            return
        view.state = msg
        view.received = now

    def _on_truth(self, sample: zenoh.Sample) -> None:
        """Lockstep: each vessel's state of the truth's tick, from its true hull and its act's record."""
        try:
            msg = codec.decode(sample.payload.to_bytes(), "W")
        except Exception as exc:
            self._drop(sample, exc)
            return
        assert isinstance(msg, codec.WorldTruth)
        now, records = self.clock(), {a.id: a for a in msg.records}
        for hull in msg.hulls:
            view, rec = self.nodes.get(hull.id), records.get(hull.id)
            if view is not None and view.kind == "vessel" and rec is not None:
                view.state = codec.VesselState(hull.id, msg.tick, msg.t, hull.state, hull.accel, rec.mode,
                                               rec.flags & ~codec.FLAG_RECORD, rec.ref)
                view.received = now

    def _on_telemetry(self, sample: zenoh.Sample) -> None:
        node_id = keys.id_from_key(str(sample.key_expr))
        view = self.nodes.get(node_id or "")
        try:
            msg = codec.decode(sample.payload.to_bytes(), "T", node_id)
        except Exception as exc:
            self._drop(sample, exc)
            return
        if view is not None:
            assert isinstance(msg, codec.Telemetry)
            view.telemetry = msg

    def _drop(self, sample: zenoh.Sample, exc: Exception) -> None:
        """A payload that cannot be decoded: counted, and told as `input.rejected` (`swarm.core.rejections`)."""
        self.rejected += 1
        self.rejections.note(str(sample.key_expr), str(exc))

    def _on_alive(self, sample: zenoh.Sample) -> None:
        node_id = keys.id_from_key(str(sample.key_expr))
        view = self.nodes.get(node_id or "")
        if view is None:
            return
        alive = sample.kind == zenoh.SampleKind.PUT
        if view.kind == "vessel" and view.alive != alive:
            (self.versions.back if alive else self.versions.gone)(view.id)
        if view.alive and not alive:
            self._alert("warning", "liveliness.lost", view, f"{view.id} is gone (liveliness)")
        elif alive and not view.alive and view.received > -math.inf:
            self._alert("info", "liveliness.back", view, f"{view.id} is back")
        view.alive = alive
        if view.gate is not None:
            view.gate.presence(alive)  # no takeover under another epoch while the token stays

    # --- periodic -------------------------------------------------------------------------------

    def tick(self) -> None:
        now = self.clock()
        bound = self.stale_bound_s
        for view in self.nodes.values():
            stale = view.state is not None and now - view.received > bound
            if stale and not view.stale:
                self._alert("warning", "state.stale", view,
                            f"{view.id}: last state {now - view.received:.3f} s ago (bound {bound:.3f} s)")
            elif view.stale and not stale:
                self._alert("info", "state.back", view, f"{view.id}: states again")
            view.stale = stale
            tel = view.telemetry
            if tel is not None:
                rising = tel.flags & ~view.flags
                for bit, code, text in FLAG_ALERTS:
                    if rising & bit:
                        self._alert("warning", code, view, f"{view.id}: {text}")
                view.flags = tel.flags
        for text in self.rejections.due(now):
            self._alert("warning", "input.rejected", self._me, text)
        self._check_separation()
        if not self.lockstep and self._ticks % PLAN_CHECK_EVERY == 0:
            self._check_plan_time()
        if self.traffic_advice and self._ticks % self.formation.telemetry_every == 0:
            self._advise()
        self._ticks += 1
        said = self.versions.tick()
        for entry in said:
            self._alert(entry.level, "formation.version", self._me, entry.text)
        if said:
            self._publish(self.versions.message())

    def _check_separation(self) -> None:
        minimum = self.formation.checks.min_separation_m
        boats = [v for v in self.nodes.values() if v.kind == "vessel" and v.state is not None and not v.stale]
        close: set[tuple[str, str]] = set()
        for i, a in enumerate(boats):
            for b in boats[i + 1:]:
                assert a.state is not None and b.state is not None
                dist = math.hypot(a.state.state.x - b.state.state.x, a.state.state.y - b.state.state.y)
                if dist < minimum:
                    pair = (min(a.id, b.id), max(a.id, b.id))
                    close.add(pair)
                    if pair not in self._close_pairs:
                        self._alert("warning", "separation", a,
                                    f"{pair[0]} and {pair[1]} are {dist:.2f} m apart (minimum {minimum:g} m)")
        self._close_pairs = close

    def _check_plan_time(self) -> None:
        """`plan.time`: a moving virtual leader that is not where the fleet's plan time puts it
        (`swarm.core.plan_time`), once while it lasts, and an `info` when it is back."""
        moving = {v.id: (v.state.t, v.state.state.x, v.state.state.y) for v in self.nodes.values()
                  if v.kind == "leader" and v.state is not None and not v.stale and v.alive
                  and v.state.mode != Mode.IDLE.value}
        problems = plan_time_problems(self.versions.live.current, moving)
        for leader_id in sorted(set(problems) - self._plan_problems):
            self._alert("warning", "plan.time", self.nodes[leader_id], problems[leader_id])
        for leader_id in sorted(self._plan_problems - set(problems)):
            self._alert("info", "plan.time", self.nodes[leader_id], f"{leader_id} flies the fleet's plan time again")
        self._plan_problems = set(problems)

    def _advise(self) -> None:
        """The traffic rule on the fresh states: the advisories published (when there are any),
        and an alert for each pair that comes into conflict."""
        live = self.versions.live
        if live.version != self._traffic_version:
            self.traffic.set_formation(live.current)
            self._traffic_version = live.version
        fresh = {v.id: v.state for v in self.nodes.values() if v.state is not None and not v.stale and v.alive}
        heard = {x: (m.t, m.state) for x, m in fresh.items()}
        gone = {v.id for v in self.nodes.values() if v.kind == "vessel" and not v.alive}
        advisories = self.traffic.advise(heard, {x: m.seq for x, m in fresh.items()},
                                         {x: m.mode for x, m in fresh.items() if self.nodes[x].kind == "vessel"},
                                         self.lost_hulls.update(heard, gone, {
                                             x: v.telemetry.w_hat[:2] for x, v in self.nodes.items()
                                             if x in heard and v.telemetry is not None}))
        for a in self.traffic.first_named:
            self._alert("warning", "traffic", self.nodes[a.give_way], describe(a, self.traffic.separation_m))
        if advisories and not self._closing and self._pub_traffic is not None:
            with contextlib.suppress(zenoh.ZError):
                self._pub_traffic.put(codec.encode(codec.Traffic(None, self.wall_clock(), tuple(advisories))))

    def _alert(self, level: str, code: str, view: NodeView, text: str) -> None:
        alert = codec.Alert(SUPERVISOR_ID, time.time(), level, code, text)
        view.alerts.append(f"{level}: {code}: {text}")
        self.published_alerts.append(alert)
        if self._closing:
            return  # callbacks still draining while the supervisor shuts down
        with contextlib.suppress(zenoh.ZError):
            self._pub_alert.put(codec.encode(alert))

    def status(self) -> dict[str, Any]:
        now = self.clock()
        nodes = []
        for view in self.nodes.values():
            tel = view.telemetry
            nodes.append({
                "id": view.id, "kind": view.kind, "alive": view.alive, "leaders": list(view.leaders),
                "mode": (tel.mode if tel else (view.state.mode if view.state else None)),
                "state_age_s": (now - view.received) if view.state is not None else None,
                "error_m": (tel.error_m if tel and math.isfinite(tel.error_m) else None),
                "rejected": tel.rejected if tel else None,
                "alerts": list(view.alerts),
            })
        current = self.versions.live.current
        for node in nodes:
            if node["kind"] == "vessel":
                node["leaders"] = (list(current.vessel(node["id"]).follow.leaders)
                                   if node["id"] in {v.id for v in current.vessels} else [])
        return {"fleet": self.fleet, "version": self.versions.live.version, "nodes": nodes,
                "rejected_by_supervisor": self.rejected}

    def run(self, stop: threading.Event) -> None:
        try:
            while not stop.is_set():
                self.tick()
                stop.wait(self.period)
        finally:
            self._closing = True
            self.checker.close()
            self._declared.close()
