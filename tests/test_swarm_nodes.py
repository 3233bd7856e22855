"""Vessel nodes, leaders and the supervisor on in-process Zenoh sessions (loopback, scouting off)."""

from __future__ import annotations

import math
import random
import signal
import threading
import time

import pytest
import zenoh

from formation_config.fileformat import formation_from_mapping
from formation_config.steady import start_pose
from swarm.cli import main
from swarm.commands.nodes import fetch_formation
from swarm.core.boat import LocalHull
from swarm.roles.leader import LOCKSTEP_LEAD_TICKS, LeaderNode
from swarm.roles.node import VesselNode
from swarm.roles.supervisor import Supervisor
from swarm.wire import codec, keys
from tests.test_wire import mutations
from tests.zenoh_helpers import hub, spawn_swarm, stop_process, wait_until
from vessel.control.modes import Mode

CHAIN = {
    "fleet": "chain", "rate_hz": 20.0,
    "leaders": [{"id": "L1", "trajectory": "line", "speed_mps": 0.5,
                 "start": {"x_m": 0.0, "y_m": 0.0, "heading_deg": 0.0}}],
    "vessels": [
        {"id": "F1", "follow": {"scheme": "l-psi", "leader": "L1", "l_m": 3.0, "psi_deg": 180.0}},
        {"id": "F2", "follow": {"scheme": "l-psi", "leader": "F1", "l_m": 3.0, "psi_deg": 180.0}},
        {"id": "F3", "follow": {"scheme": "l-psi", "leader": "F2", "l_m": 3.0, "psi_deg": 180.0}},
    ],
}
FORMATION = formation_from_mapping(CHAIN, "chain.toml")


class Running:
    """Runners (nodes, leaders, supervisors) each on its own thread; stopped and joined at exit."""

    def __init__(self) -> None:
        self.stop = threading.Event()
        self.threads: list[threading.Thread] = []
        self.errors: list[BaseException] = []

    def add(self, runner) -> None:
        runner.start()

        def body() -> None:
            try:
                runner.run(self.stop)
            except BaseException as exc:  # surfaced by the test
                self.errors.append(exc)

        t = threading.Thread(target=body, daemon=True)
        t.start()
        self.threads.append(t)

    def close(self) -> None:
        self.stop.set()
        for t in self.threads:
            t.join(timeout=5)
        assert not any(t.is_alive() for t in self.threads)


def node(session, formation, vid, **kw):
    vessel = formation.vessel(vid)
    return VesselNode(session, formation, vid, LocalHull(vessel.settings.params, start_pose(formation, vid)),
                      auto_start=True, **kw)


def test_follower_subscribes_only_to_its_leaders_state_keys():
    with hub() as h:
        f2 = node(h.open(), FORMATION, "F2")
        f2.start()
        try:
            assert f2.subscribed_keys == [keys.state("chain", "F1")]
            other = h.open()
            to_leader = other.declare_publisher(keys.state("chain", "F1"))
            to_others = [other.declare_publisher(keys.state("chain", x)) for x in ("L1", "F3")]
            # Independent check through zenoh itself: only the leader's key has a subscriber.
            assert wait_until(lambda: to_leader.matching_status.matching, 5.0)
            assert not any(p.matching_status.matching for p in to_others)
            for p in (to_leader, *to_others):
                p.undeclare()
        finally:
            f2.shutdown()


@pytest.mark.slow
def test_three_deep_chain_forms_up():
    with hub() as h:
        run = Running()
        try:
            run.add(LeaderNode(h.open(), FORMATION, "L1"))
            nodes = [node(h.open(), FORMATION, vid) for vid in ("F1", "F2", "F3")]
            for n in nodes:
                run.add(n)

            def formed() -> bool:
                return all(n.last is not None and n.last.mode is Mode.FORMATION and n.last.tracking is not None
                           for n in nodes)

            assert wait_until(formed, 60.0, 0.1), [(n.vessel_id, n.last.mode if n.last else None)
                                                   for n in nodes]
            assert not run.errors
        finally:
            run.close()


