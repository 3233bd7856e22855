"""The supervisor without a transport: checks and publishes the formation, watches the fleet, raises
alerts, answers status. The formation flies without it.

Alerts it raises: a node's liveliness lost or back, a state older than `stale_periods` sampling
periods, a vessel's sliding-condition, det(b_hat)-margin or saturation flags (on their rising edge),
any two boats closer than the formation's minimum separation, each pair the traffic rule names
(`traffic`: one vessel gives way to another boat, see `swarm.core.traffic`), each new version of
the formation (`formation.version`: a repair after a loss, or a version applied by the operator;
`formation.refused` for one it refused), which `swarm.core.versions` keeps; and a virtual leader
that is not where the fleet's plan time puts it (`plan.time`: one started without `--epoch`, which
flies its plan again from t = 0; `swarm.core.plan_time`), checked every half second in real time.

It is not in the control loop, but it is the one process that sees every boat: each sampling period
it applies the traffic rule to the fresh states and publishes who gives way to whom. Without it the
fleet flies on, each node running the rule for itself (`swarm.core.neighbours`).

The core talks to the network through a `SupervisorBus` (`swarm.core.supervisor_bus`); what it
knows of each node is its `FleetView` (`swarm.core.fleet_view`). The transport samples the fleet's
states for it, at most the formation's `telemetry_hz` per node (`swarm.roles.supervisor.sampling`),
so a state is stale after `stale_periods` sampling periods; in lockstep (`lockstep`) it takes the
world's truth instead, sampled the same way, and its flag alerts come from the telemetry it keeps.
The alerts kept in memory (`published_alerts`, the last few per node in the status) are bounded.
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from formation_config.model import Formation
from swarm.core.commands import CommandQueue, answer_command
from swarm.core.fleet_view import FleetView, NodeView
from swarm.core.lost import LostHulls
from swarm.core.plan_time import plan_time_problems
from swarm.core.supervisor_bus import SupervisorBus
from swarm.core.traffic import TrafficRule, describe
from swarm.core.versions import Versions
from swarm.wire import codec
from swarm.wire.keys import SUPERVISOR_ID
from vessel.control.modes import Mode

PLAN_CHECK_EVERY = 10  # ticks between checks of the leaders' plan time (every 0.5 s at 20 Hz)
ALERTS_KEPT = 1000  # the newest alerts kept in `published_alerts` (the bus has them all)
FLAG_ALERTS = ((codec.FLAG_SLIDING, "sliding-condition", "sliding condition violated"),
               (codec.FLAG_DET_LOW, "det-margin", "det(b_hat) margin low"),
               (codec.FLAG_SATURATED, "saturation", "actuators saturated"))


class SupervisorCore:
    """The supervisor of `formation` (its file's text `formation_text`) on `bus`. `clock` is
    monotonic seconds, `wall_clock` the fleet's synchronised clock; `stale_periods` overrides the
    file's; `traffic_advice` False leaves the advisories to a lockstep world (`sim_harness.world`)."""

    def __init__(self, formation: Formation, formation_text: str, bus: SupervisorBus,
                 stale_periods: float | None = None, clock: Callable[[], float] = time.monotonic,
                 wall_clock: Callable[[], float] = time.time, traffic_advice: bool = True,
                 lockstep: bool = False) -> None:
        f = self.formation = formation
        self.formation_text = formation_text
        self.bus = bus
        self.clock = clock
        self.wall_clock = wall_clock
        self.traffic_advice = traffic_advice
        self.lockstep = lockstep  # the vessels' states from the world's truth (see the module docstring)
        self.fleet = f.fleet
        self.period = 1.0 / f.rate_hz
        self.sample_period = f.telemetry_every * self.period  # states come at most this often
        periods = f.stale_periods if stale_periods is None else stale_periods
        self.stale_bound_s = periods * self.sample_period + f.link_latency_s
        self.view = FleetView(f, clock)
        self.nodes = self.view.nodes
        self.published_alerts: deque[codec.Alert] = deque(maxlen=ALERTS_KEPT)
        self._me = NodeView(SUPERVISOR_ID, "supervisor")  # where the supervisor's own alerts are kept
        self._open = False  # puts go out from `start` to `close` (callbacks may still drain after)
        self._close_pairs: set[tuple[str, str]] = set()
        self.versions = Versions(f, formation_text, wall_clock)
        self._payload = codec.encode(self.versions.message())
        self.traffic = TrafficRule(f)  # who gives way to whom (swarm.core.traffic), every sampling period
        self.lost_hulls = LostHulls(f)  # the hulls of vessels whose liveliness has gone, kept clear of
        self._traffic_version = self.versions.live.version
        self._ticks = 0
        self._plan_problems: set[str] = set()  # virtual leaders off the fleet's plan time (`plan.time`)

    @property
    def rejected(self) -> int:
        """Payloads dropped: undecodable, of an unknown node, or refused by the sequence rule."""
        return self.view.rejected

    def start(self) -> None:
        """Open the bus (it declares its publishers first, so the presence it hears as it opens may alert)."""
        self._open = True
        self.bus.open(self)

    def close(self) -> None:
        self._open = False
        self.bus.close()

    def run(self, stop: threading.Event) -> None:
        """Tick once a period until `stop` is set, then close."""
        try:
            while not stop.is_set():
                self.tick()
                stop.wait(self.period)
        finally:
            self.close()

    # --- what the bus hands over (`swarm.core.supervisor_bus.SupervisorSink`) --------------------

    def on_state(self, key: str, payload: bytes) -> None:
        self.view.on_state(key, payload)

    def on_truth(self, payload: bytes) -> None:
        self.view.on_truth(payload)

    def on_telemetry(self, key: str, payload: bytes) -> None:
        self.view.on_telemetry(key, payload)

    def on_alive(self, node: str, alive: bool) -> None:
        view = self.nodes.get(node)
        if view is None:
            return
        if view.kind == "vessel" and view.alive != alive:
            (self.versions.back if alive else self.versions.gone)(view.id)
        if view.alive and not alive:
            self._alert("warning", "liveliness.lost", view, f"{view.id} is gone (liveliness)")
        elif alive and not view.alive and view.received > -math.inf:
            self._alert("info", "liveliness.back", view, f"{view.id} is back")
        view.alive = alive
        if view.gate is not None:
            view.gate.presence(alive)  # no takeover under another epoch while the token stays

    def on_command(self, payload: bytes) -> bytes | None:
        """The operator's `clear` of a lost hull; any other command is the nodes' (no answer here)."""
        with contextlib.suppress(codec.WireError):
            if codec.decode(payload, "C").command != codec.CLEAR:  # type: ignore[union-attr]
                return None
        answer, _ = answer_command(payload, SUPERVISOR_ID, CommandQueue(), "supervisor", self.lost_hulls.clear)
        return answer

    def on_apply(self, payload: bytes) -> bytes:
        """One apply request checked (`swarm.core.versions`) and answered; an accepted version announced."""
        answer, announcement = self.versions.apply(payload, self.view.vessel_hulls())
        if announcement is not None:
            self._publish(announcement)
            self._alert("info", "formation.version", self._me, answer["text"])
        else:
            self._alert("error", "formation.refused", self._me, "; ".join(answer["findings"]))
        return json.dumps(answer).encode("utf-8")

    def formation_payload(self) -> bytes:
        return self._payload

    def status_payload(self) -> bytes:
        return json.dumps(self.status()).encode("utf-8")

    # --- periodic -------------------------------------------------------------------------------

    def tick(self) -> None:
        now = self.clock()
        self._watch(now)
        for text in self.view.rejections.due(now):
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

    def _watch(self, now: float) -> None:
        """`state.stale` and `state.back` on each change, and the rising edge of each telemetry flag."""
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
        fresh = self.view.fresh()
        heard = {x: (m.t, m.state) for x, m in fresh.items()}
        gone = {v.id for v in self.nodes.values() if v.kind == "vessel" and not v.alive}
        advisories = self.traffic.advise(heard, {x: m.seq for x, m in fresh.items()},
                                         {x: m.mode for x, m in fresh.items() if self.nodes[x].kind == "vessel"},
                                         self.lost_hulls.update(heard, gone, {
                                             x: v.telemetry.w_hat[:2] for x, v in self.nodes.items()
                                             if x in heard and v.telemetry is not None}))
        for a in self.traffic.first_named:
            self._alert("warning", "traffic", self.nodes[a.give_way], describe(a, self.traffic.separation_m))
        if advisories and self._open:
            self.bus.put_traffic(codec.encode(codec.Traffic(None, self.wall_clock(), tuple(advisories))))

    def _publish(self, msg: codec.FormationMessage) -> None:
        self._payload = codec.encode(msg)
        if self._open:
            self.bus.put_formation(self._payload)

    def _alert(self, level: str, code: str, view: NodeView, text: str) -> None:
        alert = codec.Alert(SUPERVISOR_ID, time.time(), level, code, text)
        view.alerts.append(f"{level}: {code}: {text}")
        self.published_alerts.append(alert)
        if self._open:  # (not while callbacks drain as the supervisor shuts down)
            self.bus.put_alert(codec.encode(alert))

    def status(self) -> dict[str, Any]:
        """The fleet as `swarm status` shows it: each node, and the version in force."""
        nodes = self.view.rows(self.clock())
        current = self.versions.live.current
        for node in nodes:
            if node["kind"] == "vessel":
                node["leaders"] = (list(current.vessel(node["id"]).follow.leaders)
                                   if node["id"] in {v.id for v in current.vessels} else [])
        return {"fleet": self.fleet, "version": self.versions.live.version, "nodes": nodes,
                "rejected_by_supervisor": self.rejected}
