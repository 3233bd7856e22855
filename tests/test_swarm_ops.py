"""The supervisor's alerts, `swarm status` and `swarm cmd`, the router's exit, and a leader's return."""

from __future__ import annotations

import math
import signal
import time

import pytest

from formation_config.fileformat import formation_from_mapping
from formation_config.steady import start_pose
from swarm.cli import main
from swarm.core.boat import LocalHull
from swarm.core.supervision import SupervisorCore
from swarm.core.supervisor_bus import LoopbackSupervisorBus
from swarm.roles.supervisor import Supervisor
from swarm.runtime.processes import free_port, wait_for_port
from swarm.wire import codec
from tests.test_swarm_nodes import CHAIN, FORMATION, Running, node
from tests.zenoh_helpers import hub, spawn_swarm, stop_process, wait_until
from vessel.control.base import ControlContext
from vessel.control.modes import Command, Mode
from vessel.control.stack import ControlStack
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics


class FakeSample:
    def __init__(self, key: str, data: bytes) -> None:
        self.key_expr = key
        self.payload = self
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class FakePublisher:
    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def put(self, data: bytes) -> None:
        self.sent.append(data)


def _state(vid: str, seq: int, x: float, y: float) -> bytes:
    return codec.encode(codec.VesselState(vid, seq, time.time(), HullState(x, y, 0.0, 0.5, 0.0, 0.0),
                                          BodyAcceleration(0.0, 0.0, 0.0), "formation", 0))


def _telemetry(vid: str, seq: int, flags: int) -> bytes:
    nan2 = (math.nan, math.nan)
    return codec.encode(codec.Telemetry(vid, seq, time.time(), "formation", "", 90.0, 0.0, nan2, nan2, nan2,
                                        nan2, 0.05, flags, 0, {}, (0.0, 0.0, 0.0)))


def supervised(formation, **kw) -> tuple[SupervisorCore, LoopbackSupervisorBus]:
    """A supervisor core of `formation` started on a loopback bus (no zenoh)."""
    bus = LoopbackSupervisorBus(formation.fleet)
    sup = SupervisorCore(formation, "", bus, **kw)
    sup.start()
    return sup, bus


def test_supervisor_turns_telemetry_and_states_into_alerts():
    now = [100.0]
    sup, bus = supervised(FORMATION, clock=lambda: now[0])
    for vid in ("F1", "F2", "F3"):
        bus.set_alive(vid, True)
    bus.deliver_state("F1", _state("F1", 1, 0.0, 0.0))
    bus.deliver_state("F2", _state("F2", 1, 1.0, 0.0))  # 1 m apart
    bus.deliver_telemetry("F1", _telemetry("F1", 1, codec.FLAG_SLIDING | codec.FLAG_DET_LOW | codec.FLAG_SATURATED))
    bus.deliver_state("F3", b"garbage")
    sup.tick()
    codes = {a.code for a in sup.published_alerts}
    assert {"sliding-condition", "det-margin", "saturation", "separation"} <= codes
    assert sup.rejected == 1
    assert len(bus.alerts) == len(sup.published_alerts)
    count = len(sup.published_alerts)
    sup.tick()  # edges only: nothing new
    assert len(sup.published_alerts) == count
    now[0] += 1.0  # no states for a second: both vessels stale
    sup.tick()
    assert sum(a.code == "state.stale" for a in sup.published_alerts) == 2
    bus.set_alive("F1", False)
    assert any(a.code == "liveliness.lost" for a in sup.published_alerts)
    status = sup.status()
    f1 = next(n for n in status["nodes"] if n["id"] == "F1")
    assert f1["mode"] == "formation" and f1["error_m"] == pytest.approx(0.05)


def test_the_supervisor_forgets_a_lost_hull_the_operator_clears_until_the_boat_is_heard_again():
    now = [100.0]
    sup, bus = supervised(FORMATION, clock=lambda: now[0], wall_clock=lambda: now[0])
    for vid in ("F1", "F2", "F3"):
        bus.set_alive(vid, True)
    every = sup.formation.telemetry_every  # the rule runs on every this many ticks

    def ticks() -> None:
        for _ in range(every):
            sup.tick()

    bus.deliver_state("F2", _state("F2", 1, 0.0, 0.0))
    ticks()
    bus.set_alive("F2", False)
    ticks()
    assert sup.lost_hulls._lost == {"F2"}

    def clear(subject: str, command: str = "clear") -> list[codec.Ack]:
        answer = bus.command(codec.encode(codec.CommandMessage(command, "*", now[0], "operator", subject)))
        return [] if answer is None else [codec.decode(answer, "K")]  # type: ignore[list-item]

    assert clear("F2", "hold") == []  # a mode's command is the nodes': the supervisor does not answer it
    (ack,) = clear("F2")
    assert ack.accepted and ack.text == "F2's hull cleared: no obstacle until it is heard again"
    (ack,) = clear("F2")
    assert ack.text == "F2's hull was cleared already"
    ticks()
    assert sup.lost_hulls._lost == set()
    bus.set_alive("F2", True)
    bus.deliver_state("F2", _state("F2", 2, 0.5, 0.0))
    ticks()  # heard again: a boat; lost again, a hull again
    bus.set_alive("F2", False)
    ticks()
    assert sup.lost_hulls._lost == {"F2"}
    (ack,) = clear("")
    assert not ack.accepted and "names no lost boat" in ack.text