def _leader_loss(how: str, tmp_path) -> None:
    formation = formation_from_mapping({**CHAIN, "vessels": CHAIN["vessels"][:1]}, "one.toml")
    path = str(tmp_path / "one.toml")
    with open(path, "w") as fh:
        fh.write('fleet = "chain"\nrate_hz = 20.0\n[[leaders]]\nid = "L1"\ntrajectory = "line"\n'
                 'speed_mps = 0.5\nstart = { x_m = 0.0, y_m = 0.0 }\n[[vessels]]\nid = "F1"\n'
                 'follow = { scheme = "l-psi", leader = "L1", l_m = 3.0, psi_deg = 180.0 }\n')
    with hub() as h:
        leader = spawn_swarm("leader", "run", "--formation", path, "--id", "L1", "--connect", h.endpoint)
        run = Running()
        alerts: list[codec.Alert] = []
        watcher = h.open()
        sub = watcher.declare_subscriber(keys.alert("chain", "F1"), lambda s: alerts.append(
            codec.decode(s.payload.to_bytes(), "A")))
        try:
            f1 = node(h.open(), formation, "F1")
            run.add(f1)
            slot = f1.slots["L1"]
            assert wait_until(lambda: not slot.stale and f1.last is not None
                              and f1.last.mode in (Mode.INIT, Mode.FORMATION), 20.0)
            if how == "kill":
                leader.send_signal(signal.SIGKILL)
            else:
                leader.send_signal(signal.SIGSTOP)
            # How soon a tick notices depends on the CPU left to this process; what holds on any
            # machine: it is noticed, by the rule, and the node fails safe and says so. A killed
            # leader's liveliness token goes with its connection (stale at once); a frozen one keeps
            # it, and goes stale by age: not before its last state is three periods old.
            assert wait_until(lambda: slot.stale, 20.0)
            assert wait_until(lambda: f1.last is not None and f1.last.mode is Mode.FAILSAFE, 20.0)
            assert wait_until(lambda: any(a.code == "leader.stale" for a in alerts), 20.0)
            if how == "stop":
                bound = f1.freshness.stale_after_s  # three periods
                assert bound == pytest.approx(3 * f1.period)
                stale = next(a for a in alerts if a.code == "leader.stale")
                assert float(stale.text.split("last state ")[1].split(" s ago")[0]) > bound - 0.0005, stale.text
            assert not run.errors
        finally:
            sub.undeclare()
            if how == "stop":
                leader.send_signal(signal.SIGCONT)
            stop_process(leader)
            run.close()


@pytest.mark.slow
def test_leader_lost_by_sigkill_is_detected_by_the_rule(tmp_path):
    _leader_loss("kill", tmp_path)


@pytest.mark.slow
def test_leader_frozen_by_sigstop_is_detected_by_the_rule(tmp_path):
    _leader_loss("stop", tmp_path)


def test_supervisor_refuses_a_singular_formation(tmp_path, capsys):
    path = tmp_path / "singular.toml"
    path.write_text('fleet = "bad"\nrate_hz = 20.0\n[defaults]\nd_m = 0.25\n[[leaders]]\nid = "L1"\n'
                    'trajectory = "line"\nspeed_mps = 0.5\nstart = { x_m = 0.0, y_m = 0.0 }\n'
                    '[[vessels]]\nid = "F1"\nfollow = { scheme = "l-psi", leader = "L1", l_m = 3.0, '
                    'psi_deg = 180.0 }\n')
    assert main(["supervisor", "--formation", str(path)]) == 1
    err = capsys.readouterr().err
    assert "singular.d-band" in err and "refuses" in err


