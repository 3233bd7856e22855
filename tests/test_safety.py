"""Safe whatever the transport, without a network: the epoch and sequence rule, the command queue,
who may send a wildcard command, a held virtual leader, reserved ids, the supervisor's checks.

Times are the tests' own (a list the clock reads), so every step is exact and takes no wall time.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from formation_config.checks import check_formation
from formation_config.fileformat import formation_from_mapping
from formation_config.instant import body_state
from formation_config.model import Formation
from formation_config.steady import steady_at
from swarm.cli import main
from swarm.core.boat import LocalHull
from swarm.core.bus import LoopbackBus
from swarm.core.commands import OPERATOR, CommandQueue, refusal
from swarm.core.node import NodeCore
from swarm.core.sequence import ADOPT_AFTER, SequenceGate
from swarm.roles.leader import LeaderNode
from swarm.wire import codec, keys
from tests.formations import base, formation
from tests.test_swarm_nodes import CHAIN
from tests.test_swarm_ops import FakePublisher, FakeSample, supervised
from vessel.control.modes import Command, Mode
from vessel.model.dynamics import BodyAcceleration, HullState

PERIOD = 0.05  # 20 Hz, the formations' rate [s]
STILL = (HullState(0, 0, 0, 0, 0, 0), BodyAcceleration(0, 0, 0))


def st(seq: int, t: float, epoch: int = 1, x: float = 0.0) -> codec.VesselState:
    return codec.VesselState("L1", seq, t, HullState(x, 0, 0, 0, 0, 0), STILL[1], epoch=epoch)


# --- the epoch and sequence rule ----------------------------------------------------------------


def stream(gate: SequenceGate, first_seq: int, n: int, start_s: float, epoch: int = 1) -> list[bool]:
    """Offer n states of one sender, one a period from `start_s` (its time = local time)."""
    return [gate.offer(st(first_seq + k, start_s + k * PERIOD, epoch), start_s + k * PERIOD) for k in range(n)]


def test_a_far_future_state_is_refused_and_the_real_stream_goes_on():
    gate = SequenceGate(PERIOD)
    assert all(stream(gate, 1, 10, 0.0))
    assert not gate.offer(st(2**62, 0.5), 0.5)  # same epoch, seq far ahead
    assert not gate.offer(st(12, 0.5 + 1e6), 0.5)  # next seq, sender time far ahead
    assert all(stream(gate, 11, 10, 0.5))  # not one real state lost
    assert gate.anchor is not None and gate.anchor.seq == 20 and gate.refused == 2


def test_a_forged_first_state_gives_way_to_the_real_stream_at_its_third_state():
    gate = SequenceGate(PERIOD)
    assert gate.offer(st(2**62, 1e9, epoch=666), 0.0)  # first: nothing to judge it by
    assert stream(gate, 1, 6, 0.1) == [False] * (ADOPT_AFTER - 1) + [True] * (7 - ADOPT_AFTER)
    assert ADOPT_AFTER <= 3  # "followed again within 3 periods"
    assert gate.anchor is not None and gate.anchor.epoch == 1


def test_a_restarted_sender_is_followed_again_and_a_replay_is_not():
    gate = SequenceGate(PERIOD)
    assert all(stream(gate, 1, 100, 0.0))
    assert not gate.offer(st(50, 2.5), 5.0)  # a replayed old state
    assert gate.foreign == 0  # a late one of the followed stream
    # The leader restarts: a new epoch, the sequence from 1 again, after 2 s of silence.
    assert stream(gate, 1, 4, 7.0, epoch=2) == [False, False, True, True]
    assert gate.anchor is not None and gate.anchor.epoch == 2
    assert gate.foreign == ADOPT_AFTER - 1  # the restart's refused states, not the one adopted
    assert not gate.offer(st(101, 7.2, epoch=1), 7.2)  # the old session's states mean nothing now


def test_a_second_stream_beside_a_live_one_is_never_adopted():
    gate = SequenceGate(PERIOD)
    for k in range(200):  # a forger at the same rate, interleaved, consistent with itself
        now = k * PERIOD
        assert gate.offer(st(k + 1, now), now)
        assert not gate.offer(st(k + 1, now + 0.01, epoch=99, x=3.0), now + 0.01)
    assert gate.anchor is not None and gate.anchor.epoch == 1 and gate.anchor.state.x == 0.0


def test_no_second_stream_takes_over_while_the_followed_senders_token_stays():
    """L1 stalls for 150 ms (three periods) while its liveliness token stays; a stream of another
    epoch, consistent with itself, runs from the stall on: never adopted. Once the token goes (the
    process ended), a restart's stream is adopted at its third state, as without presence."""
    gate = SequenceGate(PERIOD)
    gate.presence(True)
    assert all(stream(gate, 1, 20, 0.0))
    assert not any(stream(gate, 1, 200, 1.0 + 0.15, epoch=99))  # from the stall on, 10 s of it
    assert gate.anchor is not None and gate.anchor.epoch == 1
    assert all(stream(gate, 21, 5, 11.2))  # the real L1 again: followed at once
    gate.presence(False)
    gate.presence(True)  # the restarted process's token
    assert stream(gate, 1, 4, 12.0, epoch=2) == [False, False, True, True]
    assert not any(stream(gate, 1, 40, 12.5, epoch=98))  # and the new stream is held to the rule in its turn


