"""Leader states aged from their sender time, over links that delay, jitter and lose them.

The node core flies the straight-line formation on the loopback bus with the test's own clock; each
leader state is handed over when the link would deliver it (its sender time plus the link's delay).
The true error is the follower's control point against where its relation puts it from the
leaders' true states at the same instant (their trajectories), independent of what the node saw.
"""

from __future__ import annotations

import heapq
import itertools
import math
import random
from typing import Any

import pytest

from formation_config.instant import body_state
from swarm.core.boat import LocalHull
from swarm.core.bus import LoopbackBus
from swarm.core.leaders import ClockCheck, Freshness, LeaderSlot, seen_leader, stale_periods_for_loss, watch_slots
from swarm.core.node import NodeCore
from swarm.wire import codec
from tests.formations import base, formation
from vessel.model.dynamics import HullState
from vessel.model.geometry import control_point
from vessel.model.relation import desired_point

F = formation(base())


def fly(delay_s: float, jitter_s: float = 0.0, loss: float = 0.0, seconds: float = 40.0,
        freshness: Freshness | None = None, seed: int = 3,
        cut: tuple[str, float, float] | None = None) -> dict[str, Any]:
    """Fly until formation, then `seconds` more; the mean true and reported errors in formation and
    the number of mode changes after the first entry into formation."""
    rng = random.Random(seed)
    clock = [0.0]
    hull = LocalHull(F.vessel("F1").settings.params, HullState(2.0, 0.0, 0.0, 0.5, 0.0, 0.0))
    bus = LoopbackBus()
    core = NodeCore(F, "F1", hull, bus, clock=lambda: clock[0], wall_clock=lambda: clock[0],
                    auto_start=True, freshness=freshness)
    core.start()
    period = core.period
    queue: list[tuple[float, int, str, bytes]] = []
    last_due = {x.id: 0.0 for x in F.leaders}
    spec = F.vessel("F1").follow_spec()
    feedback = F.vessel("F1").settings.leader_feedback
    true_errors, reported, modes = [], [], []
    timeline: list[tuple[float, str]] = []
    entered = None
    k = 0
    while k < 4000:
        t = k * period
        clock[0] = t
        for leader in F.leaders:  # sent now, delivered after the link's delay, in order (FIFO)
            partitioned = (cut is not None and entered is not None and leader.id == cut[0]
                           and entered + cut[1] <= t < entered + cut[1] + cut[2])
            if rng.random() >= loss and not partitioned:
                due = max(last_due[leader.id], t + delay_s + rng.uniform(-jitter_s, jitter_s))
                last_due[leader.id] = due
                payload = codec.encode(codec.VesselState(leader.id, k + 1, t, *body_state(leader.trajectory, t)))
                heapq.heappush(queue, (due, k, leader.id, payload))
        while queue and queue[0][0] <= t + 1e-9:
            _, _, lid, payload = heapq.heappop(queue)
            bus.deliver_state(lid, payload)
        state = hull.read()
        assert state is not None
        report = core.tick()
        views = tuple(seen_leader(*body_state(x.trajectory, t), None, 0.0, 0.0, feedback)[0] for x in F.leaders)
        target = desired_point(spec, views)
        px, py = control_point(state.state, F.vessel("F1").settings.d_m)
        if report.mode.value == "formation" and entered is None:
            entered = t
        if entered is not None:
            modes.append(report.mode.value)
            if len(modes) < 2 or modes[-2] != modes[-1]:
                timeline.append((t - entered, report.mode.value))
            if t > entered + 10.0 and report.mode.value == "formation" and target is not None:
                tel = codec.decode(bus.telemetry[-1], "T")
                assert isinstance(tel, codec.Telemetry)
                true_errors.append(math.hypot(px - target[0][0], py - target[0][1]))
                reported.append(tel.error_m)
            if t > entered + seconds:
                break
        hull.advance(period)
        k += 1
    core.shutdown()
    assert entered is not None, "never reached formation"
    changes = sum(a != b for a, b in itertools.pairwise(modes))
    return {"true": sum(true_errors) / len(true_errors), "reported": sum(reported) / len(reported),
            "changes": changes, "minutes": seconds / 60.0, "timeline": timeline,
            "alerts": [(a.code, a.text) for a in (codec.decode(p, "A") for p in bus.alerts)
                       if isinstance(a, codec.Alert)]}


def test_300_ms_of_delay_reported_and_true_errors_agree_only_when_aged_from_sender_time():
    rule = Freshness.of(1.0 / F.rate_hz, 3.0, 0.3)
    aged = fly(0.3, freshness=rule)
    assert abs(aged["true"] - aged["reported"]) <= 0.05, aged  # the acceptance bound
    assert aged["true"] < 0.1, aged
    arrival = fly(0.3, freshness=Freshness(rule.stale_after_s, rule.fresh_hold_s, "arrival"))
    # Without compensation the follower sits 0.3 s x 0.5 m/s = 0.15 m behind while reporting ~0.
    assert arrival["true"] - arrival["reported"] > 0.1, arrival


