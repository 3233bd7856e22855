"""Boats that do not see each other (`swarm.core.traffic`): the rule against cases solved by hand, the
mode machine's answer to an advisory, a scattered start in-process with and without the rule, and the
supervisor's advisory reaching a vessel node over Zenoh."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from formation_config.fileformat import formation_from_mapping
from formation_config.shapes import generate
from formation_config.steady import start_pose
from sim_harness.engine import RunSettings, run
from swarm import codec, keys
from swarm.core.traffic import Advisory, TrafficBook, TrafficRule, closest_approach
from swarm.leader import LeaderNode
from swarm.supervisor import Supervisor
from tests.test_swarm_nodes import Running, node
from tests.zenoh_helpers import hub
from vessel.control.modes import Mode, ModeInputs, ModeState, next_state
from vessel.model.dynamics import HullState

WEDGE = formation_from_mapping({"fleet": "w", "rate_hz": 20.0, **generate("wedge", 7, 3.0)}, "w.toml")
# Two followers of one leader at the same depth: the later in the file gives way.
PAIR = formation_from_mapping({
    "fleet": "pair", "rate_hz": 20.0,
    "leaders": [{"id": "L1", "trajectory": "line", "speed_mps": 0.5, "start": {"x_m": 0.0, "y_m": 0.0}}],
    "vessels": [{"id": "F1", "follow": {"scheme": "l-psi", "leader": "L1", "l_m": 4.0, "psi_deg": 135.0}},
                {"id": "F2", "follow": {"scheme": "l-psi", "leader": "L1", "l_m": 4.0, "psi_deg": -135.0}}]},
    "pair.toml")


def _hull(x: float, y: float, heading_deg: float, u: float) -> HullState:
    return HullState(x, y, math.radians(heading_deg), u, 0.0, 0.0)


def test_the_closest_approach_of_two_crossing_hulls_matches_a_case_solved_by_hand():
    """A at the origin heading North at 0.5 m/s, B 4 m East and 4 m North heading West at 0.5 m/s:
    relative position (4, 4), relative velocity (-0.5, -0.5) in (north, east)... B - A is (4, 4) - t (0.5, 0.5)
    seen from A: they meet at t = 8 s. Over a 5 s horizon the least distance is at 5 s: |(1.5, 1.5)|."""
    a, b = _hull(0.0, 0.0, 0.0, 0.5), _hull(4.0, 4.0, -90.0, 0.5)
    assert closest_approach(a, b, 10.0) == pytest.approx((0.0, 8.0), abs=1e-9)
    assert closest_approach(a, b, 5.0) == pytest.approx((math.hypot(1.5, 1.5), 5.0), abs=1e-9)
    assert closest_approach(a, _hull(0.0, 3.0, 0.0, 0.5), 5.0) == pytest.approx((3.0, 0.0))  # abreast, parallel


def test_who_gives_way_and_the_hysteresis():
    rule = TrafficRule(WEDGE)  # F1 depth 1 (L1, L2); F2 depth 2 (L1, F1); F3 depth 3 (L2, F2)
    t = 10.0
    # F1 and F3 closing head on, 3 m apart at 0.5 m/s each: the deeper one, F3, gives way.
    states = {"F1": (t, _hull(0.0, 0.0, 0.0, 0.5)), "F3": (t, _hull(3.0, 0.0, 180.0, 0.5)),
              "L1": (t, _hull(0.0, 30.0, 0.0, 0.5))}
    (a,) = rule.advise(states, {"F1": 200, "F3": 200, "L1": 200})
    assert (a.give_way, a.stand_on, a.seq) == ("F3", "F1", 200) and a.cpa_m == pytest.approx(0.0, abs=1e-9)
    assert a.cpa_in_s == pytest.approx(3.0)
    # A virtual leader is a point of the plan, not a boat: nobody gives way to it, however near.
    assert rule.advise({"L1": (t, _hull(0.0, 0.0, 0.0, 0.5)), "F4": (t, _hull(1.0, 0.0, 0.0, 0.5))}) == []
    # Hysteresis: a pair named once stays named up to the separation plus the release margin (1.6 + 1.0 m).
    rule = TrafficRule(WEDGE)
    apart = {"F1": (t, _hull(0.0, 0.0, 0.0, 0.5)), "F3": (t, _hull(0.0, 2.0, 0.0, 0.5))}  # parallel, 2 m
    assert rule.advise(apart) == []
    close = {"F1": (t, _hull(0.0, 0.0, 0.0, 0.5)), "F3": (t, _hull(0.0, 1.5, 0.0, 0.5))}
    assert len(rule.advise(close)) == 1 and len(rule.first_named) == 1  # named: one alert
    assert len(rule.advise(apart)) == 1 and rule.first_named == []  # still named: no second alert
    assert rule.advise({"F1": apart["F1"], "F3": (t, _hull(0.0, 2.7, 0.0, 0.5))}) == []
    # Two of the same depth: the later in the file.
    (c,) = TrafficRule(PAIR).advise({"F1": (t, _hull(0.0, 0.0, 0.0, 0.5)), "F2": (t, _hull(0.0, 1.0, 0.0, 0.5))})
    assert (c.give_way, c.stand_on) == ("F2", "F1")


def test_a_vessel_holds_an_advisory_for_its_hold_time_and_carries_the_boat_on():
    book = TrafficBook(hold_s=1.0)
    book.offer(Advisory("F3", "F1", 10.0, _hull(0.0, 0.0, 90.0, 0.5), 0.5, 2.0))
    ((who, q),) = book.current(10.6)
    assert who == "F1" and (q.x, q.y) == pytest.approx((0.0, 0.3)) and (q.x_dot, q.y_dot) == pytest.approx((0.0, 0.5))
    assert book.current(11.01) == ()


def test_traffic_on_the_wire_is_checked_and_a_bad_one_is_counted_not_acted_on():
    import msgpack

    from swarm.core.advice import TrafficInbox

    good = codec.Traffic(40, 2.0, (Advisory("F3", "F1", 2.0, _hull(1.0, 2.0, 0.0, 0.5), 0.8, 3.0, 40),))
    assert codec.decode(codec.encode(good), "Y") == good
    items = msgpack.unpackb(codec.encode(good))
    bad = [b"garbage", msgpack.packb([*items[:4], "x"]), msgpack.packb([*items[:4], [[*items[4][0][:11]]]]),
           msgpack.packb([*items[:4], [["F3", "F1", 2.0, 40, float("nan"), *items[4][0][5:]]]]),
           msgpack.packb([*items[:2], -1, *items[3:]])]
    inbox = TrafficInbox("F3", 0.05, 4)
    for payload in bad:
        with pytest.raises(codec.WireError):
            codec.decode(payload, "Y")
        inbox.on_payload(payload)
    assert inbox.rejected == len(bad) and inbox.take(2.0) == ()
    inbox.on_payload(codec.encode(good))
    assert [x for x, _ in inbox.take(2.0)] == ["F1"]


def test_the_mode_machine_leaves_formation_for_rejoin_while_an_advisory_holds():
    why = "giving way to F1 (supervisor)"
    running = ModeState(Mode.FORMATION, 0.0, running=True, reason="")
    state = next_state(running, ModeInputs(5.0, True, (True,), give_way=why))
    assert (state.mode, state.reason) == (Mode.REJOIN, why)
    state = next_state(state, ModeInputs(6.0, True, (True,), rejoined=True, give_way=why))
    assert state.mode is Mode.REJOIN  # at its point astern of the slot, but still in the way
    assert next_state(state, ModeInputs(7.0, True, (True,), rejoined=True)).mode is Mode.FORMATION
    init = ModeState(Mode.INIT, 0.0, running=True)
    assert next_state(init, ModeInputs(1.0, True, (True,), converged=True, give_way=why)).mode is Mode.REJOIN
    stale = next_state(running, ModeInputs(5.0, True, (True, False), give_way=why))
    assert stale.mode is Mode.INIT  # a leader stale: course keeping keeps clear instead


def _closest(result) -> float:
    ids = list(result.series)
    return min(float(np.min(np.hypot(result.series[a]["x"] - result.series[b]["x"],
                                     result.series[a]["y"] - result.series[b]["y"])))
               for k, a in enumerate(ids) for b in ids[k + 1:])


def test_a_scattered_start_keeps_every_pair_apart_only_with_the_rule():
    """The 7-vessel wedge started up to 6 m off its slots (every pair at least 3 m apart): without the
    supervisor's rule F2 runs into F4 on the way in (under 0.1 m); with it no pair of hulls comes
    closer than the minimum separation (1.6 m)."""
    offsets = (("F1", -1.2, 2.6), ("F2", -2.6, -5.0), ("F3", 5.6, 0.8), ("F4", 1.7, 0.9), ("F5", -0.3, -4.5),
               ("F6", -2.2, 2.8), ("F7", 4.9, 4.7))
    alone = run(WEDGE, RunSettings(duration_s=60.0, start_offsets_m=offsets, traffic=False))
    ruled = run(WEDGE, RunSettings(duration_s=60.0, start_offsets_m=offsets))
    assert _closest(alone) < 0.5
    assert _closest(ruled) >= WEDGE.checks.min_separation_m


def test_the_supervisor_names_a_vessel_node_that_then_gives_way_over_zenoh():
    """A real supervisor, leader and F2 node; F1's state is forged on a head-on course 2 m ahead of F2.
    The supervisor publishes the advisory and alerts, and F2's node says it gives way."""
    got: list[codec.Traffic] = []
    alerts: list[codec.Alert] = []
    gave_way = threading.Event()

    def on_telemetry(sample) -> None:
        if "giving way" in codec.decode(sample.payload.to_bytes()).reason:
            gave_way.set()

    with hub() as h:
        run_ = Running()
        try:
            watcher = h.open()
            watcher.declare_subscriber(keys.traffic("pair"), lambda s: got.append(codec.decode(s.payload.to_bytes())))
            watcher.declare_subscriber(keys.telemetry("pair", "F2"), on_telemetry)
            watcher.declare_subscriber(keys.alert("pair", keys.SUPERVISOR_ID),
                                       lambda s: alerts.append(codec.decode(s.payload.to_bytes())))
            sup = Supervisor(h.open(), PAIR, "")
            for vid in ("F1", "F2", "L1"):
                sup.nodes[vid].alive = True
            run_.add(sup)
            run_.add(LeaderNode(h.open(), PAIR, "L1"))
            f2 = node(h.open(), PAIR, "F2")
            run_.add(f2)
            pose = start_pose(PAIR, "F2")
            fake = h.open().declare_publisher(keys.state("pair", "F1"))
            for seq in range(1, 400):
                forged = HullState(pose.x + 2.0 * math.cos(pose.theta), pose.y + 2.0 * math.sin(pose.theta),
                                   pose.theta + math.pi, 0.5, 0.0, 0.0)
                fake.put(codec.encode(codec.VesselState("F1", seq, time.time(), forged,
                                                        codec.BodyAcceleration(0.0, 0.0, 0.0), "formation")))
                # States at 20 Hz until F2 says it gives way (at most 20 s), and its node still does (its
                # first ticks may pass through failsafe while L1's first states come in).
                if gave_way.wait(0.05) and f2.last is not None and f2.last.reason == "giving way to F1 (supervisor)":
                    break
            assert got and any(a.give_way == "F2" and a.stand_on == "F1" for a in got[0].advisories)
            assert any(a.code == "traffic" and "F2 gives way to F1" in a.text for a in alerts)
            assert f2.last is not None and f2.last.reason == "giving way to F1 (supervisor)"
            assert f2.last.mode in (Mode.INIT, Mode.REJOIN)  # course keeping or rejoin: both keep clear of F1
        finally:
            run_.close()