def test_a_state_stamped_ahead_of_the_nodes_clock_beyond_the_bound_is_refused_and_told():
    """A forged L1 state stamped a day ahead (by its stamp it would stay fresh for a day) is refused
    before the sequence rule sees it, counted, and told as `input.rejected`; 0.3 s ahead (inside the
    0.5 s clock bound) is taken."""
    f, clock, bus, core = _f1_in_steady_formation()
    lead = f.leaders[0]
    clock[0] = 1.0
    bus.deliver_state("L1", codec.encode(codec.VesselState("L1", 1, 1.0 + 86400.0, *body_state(lead.trajectory, 1.0),
                                                           epoch=7)))
    assert core.slots["L1"].state is None and core.counters.rejected == 1
    bus.deliver_state("L1", codec.encode(codec.VesselState("L1", 1, 1.3, *body_state(lead.trajectory, 1.3), epoch=1)))
    assert core.slots["L1"].state is not None and core.slots["L1"].state.epoch == 1
    core.tick()
    told = [a.text for a in map(lambda p: codec.decode(p, "A"), bus.alerts) if a.code == "input.rejected"]
    assert len(told) == 1 and "stamped 8.64e+04 s ahead of this node's clock (bound 0.5 s)" in told[0], told
    core.shutdown()


def test_a_long_silence_is_not_taken_for_a_far_future_state():
    gate = SequenceGate(PERIOD)
    assert all(stream(gate, 1, 5, 0.0))
    # 100 s without a state (a cut link): 2000 states later by its own count, 100 s later by its clock.
    assert gate.offer(st(2005, 100.2), 100.2)


def test_a_senders_clock_step_is_followed_at_its_third_state_with_the_states_refused_on_the_way():
    """A sender's wall clock jumps 41.5 s against the receivers' monotonic clocks (seen on a virtual
    machine paused and set right): same epoch, the sequence goes on, its states far ahead in time."""
    gate = SequenceGate(PERIOD)
    assert all(stream(gate, 1, 10, 0.0))
    stepped = [st(11 + k, 0.5 + 41.5 + k * PERIOD) for k in range(5)]
    taken = [gate.offer(x, 0.5 + k * PERIOD) for k, x in enumerate(stepped)]
    assert taken == [False] * (ADOPT_AFTER - 1) + [True] * (6 - ADOPT_AFTER)
    assert gate.anchor is stepped[-1] and gate.foreign == ADOPT_AFTER - 1
    # At adoption the run was handed over: every state of the track, the accepted one last.
    gate2 = SequenceGate(PERIOD)
    assert all(stream(gate2, 1, 10, 0.0))
    runs = []
    for k, x in enumerate(stepped[:ADOPT_AFTER]):
        gate2.offer(x, 0.5 + k * PERIOD)
        runs.append((gate2.adopted, gate2.run))
    assert runs[-1] == (True, tuple(stepped[:ADOPT_AFTER])) and all(r == (False, ()) for r in runs[:-1])
    gate2.offer(stepped[ADOPT_AFTER], 0.5 + ADOPT_AFTER * PERIOD)
    assert (gate2.adopted, gate2.run) == (False, ())


