"""Boats that do not see each other (`swarm.core.traffic`): the rule against cases solved by hand, the
mode machine's answer to an advisory, a scattered start in-process with and without the rule, and the
supervisor's advisory reaching a vessel node over Zenoh."""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from formation_config.fileformat import formation_from_mapping
from formation_config.shapes import generate
from formation_config.steady import start_pose
from sim_harness.engine import RunSettings, run
from swarm.core.traffic import TrafficBook, TrafficRule, closest_approach
from swarm.roles.leader import LeaderNode
from swarm.roles.supervisor import Supervisor
from swarm.wire import codec, keys
from swarm.wire.messages import Advisory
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
    rule = TrafficRule(WEDGE)  # F1 depth 1 (L1, L2); F2 and F3 depth 2 (L1 or L2, and F1)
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


def test_manoeuvring_boats_give_way_the_overtaking_one_alone_and_are_told_of_near_hulls():
    """The rule's modes: a manoeuvring vessel gives way to one flying its slot whatever their depths;
    of two manoeuvring, the one coming up from astern alone (rule 13), two crossing both; a
    manoeuvring vessel is told of a hull within 1 m beyond the separation that is no conflict, one
    flying its slot is not; and the stack leaves formation for conflicts only."""
    from vessel.control.giveway import Keep, give_way_reason

    t = 10.0
    rule = TrafficRule(WEDGE)  # F1 depth 1, F3 depth 2
    head_on = {"F1": (t, _hull(0.0, 0.0, 0.0, 0.5)), "F3": (t, _hull(3.0, 0.0, 180.0, 0.5))}
    (a,) = rule.advise(head_on, None, {"F1": "rejoin", "F3": "formation"})
    assert (a.give_way, a.stand_on, a.conflict) == ("F1", "F3", True)  # the shallower, manoeuvring
    # F3 1 m astern of F1 on its course, faster: F3 overtakes and gives way alone, both in rejoin.
    astern = {"F1": (t, _hull(0.0, 0.0, 0.0, 0.3)), "F3": (t, _hull(-1.0, 0.0, 0.0, 0.8))}
    def pairs(states: dict[str, tuple[float, HullState]]) -> set[tuple[str, str]]:
        got = TrafficRule(WEDGE).advise(states, None, dict.fromkeys(states, "rejoin"))
        return {(x.give_way, x.stand_on) for x in got}

    assert pairs(astern) == {("F3", "F1")}
    assert pairs(head_on) == {("F1", "F3"), ("F3", "F1")}
    # Parallel 2.2 m apart: no conflict (1.6 m), but within 1.6 + 1 m: near, for the manoeuvring one only.
    abreast = {"F1": (t, _hull(0.0, 0.0, 0.0, 0.5)), "F3": (t, _hull(0.0, 2.2, 0.0, 0.5))}
    (n,) = TrafficRule(WEDGE).advise(abreast, None, {"F1": "rejoin", "F3": "formation"})
    assert (n.give_way, n.stand_on, n.conflict) == ("F1", "F3", False)
    assert TrafficRule(WEDGE).advise(abreast, None, dict.fromkeys(abreast, "formation")) == []
    assert TrafficRule(WEDGE).first_named == []
    near, conflict = Keep("F3", n.kinematics(t), 0.0, False), Keep("F2", n.kinematics(t), 0.0, True)
    assert give_way_reason((near,), frozenset()) == ""  # steered round, not left formation for
    assert give_way_reason((near, conflict), frozenset()) == "giving way to F2 (supervisor)"