def test_two_virtual_leaders_on_a_circle_are_no_traffic():
    """Two virtual leaders on one circle (a 20 s lead-in, 3 deg/s), F1 l-l on both, F2 behind it:
    the check passes, and F1 flies formation with no advisory (the rule once made it give way to
    L1, a point, and spend 48 s in rejoin at 2.1 m rms)."""
    from formation_config.checks import check_formation, has_errors
    from sim_harness.engine import MODES
    from sim_harness.metrics import run_metrics

    circle = {"trajectory": "circle", "speed_mps": 0.5, "yaw_rate_deg_s": 3.0, "lead_in_s": 20.0}
    formation = formation_from_mapping({"fleet": "c2", "rate_hz": 20.0, "leaders": [
        {"id": "L1", "start": {"x_m": 0.0, "y_m": -1.5}, **circle},
        {"id": "L2", "start": {"x_m": 0.0, "y_m": 1.5}, **circle}], "vessels": [
        {"id": "F1", "follow": {"scheme": "l-l", "leaders": ["L1", "L2"], "l_m": [3.0, 3.0], "side": "right"}},
        {"id": "F2", "follow": {"scheme": "l-psi", "leader": "F1", "l_m": 3.0, "psi_deg": 180.0}}]}, "c2.toml")
    assert not has_errors(check_formation(formation))
    result = run(formation, RunSettings(duration_s=120.0))
    metrics = run_metrics(result)
    assert metrics["F1"]["rms_error_m"] < 0.10 and metrics["F2"]["rms_error_m"] < 0.10, metrics
    for vid, s in result.series.items():
        assert MODES.index(Mode.REJOIN) not in set(s["mode"].tolist()), vid  # no advisory sent it there