def _f1_in_steady_formation() -> tuple[Formation, list[float], LoopbackBus, NodeCore]:
    """F1's node core of the base formation on a loopback bus, its hull on its slot at 0.5 m/s,
    started; its clock is the list's one value [s]."""
    f = formation(base())
    clock = [0.0]
    bus = LoopbackBus()
    steady = steady_at(f, 0.0)["F1"]
    hull = LocalHull(f.vessel("F1").settings.params, HullState(*steady.cg, steady.heading, 0.5, 0, 0))
    core = NodeCore(f, "F1", hull, bus, clock=lambda: clock[0], wall_clock=lambda: clock[0])
    core.start()
    return f, clock, bus, core


def test_the_node_follows_the_leader_again_within_three_periods_of_a_forged_first_state():
    f, clock, bus, core = _f1_in_steady_formation()
    forged = codec.VesselState("L1", 2**62, 1e9, *body_state(f.leaders[0].trajectory, 0.0), epoch=7)
    bus.deliver_state("L1", codec.encode(forged))
    followed_at = None
    for k in range(1, 10):
        clock[0] = k * PERIOD
        for leader in f.leaders:
            bus.deliver_state(leader.id, codec.encode(codec.VesselState(
                leader.id, k, clock[0], *body_state(leader.trajectory, clock[0]), epoch=1)))
        core.tick()
        slot = core.slots["L1"]
        if followed_at is None and slot.state is not None and slot.state.epoch == 1:
            followed_at = k
    assert followed_at is not None and followed_at <= 3
    assert core.slots["L1"].state.seq == 9 and not core.slots["L1"].stale
    core.shutdown()


def test_a_leaders_clock_step_loses_no_state_of_its_stream_and_a_restart_keeps_none_of_the_old():
    """Lockstep awaits each leader's state by its tick: a leader whose clock steps (same epoch) must
    leave every tick's state with its follower, the states refused before the step was adopted too;
    a restarted leader (new epoch) must leave none of its old session's."""
    f, clock, bus, core = _f1_in_steady_formation()

    def deliver(k: int, epoch: int = 1, step_s: float = 0.0) -> None:
        for leader in f.leaders:
            bus.deliver_state(leader.id, codec.encode(codec.VesselState(
                leader.id, k, clock[0] + step_s, *body_state(leader.trajectory, clock[0]), epoch=epoch)))

    for k in range(1, 31):
        clock[0] = k * PERIOD
        deliver(k, step_s=-41.5 if k <= 10 else 0.0)  # every leader's clock, 41.5 s slow, is set right after tick 10
    nav = codec.Nav("F1", 30, 30 * PERIOD, *STILL)
    for slot in core.active:
        assert list(slot.by_seq) == list(range(1, 31)), slot.id
        assert slot.gate.refused == ADOPT_AFTER - 1
    assert all(core.ready_for(nav, k) for k in range(1, 31))  # each tick could go
    # L1 restarts: a new epoch, its sequence from 1; its old states are gone, its new ones all kept.
    for k in range(1, 6):
        clock[0] = (40 + k) * PERIOD
        deliver(k, epoch=2)
    assert [list(slot.by_seq) for slot in core.active] == [[1, 2, 3, 4, 5]] * len(core.active)
    core.shutdown()


def test_states_on_a_leaders_key_that_are_not_of_its_stream_raise_an_alert_and_a_restart_does_not():
    f, clock, bus, core = _f1_in_steady_formation()
    epochs = {leader.id: 1 for leader in f.leaders}

    def foreign_alerts() -> list[str]:
        return [a.text for a in (codec.decode(x, "A") for x in bus.alerts) if a.code == "leader.foreign"]

    for k in range(1, 24 * 20):  # 24 s at 20 Hz
        clock[0] = k * PERIOD
        if k == 40:
            epochs["L1"] = 2  # L1 restarts at 2 s: a new epoch, its sequence from here on
        for leader in f.leaders:
            real = codec.VesselState(leader.id, k, clock[0], *body_state(leader.trajectory, clock[0]),
                                     epoch=epochs[leader.id])
            bus.deliver_state(leader.id, codec.encode(real))
            if leader.id == "L1" and 100 <= k < 400:  # 5-20 s: its epoch copied, one ahead, 3 m aside
                forged = replace(real, seq=k + 1, state=replace(real.state, y=real.state.y + 3.0))
                bus.deliver_state("L1", codec.encode(forged))
        core.tick()
        if k == 99:
            assert foreign_alerts() == []  # the restart alone: no alert
    told = foreign_alerts()
    assert len(told) == 2 and all("leader L1" in x for x in told), told  # at 5 s and 15 s, then quiet
    assert core.slots["L2"].gate.foreign == 0
    core.shutdown()


