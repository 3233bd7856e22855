"""The virtual leaders' plan time: found from a leader's position, and the supervisor's `plan.time`
alert for a leader that does not fly the fleet's (one restarted without `--epoch`)."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

import numpy as np
import pytest

from formation_config.fileformat import formation_from_mapping, load_formation
from swarm.core.plan_time import plan_time_of, plan_time_problems
from swarm.core.supervision import PLAN_CHECK_EVERY
from swarm.roles.leader import JOIN_WAIT_S, LeaderNode
from swarm.roles.supervisor import Supervisor
from swarm.wire import codec, keys
from tests.test_swarm_nodes import Running
from tests.test_swarm_ops import supervised
from tests.zenoh_helpers import ROOT, Hub, hub, wait_until
from vessel.model.dynamics import BodyAcceleration, HullState

STRAIGHT = ROOT / "formation_config" / "examples" / "paper-straight.toml"
CIRCLE = {"trajectory": "circle", "speed_mps": 0.5, "yaw_rate_deg_s": 3.0, "lead_in_s": 20.0}
TWO_ON_A_CIRCLE = formation_from_mapping({"fleet": "c2", "rate_hz": 20.0, "leaders": [
    {"id": "L1", "start": {"x_m": 0.0, "y_m": -1.5}, **CIRCLE},
    {"id": "L2", "start": {"x_m": 0.0, "y_m": 1.5}, **CIRCLE}],
    "vessels": [{"id": "F1", "follow": {"scheme": "l-l", "leaders": ["L1", "L2"], "l_m": [3.0, 3.0],
                                        "side": "right"}}]}, "c2.toml")


def _where(formation, leader_id: str, tau: float) -> tuple[float, float]:
    p = next(x for x in formation.leaders if x.id == leader_id).trajectory.sample(np.array([tau]))
    return float(p.x[0]), float(p.y[0])


@pytest.mark.parametrize("tau", [0.0, 3.3, 47.25, 400.0])
def test_a_leaders_plan_time_is_found_from_where_it_is(tau):
    straight = load_formation(STRAIGHT).leaders[0].trajectory
    assert plan_time_of(straight, *_where(load_formation(STRAIGHT), "L1", tau)) == pytest.approx(tau, abs=0.01)
    lead_in = TWO_ON_A_CIRCLE.leaders[0].trajectory  # 20 s straight, then once round in 120 s at 3 deg/s
    found = plan_time_of(lead_in, *_where(TWO_ON_A_CIRCLE, "L1", tau))
    assert found == pytest.approx(tau if tau < 140.0 else 20.0 + (tau - 20.0) % 120.0, abs=0.01)


def _states(formation, taus: dict[str, float], t_wall: float) -> dict[str, tuple[float, float, float]]:
    return {i: (t_wall + 0.05 * k, *_where(formation, i, tau + 0.05 * k)) for k, (i, tau) in enumerate(taus.items())}


def test_leaders_on_one_plan_time_are_fine_and_a_restarted_one_is_named():
    straight = load_formation(STRAIGHT)
    assert plan_time_problems(straight, _states(straight, {"L1": 400.0, "L2": 400.0}, 1400.0)) == {}
    assert plan_time_problems(TWO_ON_A_CIRCLE, _states(TWO_ON_A_CIRCLE, {"L1": 250.0, "L2": 250.0}, 9.0)) == {}
    problems = plan_time_problems(straight, _states(straight, {"L1": 400.0, "L2": 0.5}, 1400.0))
    assert list(problems) == ["L2"]
    assert problems["L2"].startswith("L2 is 199.7 m from where the fleet's plan time puts it")
    assert "t = 0.6 s of its plan, L1 t = 400.0 s" in problems["L2"] and "--epoch" in problems["L2"]
    assert plan_time_problems(straight, _states(straight, {"L1": 3.0}, 10.0)) == {}  # one leader: nothing to compare


def test_the_supervisor_raises_plan_time_within_half_a_second_and_says_when_it_is_back():
    straight = load_formation(STRAIGHT)
    now = [1000.0]
    sup, bus = supervised(straight, clock=lambda: now[0], wall_clock=lambda: now[0])
    for view in sup.nodes.values():
        view.alive = True
    taus = {"L1": 300.0, "L2": 300.0}
    codes: list[tuple[int, str, str]] = []
    for k in range(1, 41):
        now[0] += 0.05
        if k == 12:
            taus["L2"] = 0.0  # restarted without --epoch: its plan again from t = 0
        if k == 30:
            taus["L2"] = 300.0 + (now[0] - 1000.0) - 0.05 * 12  # back on the fleet's time
        for i in taus:
            taus[i] += 0.05
            x, y = _where(straight, i, taus[i])
            msg = codec.VesselState(i, k, now[0], HullState(x, y, 0.0, 0.5, 0.0, 0.0), BodyAcceleration(0, 0, 0),
                                    "formation", codec.FLAG_VIRTUAL, None, 1)
            bus.deliver_state(i, codec.encode(msg))
        sup.tick()
        codes += [(k, a.level, a.text) for a in sup.published_alerts if a.code == "plan.time"
                  and (k, a.level, a.text) not in codes and not any(c[2] == a.text for c in codes)]
    raised = [c for c in codes if c[1] == "warning"]
    assert len(raised) == 1 and raised[0][2].startswith("L2 is ")
    assert 12 <= raised[0][0] <= 12 + PLAN_CHECK_EVERY  # within half a second of the restart (20 Hz ticks)
    assert [c[1] for c in codes] == ["warning", "info"] and "again" in codes[1][2]


@contextlib.contextmanager
def _supervised() -> Iterator[tuple[Hub, Running, Supervisor, list[codec.Alert]]]:
    """paper-straight's supervisor on a hub, and the alerts it puts, gathered."""
    straight = load_formation(STRAIGHT)
    alerts: list[codec.Alert] = []
    with hub() as h:
        run = Running()
        sub = h.open().declare_subscriber(keys.alert(straight.fleet, "supervisor"), lambda s: alerts.append(
            codec.decode(s.payload.to_bytes(), "A")))
        try:
            sup = Supervisor(h.open(), straight, STRAIGHT.read_text())
            run.add(sup)
            yield h, run, sup, alerts
            assert not run.errors
        finally:
            sub.undeclare()
            run.close()