def test_a_lost_hull_is_carried_on_as_it_slows_and_every_boat_gives_way_to_it():
    """A lost boat's last state: its speed decays with m11/d11 (the distance covered tends to u
    tau), its distance to keep grows with the time since; the rule names a vessel closing on it,
    never the hull, and forgets the hull once the boat is heard again."""
    from swarm.core.traffic import DRIFT_GROWTH_MAX_M, DRIFT_GROWTH_MPS, LostHull, LostHulls

    tau = 7.8 / 20.7  # the paper's boat: m11 / d11 [s]
    hull = LostHull("F2", 10.0, _hull(0.0, 0.0, 0.0, 0.5), tau)
    assert hull.at(10.0) == _hull(0.0, 0.0, 0.0, 0.5)
    later = hull.at(10.0 + 5.0 * tau)
    assert later.x == pytest.approx(0.5 * tau * (1.0 - math.exp(-5.0)), rel=1e-12) and later.u < 0.5 * 0.01
    assert hull.bound(10.0, 1.6) == 1.6 and hull.bound(15.0, 1.6) == pytest.approx(1.6 + 5 * DRIFT_GROWTH_MPS)
    assert hull.bound(1e4, 1.6) == 1.6 + DRIFT_GROWTH_MAX_M
    lost = LostHulls(WEDGE)
    t = 20.0
    heard = {"F1": (t, _hull(0.0, 0.0, 0.0, 0.5)), "F2": (t, _hull(10.0, 0.0, 0.0, 0.0))}
    assert lost.update(heard, set()) == {}
    hulls = lost.update({"F1": heard["F1"]}, {"F2"})  # F2 gone: its last state is a hull
    assert list(hulls) == ["F2"] and hulls["F2"].state == heard["F2"][1] and hulls["F2"].t == t
    rule = TrafficRule(WEDGE)
    (a,) = rule.advise({"F1": (t + 1.0, _hull(7.0, 0.0, 0.0, 0.5))}, {"F1": 7}, None, hulls)  # 3 m short, closing
    assert (a.give_way, a.stand_on, a.seq) == ("F1", "F2", 7) and a.state.x == pytest.approx(10.0)
    assert lost.update(heard, set()) == {}  # heard again: a boat, not a hull