def test_a_near_hull_from_astern_is_told_only_to_a_boat_giving_way_itself():
    """F3 in formation 2.2 m astern of F1 (course keeping) and closing: no conflict, within the near
    reach. F1 alone is not told of it (it holds its course); F1 giving way to F2 in a conflict of
    its own is told of F3 too, so that it does not swerve or slow into it."""
    t = 10.0
    modes = {"F1": "init", "F2": "formation", "F3": "formation"}
    behind = {"F1": (t, _hull(0.0, 0.0, 0.0, 0.4)), "F3": (t, _hull(-2.2, 0.3, 0.0, 0.5))}
    assert TrafficRule(WEDGE).advise(behind, None, modes) == []
    ahead = {**behind, "F2": (t, _hull(1.2, 0.3, 180.0, 0.3))}  # F2 closing head on: a conflict
    got = {(x.give_way, x.stand_on, x.conflict) for x in TrafficRule(WEDGE).advise(ahead, None, modes)}
    assert ("F1", "F2", True) in got and ("F1", "F3", False) in got
    # Abeam, not astern: told as before, conflict or not.
    (n,) = TrafficRule(WEDGE).advise({"F1": behind["F1"], "F3": (t, _hull(0.0, 2.2, 0.0, 0.5))}, None, modes)
    assert (n.give_way, n.stand_on, n.conflict) == ("F1", "F3", False)

def test_a_vessel_holds_an_advisory_for_its_hold_time_and_carries_the_boat_on():
    book = TrafficBook(hold_s=1.0)
    book.offer(Advisory("F3", "F1", 10.0, _hull(0.0, 0.0, 90.0, 0.5), 0.5, 2.0))
    ((who, q, extra, conflict, by),) = book.current(10.6)
    assert who == "F1" and (q.x, q.y) == pytest.approx((0.0, 0.3)) and (q.x_dot, q.y_dot) == pytest.approx((0.0, 0.5))
    assert extra == 0.0 and conflict and by == "supervisor"  # a boat: the separation only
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
    assert [k.name for k in inbox.take(2.0)] == ["F1"]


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
    """The 7-vessel wedge of the examples started up to 6 m off its slots (every pair at least 3 m
    apart; a start drawn at random that meets trouble): without the supervisor's rule two boats
    that do not see each other run into each other on the way in (under 0.5 m); with it no pair of
    hulls comes closer than the minimum separation (1.6 m)."""
    from formation_config.fileformat import load_formation

    wedge = load_formation(Path(__file__).resolve().parents[1] / "formation_config" / "examples" / "wedge-7.toml")
    offsets = (("F1", -3.6, 5.9), ("F2", 3.1, -1.7), ("F3", 1.7, -1.4), ("F4", -1.4, 0.0), ("F5", -5.8, -0.1),
               ("F6", 5.7, -2.6), ("F7", 3.0, -0.7))
    alone = run(wedge, RunSettings(duration_s=60.0, start_offsets_m=offsets, traffic=False))
    ruled = run(wedge, RunSettings(duration_s=60.0, start_offsets_m=offsets))
    assert _closest(alone) < 0.5
    assert _closest(ruled) >= wedge.checks.min_separation_m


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


def test_a_lost_hull_relaxes_to_its_drift_as_the_linear_model_integrated_says():
    """`LostHull.at` against the model integrated numerically: with no thrust each body axis obeys
    m u' = F - d u, so the speed relaxes from where it was to F / d with time constant m / d; the
    heading stays. scipy's integrator at rtol 1e-10 is the independent answer (to 1e-6 m)."""
    from scipy.integrate import solve_ivp

    from swarm.core.lost import LostHull

    p = WEDGE.vessel("F2").settings.params
    force = (-2.1, 1.7)  # surge, sway [N]
    theta = math.radians(35.0)
    start = HullState(4.0, -3.0, theta, 0.6, -0.1, 0.0)
    hull = LostHull("F2", 10.0, start, (p.m11 / p.d11, p.m22 / p.d22), (force[0] / p.d11, force[1] / p.d22), 0.1)

    def rhs(_t: float, z: list[float]) -> list[float]:
        _x, _y, u, v = z
        return [u * math.cos(theta) - v * math.sin(theta), u * math.sin(theta) + v * math.cos(theta),
                (force[0] - p.d11 * u) / p.m11, (force[1] - p.d22 * v) / p.m22]

    got = solve_ivp(rhs, (0.0, 60.0), [4.0, -3.0, 0.6, -0.1], t_eval=[0.5, 2.0, 10.0, 60.0], rtol=1e-10, atol=1e-12)
    for k, age in enumerate(got.t):
        at = hull.at(10.0 + age)
        assert (at.x, at.y, at.u, at.v) == pytest.approx(tuple(got.y[:, k]), abs=1e-6)
        assert at.theta == theta
    before = hull.at(5.0)  # before it was lost: where it was
    assert (before.x, before.y, before.u, before.v) == pytest.approx((4.0, -3.0, 0.6, -0.1), abs=1e-15)
    assert hull.doubt(10.0) == 0.0 and hull.doubt(40.0) == pytest.approx(3.0)  # no cap