def test_status_and_cmd_commands(capsys):
    text = ('fleet = "chain"\nrate_hz = 20.0\n[[leaders]]\nid = "L1"\ntrajectory = "line"\nspeed_mps = 0.5\n'
            'start = { x_m = 0.0, y_m = 0.0 }\n[[vessels]]\nid = "F1"\n'
            'follow = { scheme = "l-psi", leader = "L1", l_m = 3.0, psi_deg = 180.0 }\n')
    formation = formation_from_mapping({**CHAIN, "vessels": CHAIN["vessels"][:1]}, "one.toml")
    with hub() as h:
        run = Running()
        try:
            run.add(Supervisor(h.open(), formation, text))
            f1 = node(h.open(), formation, "F1")
            f1.auto_start = False
            run.add(f1)
            link = ["--connect", h.endpoint]
            assert main(["cmd", "start", "--fleet", "chain", "--all", "--timeout", "1", *link]) == 0
            out, err = capsys.readouterr()
            assert "F1: accepted start" in out
            assert "not running (no liveliness token), so not commanded: L1" in err  # L1 is not started here
            assert wait_until(lambda: f1.last is not None and f1.last.mode is not Mode.IDLE, 5.0)
            assert main(["status", "--fleet", "chain", "--json", *link]) == 0
            report = __import__("json").loads(capsys.readouterr().out)
            assert {n["id"] for n in report["nodes"]} == {"L1", "F1"}
            assert main(["status", "--fleet", "chain", *link]) == 0
            assert "F1" in capsys.readouterr().out
            assert main(["cmd", "clear", "F1", "--fleet", "chain", "--timeout", "1", *link]) == 0
            out, err = capsys.readouterr()  # F1 is no lost hull: the supervisor and F1 itself say so
            assert "supervisor: accepted clear (supervisor; F1 is no lost hull here)" in out
            assert "F1: accepted clear (" in out and "F1 is no lost hull here" in out
            assert main(["cmd", "clear", "--fleet", "chain", *link]) == 2
            assert "clear needs the lost boat's id" in capsys.readouterr().err
            assert main(["cmd", "stop", "--fleet", "chain", "--id", "F1", *link]) == 0
            assert wait_until(lambda: f1.last is not None and f1.last.mode is Mode.IDLE, 5.0)
            assert main(["status", "--fleet", "nobody", "--timeout", "0.5", *link]) == 1
            assert "no status" in capsys.readouterr().err
        finally:
            run.close()


@pytest.mark.slow
def test_router_exits_cleanly_on_sigterm():
    port = free_port()
    p = spawn_swarm("router", "--listen", f"tcp/127.0.0.1:{port}")
    try:
        assert wait_for_port(port, 20.0)
        start = time.monotonic()
        p.send_signal(signal.SIGTERM)
        p.wait(timeout=30.0)  # how soon depends on the CPU left (about 0.1 s on a quiet machine)
        assert p.returncode == 0
        print(f"router exited {time.monotonic() - start:.2f} s after SIGTERM")
    finally:
        stop_process(p)


def test_leader_return_reseeds_without_a_jump():
    """Formation -> leader lost (failsafe) -> back: course keeping, then formation again with the
    planned outputs starting where the outputs are."""
    vessel = FORMATION.vessel("F1")
    hull = LocalHull(vessel.settings.params, start_pose(FORMATION, "F1"))
    ctl = ControlStack(ControlContext(vessel.settings.params, vessel.follow_spec()))
    t, dt = 0.0, 0.05
    entries = []
    last_mode = None
    for k in range(1600):
        t = k * dt
        lost = 700 <= k < 760
        leader = None if lost else PointKinematics(0.5 * t, 0.0, 0.5, 0.0, 0.0, 0.0)
        fix = hull.read()
        tel = ctl.tick(t, dt, fix.state, fix.accel, (leader,), Command.START if k == 0 else None)
        if tel.mode is Mode.FORMATION and last_mode is not Mode.FORMATION:
            entries.append(tel)
        last_mode = tel.mode
        if lost:
            assert tel.mode is Mode.FAILSAFE and tel.command.n_rps == 0.0
        hull.command(tel.command)
        hull.advance(dt)
    assert len(entries) == 2
    for tel in entries:  # re-seeded: no step in the desired outputs
        assert tel.tracking.y_d == pytest.approx(tel.tracking.y, abs=1e-9)
    assert tel.mode is Mode.FORMATION and abs(tel.tracking.error[0]) < 0.3  # and back in formation