@pytest.mark.slow
def test_a_leader_started_without_epoch_beside_the_fleets_is_alerted_over_zenoh():
    straight = load_formation(STRAIGHT)
    with _supervised() as (h, run, _sup, alerts):
        run.add(LeaderNode(h.open(), straight, "L1", epoch_wall=time.time() - 300.0))  # the fleet's plan
        run.add(LeaderNode(h.open(), straight, "L2"))  # started now: no --epoch, and not listening
        assert wait_until(lambda: any(a.code == "plan.time" for a in alerts), 30.0), [a.code for a in alerts]
        alert = next(a for a in alerts if a.code == "plan.time")
        assert alert.level == "warning" and alert.text.startswith("L2 is ") and "L1 t = 30" in alert.text


@pytest.mark.slow
def test_a_leader_started_without_epoch_joins_the_fleets_plan_time():
    """`swarm leader run` with no --epoch listens for the fleet's other leaders first: L2 started
    beside L1, which has flown 300 s of its plan, flies on at L1's plan time, and the supervisor
    has nothing to say; alone (no other leader heard), a leader starts now."""
    straight = load_formation(STRAIGHT)
    with _supervised() as (h, run, sup, alerts):
        l1 = LeaderNode(h.open(), straight, "L1", epoch_wall=time.time() - 300.0)
        run.add(l1)
        l2 = LeaderNode(h.open(), straight, "L2", join_wait_s=10.0)
        run.add(l2)  # start() listens: it returns once L1 is heard
        assert l2.joined is not None and l2.joined[0] == "L1"
        assert abs(l2.plan_time() - l1.plan_time()) < 0.1, (l1.plan_time(), l2.plan_time())
        assert wait_until(lambda: all(sup.nodes[x].state is not None for x in ("L1", "L2")), 20.0)
        for _ in range(2):  # two of its half-second checks, each on both leaders' states
            ticks = sup._ticks
            assert wait_until(lambda t=ticks: sup._ticks >= t + 2 * PLAN_CHECK_EVERY, 20.0)
        assert not [a for a in alerts if a.code == "plan.time"]
        zigzag = load_formation(ROOT / "formation_config" / "examples" / "paper-zigzag.toml")
        assert LeaderNode.started(h.open(), zigzag, "L1", None, False).join_wait_s == JOIN_WAIT_S  # `leader run`
        assert LeaderNode.started(h.open(), zigzag, "L1", 5.0, False).join_wait_s == 0.0  # an epoch given
        assert LeaderNode.started(h.open(), zigzag, "L1", None, True).join_wait_s == 0.0  # held: its own start
        alone = LeaderNode(h.open(), zigzag, "L1", join_wait_s=0.2)
        alone.start()
        assert alone.joined is None and alone.plan_time() < 5.0


def test_the_supervisor_tells_of_undecodable_payloads_once_a_while_per_key():
    """Garbage on F1's state and telemetry keys (2000 each at once, then one a tick for 12 s): one
    `input.rejected` per key at once, naming it and the count, and one more after 10 s; the count in
    the status is every one of them."""
    straight = load_formation(STRAIGHT)
    now = [1000.0]
    sup, bus = supervised(straight, clock=lambda: now[0], wall_clock=lambda: now[0])
    state, telemetry = keys.state(straight.fleet, "F1"), keys.telemetry(straight.fleet, "F1")
    for _ in range(2000):
        bus.deliver_state("F1", b"\xc1")
        bus.deliver_telemetry("F1", b"\x01")
    ticks = round(12.0 / 0.05)
    for _ in range(ticks):
        now[0] += 0.05
        sup.tick()
        bus.deliver_state("F1", b"\x93\x01")
    told = [a for a in sup.published_alerts if a.code == "input.rejected"]
    on_state, on_telemetry = ([a.text for a in told if key in a.text] for key in (state, telemetry))
    assert len(on_state) == 2 and on_state[0].startswith(f"2000 payload(s) on {state} were dropped")
    assert 199 <= int(on_state[1].split()[0]) <= 201 and "in the last 10 s" in on_state[1], on_state  # one a tick
    assert len(on_telemetry) == 1 and on_telemetry[0].startswith(f"2000 payload(s) on {telemetry}")
    assert sup.status()["rejected_by_supervisor"] == 4000 + ticks