def test_an_announced_version_is_checked_as_a_formation_file_is():
    from formation_config.fileformat import parse_formation
    from tests.test_safety_zenoh import ONE, SINGULAR

    f = parse_formation(ONE, "one.toml")
    bus = LoopbackBus()
    core = NodeCore(f, "F1", LocalHull(f.vessel("F1").settings.params, HullState(0, 0, 0, 0, 0, 0)), bus,
                    clock=lambda: 0.0, wall_clock=lambda: 0.0)
    core.start()
    good = ONE.replace("l_m = 3.0", "l_m = 4.0")
    for _ in range(3):  # from anyone, without a site, and again
        bus.announce(codec.encode(codec.FormationMessage("chain", SINGULAR, 1, 5.0)))
    bus.announce(codec.encode(codec.FormationMessage("chain", good, 1, 5.0)))  # the real version 1
    assert core.announcements.wait_idle(30.0)  # checked on the checker's thread, not in a tick
    assert not core.relation.live.pending
    core.tick()  # the verdicts adopted: the bad one refused once (its copies known), the real one scheduled
    said = [(a.level, a.text) for a in (codec.decode(x, "A") for x in bus.alerts) if a.code == "formation.version"]
    assert len(said) == 2 and said[0][0] == "warning", said
    assert "version 1 refused" in said[0][1] and "singular band" in said[0][1], said
    assert said[1:] == [("info", "version 1 announced: switching at 5.00 s")], said
    assert [x[1].vessel("F1").follow.l_m for x in core.relation.live.pending] == [4.0]  # only the good one
    core.shutdown()


def test_a_version_too_large_for_its_announcement_is_refused_before_anything_changes():
    import time

    from formation_config.fileformat import parse_formation
    from swarm.core.versions import MAX_FORMATION_BYTES, MAX_REQUEST, Versions, apply_request
    from swarm.roles.versions import ask_apply
    from swarm.runtime.session import MAX_MESSAGE_BYTES
    from tests.test_safety_zenoh import ONE

    assert MAX_REQUEST == MAX_MESSAGE_BYTES  # a request the supervisor would not read, zenoh drops as it arrives
    versions = Versions(parse_formation(ONE, "one.toml"), ONE, time.time)
    answer, _ = versions.apply(b" " * (MAX_REQUEST + 1), {})
    assert not answer["accepted"] and f"over {MAX_REQUEST}" in answer["findings"][0]
    farther = ONE.replace("l_m = 3.0", "l_m = 4.0")
    padded = farther + "#" * (MAX_FORMATION_BYTES - len(farther)) + "\n"  # one byte over
    answer, announcement = versions.apply(apply_request(padded), {})
    assert not answer["accepted"] and announcement is None and "bytes" in answer["findings"][0]
    assert not versions.live.pending and versions.live.version == 0
    assert ask_apply(None, "chain", padded, 1.0) == answer  # type: ignore[arg-type]  # not sent at all
    answer, announcement = versions.apply(apply_request(padded[:-2] + "\n"), {})  # at the bound: announced
    assert answer["accepted"] and announcement is not None
    assert codec.decode(codec.encode(announcement), "F") == announcement  # every vessel can read it


def test_a_version_whose_checks_overran_the_budget_is_refused_whatever_they_found():
    """The client waits for the verdict `APPLY_BUDGET_S`, no longer: a check that took longer is a
    refusal, so that no version is accepted after the operator was told nothing came."""
    from formation_config.fileformat import parse_formation
    from swarm.core.versions import APPLY_BUDGET_S, Versions, apply_request
    from tests.test_safety_zenoh import ONE

    farther = ONE.replace("l_m = 3.0", "l_m = 4.0")
    ticks = iter([0.0, APPLY_BUDGET_S + 0.5])  # the clock read when the check starts and when it ends
    versions = Versions(parse_formation(ONE, "one.toml"), ONE, lambda: 100.0)
    answer, announcement = versions.apply(apply_request(farther), {}, clock=lambda: next(ticks))
    assert not answer["accepted"] and announcement is None
    assert f"over the supervisor's budget of {APPLY_BUDGET_S:g} s" in answer["findings"][0]
    assert not versions.live.pending and versions.live.version == 0
    answer, announcement = versions.apply(apply_request(farther), {})  # the same within the budget: taken
    assert answer["accepted"] and announcement is not None