def test_late_joiner_gets_the_formation_by_query():
    text = "# the file as the supervisor read it\n" + (
        'fleet = "chain"\nrate_hz = 20.0\n[[leaders]]\nid = "L1"\ntrajectory = "line"\nspeed_mps = 0.5\n'
        'start = { x_m = 0.0, y_m = 0.0 }\n[[vessels]]\nid = "F1"\n'
        'follow = { scheme = "l-psi", leader = "L1", l_m = 3.0, psi_deg = 180.0 }\n')
    from formation_config.fileformat import parse_formation

    with hub() as h:
        run = Running()
        try:
            run.add(Supervisor(h.open(), parse_formation(text, "x.toml"), text))
            late = h.open()
            formation, received = fetch_formation(late, "chain", timeout_s=10.0)
            assert received == text
            assert [v.id for v in formation.vessels] == ["F1"]
        finally:
            run.close()


def test_a_lockstep_leader_publishes_nothing_before_the_worlds_first_clock():
    """The world puts its first clock once the recorder and the supervisor are present, so a lockstep
    leader that published its first states on seeing its followers alone could send them before the
    recorder subscribed (the recording then lacked ticks 0-16). It waits for the clock: nothing
    comes while its follower is present and the clock is silent, then ticks 0-20 at clock 0 (its lead)."""
    one = formation_from_mapping({**CHAIN, "vessels": CHAIN["vessels"][:1]}, "one.toml")
    for clock_comes in (True, False):
        with hub() as h:
            seqs: list[int] = []
            other = h.open()
            other.declare_subscriber(keys.state("chain", "L1"), lambda s, seqs=seqs: seqs.append(
                codec.decode(s.payload.to_bytes(), "S", "L1").seq))
            clock = other.declare_publisher(keys.sim_clock("chain"), congestion_control=zenoh.CongestionControl.BLOCK)
            leader = LeaderNode(h.open(), one, "L1")
            leader.start(lockstep=True)
            stop = threading.Event()
            # Without a clock it publishes anyway after first_clock_s (a first clock lost on the way).
            thread = threading.Thread(target=leader.run_lockstep, args=(stop, 30.0 if clock_comes else 1.5),
                                      daemon=True)
            thread.start()
            try:
                token = other.liveliness().declare_token(keys.alive("chain", "F1"))  # its follower is there
                assert wait_until(lambda clock=clock: clock.matching_status.matching, 5.0)
                if clock_comes:
                    # Bounded: the old leader sent ticks 0-19 within milliseconds of seeing its follower.
                    assert not wait_until(lambda seqs=seqs: bool(seqs), 1.0), f"states before any clock: {seqs}"
                    clock.put(codec.encode(codec.Clock(0, 0.0)))
                    assert wait_until(lambda seqs=seqs: len(seqs) > LOCKSTEP_LEAD_TICKS, 5.0), seqs
                    assert seqs == list(range(LOCKSTEP_LEAD_TICKS + 1))
                else:
                    assert wait_until(lambda seqs=seqs: len(seqs) >= LOCKSTEP_LEAD_TICKS, 10.0), seqs
                    assert seqs == list(range(LOCKSTEP_LEAD_TICKS))  # ahead of no clock: ticks 0-19
                token.undeclare()
            finally:
                stop.set()
                thread.join(timeout=5)
            assert not thread.is_alive()


@pytest.mark.slow
def test_garbage_on_the_leader_key_is_rejected_and_counted():
    with hub() as h:
        run = Running()
        try:
            f1 = node(h.open(), FORMATION, "F1")
            run.add(f1)
            telemetry: list[codec.Telemetry] = []
            watcher = h.open()
            sub = watcher.declare_subscriber(keys.telemetry("chain", "F1"), lambda s: telemetry.append(
                codec.decode(s.payload.to_bytes(), "T")))
            pub = watcher.declare_publisher(keys.state("chain", "L1"),
                                            congestion_control=zenoh.CongestionControl.BLOCK)
            assert wait_until(lambda: pub.matching_status.matching, 5.0)
            rng = random.Random(3)
            for _ in range(10_000):
                pub.put(mutations(rng))
            assert wait_until(lambda: f1.counters.rejected == 10_000, 20.0), f1.counters
            assert f1.counters.received == 0 and f1.slots["L1"].state is None
            assert wait_until(lambda: bool(telemetry) and telemetry[-1].rejected == 10_000, 5.0)
            ticks = f1.last.t if f1.last else 0.0
            assert wait_until(lambda: f1.last is not None and f1.last.t > ticks + 0.2, 5.0)  # still ticking
            assert not run.errors
            sub.undeclare()
            pub.undeclare()
        finally:
            run.close()