def test_jitter_and_loss_change_the_mode_rarely_with_hysteresis_and_often_without():
    periods = stale_periods_for_loss(0.2)
    assert periods == 6.0  # 0.2**6 = 6.4e-5 < 1e-4 < 0.2**5
    rule = Freshness.of(0.05, periods, 0.15)
    lossy = fly(0.1, 0.05, 0.2, seconds=60.0, freshness=rule)
    assert lossy["changes"] / lossy["minutes"] <= 2.0, lossy
    assert lossy["true"] <= 0.15, lossy
    naive = fly(0.1, 0.05, 0.2, seconds=60.0, freshness=Freshness(0.15, 0.0, "arrival"))
    assert naive["changes"] > 10, naive  # three periods on arrival time flap under the same link


def test_a_late_state_that_is_the_newest_is_predicted_over_its_true_age():
    slot = LeaderSlot("L1")
    leader = F.leaders[0]
    slot.state = codec.VesselState("L1", 1, 10.0, *body_state(leader.trajectory, 10.0))
    slot.received, slot.received_wall = 100.0, 10.4  # arrived 0.4 s after it was measured
    age = slot.age(100.0, 10.4)
    assert age == pytest.approx(0.4)
    seen = slot.kinematics(age)
    assert seen is not None
    truth = seen_leader(*body_state(leader.trajectory, 10.4), None, 0.0, 0.0)[2]
    assert math.hypot(seen[2].x - truth.x, seen[2].y - truth.y) < 1e-6  # a straight line at constant speed
    assert slot.age(100.0, 10.4, "arrival") == 0.0


def test_the_clock_check_alerts_when_the_apparent_offset_is_over_its_bound():
    check = ClockCheck(bound_s=0.5, window_s=10.0)
    for k in range(50):
        check.add(1000.0 + 0.1 * k, 1000.0 + 0.1 * k - 0.02 - 0.01 * (k % 3))
    assert check.problem() == "" and check.offset_s() == pytest.approx(0.02)
    for k in range(200):  # the sender's clock now runs 0.8 s behind ours: the minimum moves once the window has
        check.add(1005.0 + 0.1 * k, 1005.0 + 0.1 * k - 0.82)
    assert "behind" in check.problem() and check.offset_s() == pytest.approx(0.82)


def test_a_5_s_partition_of_one_leader_degrades_with_an_alert_and_is_back_within_3_s_of_the_heal():
    rule = Freshness.of(0.05, stale_periods_for_loss(0.2), 0.15)
    run = fly(0.1, 0.05, 0.2, seconds=25.0, freshness=rule, cut=("L1", 10.0, 5.0))
    timeline = run["timeline"]
    during = [m for t, m in timeline if 10.0 <= t < 15.0]
    assert during == ["degraded"], timeline  # l-psi on L2 while L1 is cut off, nothing else
    back = [t for t, m in timeline if m == "formation" and t >= 15.0]
    assert back and back[0] - 15.0 <= 3.0, timeline
    assert any(code == "leader.stale" and "L1" in text for code, text in run["alerts"]), run["alerts"]


def test_the_clock_check_keeps_the_window_minimum_at_any_rate():
    """The sliding minimum (kept in O(1) a sample) equals the minimum over the window's samples."""
    from collections import deque

    rng = random.Random(7)
    check, window, t = ClockCheck(window_s=2.0), deque(), 0.0
    for _ in range(5000):
        t += rng.uniform(0.0, 0.05)
        sent = t - rng.uniform(-0.3, 0.8)
        check.add(t, sent)
        window.append((t, t - sent))
        while window[0][0] < t - 2.0:
            window.popleft()
        assert check.offset_s() == min(o for _, o in window)
    assert len(check.samples) < len(window)


def test_a_node_whose_leader_clock_is_behind_says_so_once_and_names_that_leader():
    """L1's clock runs 0.8 s behind the follower's (L2's agrees): the node's clock check raises one
    `clock.offset` alert for L1, none for L2, while it goes on ageing L1's states from their time."""
    clock = [0.0]
    hull = LocalHull(F.vessel("F1").settings.params, HullState(2.0, 0.0, 0.0, 0.5, 0.0, 0.0))
    bus = LoopbackBus()
    core = NodeCore(F, "F1", hull, bus, clock=lambda: clock[0], wall_clock=lambda: clock[0], auto_start=True,
                    freshness=Freshness.of(0.05, 3.0, 1.0))
    core.start()
    for k in range(60):
        t = k * core.period
        clock[0] = t
        for leader in F.leaders:
            sent = t - (0.8 if leader.id == "L1" else 0.0)
            bus.deliver_state(leader.id, codec.encode(codec.VesselState(leader.id, k + 1, sent,
                                                                        *body_state(leader.trajectory, sent))))
        core.tick()
        hull.advance(core.period)
    core.shutdown()
    alerts = [a for a in (codec.decode(p, "A") for p in bus.alerts) if isinstance(a, codec.Alert)]
    offsets = [a.text for a in alerts if a.code == "clock.offset"]
    assert len(offsets) == 1 and "leader L1" in offsets[0] and "0.800 s behind" in offsets[0], offsets