# --- commands -----------------------------------------------------------------------------------


def test_the_queue_keeps_the_newest_of_each_kind_and_abort_goes_first():
    q = CommandQueue()
    for _ in range(300):
        q.push(Command.START)
    q.push(Command.STOP)
    q.push(Command.START)
    assert q.pending() == (Command.STOP, Command.START)
    q.push(Command.ABORT)
    q.push(Command.START)
    assert q.pending() == (Command.ABORT, Command.START)
    assert [q.pop(), q.pop(), q.pop()] == [Command.ABORT, Command.START, None]


def command(name: str, target: str = "F1", sender: str = OPERATOR) -> bytes:
    return codec.encode(codec.CommandMessage(name, target, 0.0, sender))


def test_300_queued_commands_then_abort_abort_within_one_tick():
    f = formation(base())
    bus = LoopbackBus()
    core = NodeCore(f, "F1", LocalHull(f.vessel("F1").settings.params, HullState(0, 0, 0, 0, 0, 0)), bus,
                    clock=lambda: 0.0)
    core.start()
    for _ in range(300):
        assert codec.decode(bus.command(command("start")), "K").accepted
    assert codec.decode(bus.command(command("abort")), "K").accepted
    report = core.tick()
    assert report.mode is Mode.FAILSAFE, report.reason  # abort took effect on the first tick
    assert len(core.commands) == 0
    core.shutdown()


def test_a_wildcard_command_only_from_the_operator():
    assert refusal("*", OPERATOR, "F1") is None
    assert refusal("F1", "anyone", "F1") is None
    assert "operator" in (refusal("*", "intruder", "F1") or "")
    assert "'F2'" in (refusal("F2", OPERATOR, "F1") or "")
    f = formation(base())
    bus = LoopbackBus()
    core = NodeCore(f, "F1", LocalHull(f.vessel("F1").settings.params, HullState(0, 0, 0, 0, 0, 0)), bus,
                    clock=lambda: 0.0)
    core.start()
    ack = codec.decode(bus.command(command("abort", "*", "intruder")), "K")
    assert isinstance(ack, codec.Ack) and not ack.accepted and "operator" in ack.text
    assert len(core.commands) == 0
    assert codec.decode(bus.command(command("abort", "*")), "K").accepted
    core.shutdown()


# --- a virtual leader held where it is ----------------------------------------------------------


class FakeQuery:
    def __init__(self, payload: bytes) -> None:
        self.payload = FakeSample("", payload)
        self.replies: list[bytes] = []

    def reply(self, key: str, payload: bytes) -> None:
        self.replies.append(payload)