def test_a_lost_hull_drifting_in_the_simulator_stays_inside_the_room_kept_from_it():
    """The diamond-9 with F4 killed at 60 s, 3 N from 45 deg, gusts and waves, worst-corner plant:
    the dead hull's true track for the 120 s after the loss stays within the rule's room (the doubt)
    of its prediction from the state at the loss and a disturbance estimate 7 % off the true force,
    within a tenth of the miss of a hull predicted to stop (no estimate)."""
    from sim_harness.environment import EnvironmentSpec, Event
    from swarm.core.lost import LostHulls

    f = formation_from_mapping({"fleet": "d9", "rate_hz": 20.0, **generate("diamond", 9, 3.5)}, "d9")
    result = run(f, RunSettings(duration_s=180.0, environment=EnvironmentSpec(3.0, from_deg=45.0),
                                events=(Event(60.0, kill="F4"),)))
    s = result.series["F4"]
    k0 = int(np.searchsorted(s["t"], 60.0))
    at_loss = HullState(*(float(s[c][k0]) for c in ("x", "y", "theta", "u", "v", "r")))
    towards = math.radians(45.0 + 180.0)  # the force pushes away from where it comes from
    world = (3.0 * math.cos(towards), 3.0 * math.sin(towards))
    c, n = math.cos(at_loss.theta), math.sin(at_loss.theta)
    body = (1.07 * (c * world[0] + n * world[1]), 1.07 * (-n * world[0] + c * world[1]))
    t0 = float(s["t"][k0])
    estimated = LostHulls(f)
    estimated.update({"F4": (t0, at_loss)}, set(), {"F4": body})
    hull = estimated.update({}, {"F4"})["F4"]
    blind = LostHulls(f)
    blind.update({"F4": (t0, at_loss)}, set())
    stopped = blind.update({}, {"F4"})["F4"]
    assert stopped.drift_mps == (0.0, 0.0) and stopped.doubt_mps > hull.doubt_mps
    misses = []
    for k in range(k0, len(s["t"]), 20):
        t = float(s["t"][k])
        pair = [math.hypot(float(s["x"][k]) - x.at(t).x, float(s["y"][k]) - x.at(t).y) for x in (hull, stopped)]
        assert pair[0] <= hull.doubt(t), (t, pair[0], hull.doubt(t))
        misses.append(pair)
    assert misses[-1][0] < 0.1 * misses[-1][1], misses[-1]
    assert hull.doubt_mps < 0.1  # the room grows slower than a boat passes
    assert float(s["t"][-1]) - t0 > 119.0


def test_every_boat_gives_way_to_a_lost_hull_and_the_hull_never_does():
    """The rule names a vessel closing on a lost hull, never the hull, with the hull's doubt as
    the room to keep, and forgets the hull once the boat is heard again."""
    from swarm.core.lost import LostHulls

    lost = LostHulls(WEDGE)
    t = 20.0
    heard = {"F1": (t, _hull(0.0, 0.0, 0.0, 0.5)), "F2": (t, _hull(10.0, 0.0, 0.0, 0.0))}
    assert lost.update(heard, set()) == {}
    hulls = lost.update({"F1": heard["F1"]}, {"F2"})  # F2 gone: its last state is a hull
    assert list(hulls) == ["F2"] and hulls["F2"].state == heard["F2"][1] and hulls["F2"].t == t
    rule = TrafficRule(WEDGE)
    (a,) = rule.advise({"F1": (t + 1.0, _hull(7.0, 0.0, 0.0, 0.5))}, {"F1": 7}, None, hulls)  # 3 m short, closing
    assert (a.give_way, a.stand_on, a.seq) == ("F1", "F2", 7) and a.state.x == pytest.approx(10.0)
    assert a.extra_m == pytest.approx(hulls["F2"].doubt(t + 1.0)) and a.extra_m > 0.0
    assert lost.update(heard, set()) == {}  # heard again: a boat, not a hull