@pytest.mark.slow
@pytest.mark.parametrize("role", ["vessel", "leader", "supervisor"])
def test_processes_exit_cleanly_on_sigterm(tmp_path, role):
    path = tmp_path / "chain.toml"
    path.write_text('fleet = "chain"\nrate_hz = 20.0\n[[leaders]]\nid = "L1"\ntrajectory = "line"\n'
                    'speed_mps = 0.5\nstart = { x_m = 0.0, y_m = 0.0 }\n[[vessels]]\nid = "F1"\n'
                    'follow = { scheme = "l-psi", leader = "L1", l_m = 3.0, psi_deg = 180.0 }\n')
    args = {"vessel": ["vessel", "run", "--id", "F1", "--auto-start"],
            "leader": ["leader", "run", "--id", "L1"], "supervisor": ["supervisor"]}[role]
    with hub() as h:
        seen: list[codec.Telemetry] = []
        alive = threading.Event()
        watcher = h.open()
        token_key = keys.alive("chain", {"vessel": "F1", "leader": "L1", "supervisor": "supervisor"}[role])
        live = watcher.liveliness().declare_subscriber(token_key, lambda s: alive.set()
                                                       if s.kind == zenoh.SampleKind.PUT else None)
        sub = watcher.declare_subscriber(keys.telemetry("chain", "F1"), lambda s: seen.append(
            codec.decode(s.payload.to_bytes(), "T")))
        p = spawn_swarm(*args, "--formation", str(path), "--connect", h.endpoint)
        try:
            assert alive.wait(20.0), p.stderr.read1() if p.poll() is not None else "no token"
            if role == "vessel":
                assert wait_until(lambda: len(seen) > 5, 10.0)
            p.send_signal(signal.SIGTERM)
            p.wait(timeout=10.0)  # bounded: how fast is not a verdict a busy machine may decide
            assert p.returncode == 0, p.stderr.read()
            assert b"Traceback" not in p.stderr.read()
            if role == "vessel":
                assert wait_until(lambda: seen[-1].reason == "shut down", 2.0)
                assert seen[-1].n_rps == 0.0 and seen[-1].mode == "idle"
        finally:
            live.undeclare()
            sub.undeclare()
            stop_process(p)


def test_commands_are_acknowledged():
    with hub() as h:
        run = Running()
        try:
            f1 = VesselNode(h.open(), FORMATION, "F1", LocalHull(FORMATION.vessel("F1").settings.params,
                                                                 start_pose(FORMATION, "F1")))
            run.add(f1)
            client = h.open()
            acks: list[codec.Ack] = []

            def ask(command: str, target: str = "F1") -> None:
                payload = codec.encode(codec.CommandMessage(command, target, time.time()))
                for reply in client.get(keys.cmd("chain", "F1"), payload=payload, timeout=2.0):
                    if reply.ok is not None:
                        acks.append(codec.decode(reply.ok.payload.to_bytes(), "K"))

            assert wait_until(lambda: (ask("start"), bool(acks))[1], 10.0, 0.2)
            assert acks[-1].accepted and acks[-1].command == "start"
            assert wait_until(lambda: f1.last is not None and f1.last.mode is not Mode.IDLE, 5.0)
            ask("stop")
            assert wait_until(lambda: f1.last is not None and f1.last.mode is Mode.IDLE, 5.0)
            for reply in client.get(keys.cmd("chain", "F1"), payload=b"\x00garbage", timeout=2.0):
                assert reply.ok is not None and not codec.decode(reply.ok.payload.to_bytes(), "K").accepted
            assert not run.errors and math.isfinite(f1.period)
        finally:
            run.close()