def test_stop_and_abort_hold_a_virtual_leader_where_it_is():
    f = formation(base())
    wall = [1000.0]
    leader = LeaderNode(None, f, "L1", held=True, wall=lambda: wall[0])  # type: ignore[arg-type]
    leader._pub = FakePublisher()
    sent = leader._pub.sent

    def last() -> codec.VesselState:
        leader.tick()
        msg = codec.decode(sent[-1], "S", "L1")
        assert isinstance(msg, codec.VesselState)
        return msg

    start = last()
    assert (start.state.u, start.mode) == (0.0, "idle")  # held before its start: still
    # A start whose sender's clock is 3 s behind: the leader's own clock sets its t = 0.
    query = FakeQuery(codec.encode(codec.CommandMessage("start", "L1", wall[0] - 3.0, OPERATOR)))
    leader._on_command(query)
    assert codec.decode(query.replies[0], "K").accepted
    wall[0] += 10.0
    moving = last()
    expected, _ = body_state(f.leaders[0].trajectory, 10.0)  # 10 s along its path, not 13
    assert moving.state.x == pytest.approx(expected.x) and moving.state.u == pytest.approx(0.5)
    along_s = 10.0  # where the leader is on its path [s of its trajectory]
    for name in ("stop", "abort"):
        leader._on_command(FakeQuery(command(name, "L1")))
        for _ in range(3):
            wall[0] += 5.0
            held = last()
            assert held.state.x == pytest.approx(expected.x) and held.state.y == pytest.approx(expected.y)
            assert (held.state.u, held.state.r, held.accel.u_dot, held.mode) == (0.0, 0.0, 0.0, "idle")
            assert held.ref is not None and all(x == 0.0 for i, x in enumerate(held.ref) if i % 5)
        leader._on_command(FakeQuery(command("start", "L1")))
        wall[0] += 2.0
        along_s += 2.0
        resumed, _ = body_state(f.leaders[0].trajectory, along_s)  # on from where it held
        assert last().state.x == pytest.approx(resumed.x)
        expected = resumed
    query = FakeQuery(command("stop", "*", "intruder"))
    leader._on_command(query)
    assert not codec.decode(query.replies[0], "K").accepted and leader.mode() is Mode.FORMATION
    assert len({codec.decode(p, "S").epoch for p in sent}) == 1  # one epoch for the whole process


# --- reserved ids and the supervisor --------------------------------------------------------------


@pytest.mark.parametrize("reserved", sorted(keys.RESERVED_IDS))
def test_reserved_ids_are_refused_by_formation_check(reserved, tmp_path, capsys):
    doc = base()
    doc["leaders"][0]["id"] = reserved
    doc["vessels"][0]["follow"]["leaders"][0] = reserved
    found = [x for x in check_formation(formation(doc)) if x.code == "structure.reserved-id"]
    assert [(x.severity, x.subject) for x in found] == [("error", reserved)]
    assert f"'{reserved}'" in found[0].message
    assert not [x for x in check_formation(formation(base())) if x.code == "structure.reserved-id"]
    path = tmp_path / "fleet.toml"
    start = "{ x_m = 0.0, y_m = 0.0 }"
    follow = f'{{ scheme = "l-psi", leader = "{reserved}", l_m = 3.0, psi_deg = 180.0 }}'
    path.write_text(f'fleet = "t"\nrate_hz = 20.0\n[[leaders]]\nid = "{reserved}"\ntrajectory = "line"\n'
                    f'speed_mps = 0.5\nstart = {start}\n[[vessels]]\nid = "F1"\nfollow = {follow}\n')
    assert main(["formation", "check", str(path)]) == 1
    assert f"structure.reserved-id [{reserved}]" in capsys.readouterr().out


def test_the_fleets_own_processes_use_reserved_ids():
    from swarm.observe.recorder import RECORDER_ID
    from swarm.roles.supervisor import SUPERVISOR_ID

    assert {SUPERVISOR_ID, RECORDER_ID, OPERATOR} <= set(keys.RESERVED_IDS)


def test_the_supervisor_stores_no_forged_state_and_keeps_a_bounded_history():
    chain = formation_from_mapping(CHAIN, "chain.toml")
    now = [100.0]
    sup, bus = supervised(chain, clock=lambda: now[0])

    def put(vid: str, seq: int, x: float, epoch: int = 1) -> None:
        msg = codec.VesselState(vid, seq, now[0], HullState(x, 0, 0, 0.5, 0, 0), STILL[1], "formation", epoch=epoch)
        bus.deliver_state(vid, codec.encode(msg))

    for k in range(1, 6):
        now[0] += PERIOD
        put("F1", k, 0.0)
        put("F2", k, 10.0)
    put("F2", 2**62, 0.5)  # forged far ahead, 0.5 m from F1
    put("F2", 6, 0.5, epoch=9)  # forged of another epoch
    sup.tick()
    assert sup.nodes["F2"].state is not None and sup.nodes["F2"].state.state.x == 10.0
    assert sup.rejected == 2 and not [a for a in sup.published_alerts if a.code == "separation"]
    for k in range(5000):  # alerts without end: the history stays bounded
        sup._alert("info", "test", sup.nodes["F1"], f"alert {k}")
    assert len(sup.published_alerts) <= 1000 and sup.published_alerts[-1].text == "alert 4999"
    assert not math.isnan(sup.nodes["F2"].state.t)