def test_a_leader_back_from_stale_is_fresh_again_only_after_the_hold():
    """The age straddles the bound (0.2 s) on alternate ticks for 2 s, then stays under it: with a
    hold of 0.5 s the leader goes stale once and comes back once, 0.5 s after the ages settle;
    without a hold it flips on every tick."""
    def changes(hold_s: float) -> list[tuple[float, str]]:
        slot = LeaderSlot("L1")
        slot.state = codec.VesselState("L1", 1, 0.0, *body_state(F.leaders[0].trajectory, 0.0))
        rule = Freshness(0.2, hold_s)
        seen: list[tuple[float, str]] = []
        for k in range(60):
            now = 0.05 * k
            age = 0.25 if k < 40 and k % 2 else 0.1  # a late state on every other tick, then none
            slot.state = codec.VesselState("L1", k + 1, now - age, *body_state(F.leaders[0].trajectory, now - age))
            watch_slots([slot], now, now, rule, lambda level, code, text, t=now: seen.append((t, code)))
        return seen

    held = changes(0.5)  # a first state is fresh at once: "back" at t = 0
    assert [code for _, code in held] == ["leader.back", "leader.stale", "leader.back"], held
    assert held[2][0] == pytest.approx(40 * 0.05 + 0.5), held  # the hold, from the first tick on time for good
    assert len(changes(0.0)) >= 30


def test_a_state_stamped_a_day_ahead_goes_stale_by_its_arrival_once_its_sender_is_silent():
    """A state whose sender time is further ahead of ours than the clock check's bound (a forged
    one, or a clock a day wrong) would by its own stamp stay fresh for a day after its sender fell
    silent; it is aged from its arrival instead. One a little ahead (within the bound) is aged from
    its sender time, taken as now."""
    from vessel.model.dynamics import BodyAcceleration, HullState

    rule = Freshness.of(0.05)  # stale after 3 periods: 0.15 s
    alerts: list[tuple[str, str, str]] = []
    ahead = LeaderSlot("L1")
    ahead.state = codec.VesselState("L1", 1, 1000.0 + 86400.0, HullState(0, 0, 0, 0.5, 0, 0),
                                    BodyAcceleration(0.0, 0.0, 0.0), "formation")
    ahead.received, ahead.received_wall = 10.0, 1000.0
    assert ahead.age(10.1, 1000.1) == pytest.approx(0.1)
    watch_slots([ahead], 10.1, 1000.1, rule, lambda *a: alerts.append(a))
    assert not ahead.stale
    watch_slots([ahead], 10.2, 1000.2, rule, lambda *a: alerts.append(a))
    assert ahead.stale and alerts and alerts[-1][1] == "leader.stale", alerts
    near = LeaderSlot("L2")
    near.state = codec.VesselState("L2", 1, 1000.3, HullState(0, 0, 0, 0.5, 0, 0),
                                   BodyAcceleration(0.0, 0.0, 0.0), "formation")
    near.received, near.received_wall = 10.0, 1000.0
    assert near.age(10.1, 1000.1) == 0.0 and near.age(10.5, 1000.5) == pytest.approx(0.2)


def test_the_staleness_rule_has_one_home_the_formation_file_and_a_node_may_override_it():
    """`stale_periods` and `link_latency_s` of the file reach every node core and the supervisor
    (which counts its sampling periods); `swarm vessel run --stale-periods` overrides them for one
    node; a bad value is refused naming the key."""
    import argparse

    from swarm.commands.nodes import _freshness
    from swarm.core.supervision import SupervisorCore
    from swarm.core.supervisor_bus import LoopbackSupervisorBus
    from tests.formations import with_changes
    from vessel.errors import InputError

    f = formation(with_changes(base(), stale_periods=6.0, link_latency_s=0.05), "lossy.toml")
    assert (f.stale_periods, f.link_latency_s) == (6.0, 0.05)
    core = NodeCore(f, "F1", LocalHull(f.vessel("F1").settings.params, HullState(0, 0, 0, 0, 0, 0)), LoopbackBus())
    assert core.freshness.stale_after_s == pytest.approx(6 * 0.05 + 0.05)
    sup = SupervisorCore(f, "", LoopbackSupervisorBus(f.fleet))
    assert sup.stale_bound_s == pytest.approx(6 * f.telemetry_every * 0.05 + 0.05)
    args = argparse.Namespace(stale_periods=4.0, link_latency=None, age_from="sender")
    assert _freshness(args, f).stale_after_s == pytest.approx(4 * 0.05 + 0.05)
    plain = NodeCore(F, "F1", LocalHull(F.vessel("F1").settings.params, HullState(0, 0, 0, 0, 0, 0)), LoopbackBus())
    assert plain.freshness.stale_after_s == pytest.approx(3 * 0.05)  # the default: 3 periods, no latency
    with pytest.raises(InputError, match="stale_periods"):
        formation(with_changes(base(), stale_periods=0.0), "bad.toml")
    with pytest.raises(InputError, match="link_latency_s"):
        formation(with_changes(base(), link_latency_s=-1.0), "bad.toml")
