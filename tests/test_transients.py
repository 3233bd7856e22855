"""Transients: entry from far off the slot, and boats that cross on the way in.

- the planner: both outputs share one duration, so an l-l plan is a straight segment in
  (l13, l23), whose margin to the collinear edge never falls below its ends' (checked by sampling
  against the edges of the triangle inequality), and each distance moves monotonically;
- giving way: the closest approach against a case solved by hand, and the chosen velocity checked by
  stepping both boats along straight lines;
- the wedge with boats started off their slots: they all get in, and a follower gives way to its
  leader where the two start on each other's slots.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from formation_config.fileformat import formation_from_mapping
from formation_config.shapes import generate
from sim_harness.engine import MODES, RunSettings, run
from vessel.control.giveway import GiveWaySettings, closest_approach, give_way
from vessel.control.modes import Mode
from vessel.control.planner import plan, seed
from vessel.model.dynamics import HullState
from vessel.model.geometry import PointKinematics

FAILSAFE = MODES.index(Mode.FAILSAFE)


def _edge_margin(l1: np.ndarray, l2: np.ndarray, base: float) -> np.ndarray:
    """How far (l1, l2) is inside |l1 - l2| <= base <= l1 + l2 (0 on the collinear edge)."""
    return np.minimum(base - np.abs(l1 - l2), l1 + l2 - base)


def test_an_l_l_plan_keeps_its_margin_to_the_collinear_edge_and_its_rates():
    """From 9.19/4.49 m to the wedge slot 6.18/3.16 m of leaders 5.22 m apart: sampled along the
    plan, the margin to the edge never falls below its ends' (it is linear in s); planned channel
    by channel (the old plan) it fell to a quarter of that, 1 m from the leaders' line."""
    base, start, target, xi = 5.22, (9.19, 4.49), (6.18, 3.16), 0.2
    shared = seed(0.0, start, target, (xi, xi))
    t = np.linspace(0.0, shared.end_s, 2001)
    y = np.array([shared.sample(x)[0] for x in t])
    rates = np.array([shared.sample(x)[1] for x in t])
    margin = _edge_margin(y[:, 0], y[:, 1], base)
    ends = min(_edge_margin(np.array([start[0], target[0]]), np.array([start[1], target[1]]), base))
    assert margin.min() >= ends - 1e-9
    assert np.abs(rates).max() <= xi * (1.0 + 1e-9)  # each channel within its own bound
    assert np.all(np.diff(y[:, 0]) <= 1e-12) and np.all(np.diff(y[:, 1]) <= 1e-12)  # monotone, both shrink
    apart = (plan(0.0, start[0], target[0], xi), plan(0.0, start[1], target[1], xi))
    old = np.array([[apart[0].sample(x)[0], apart[1].sample(x)[0]] for x in t])
    assert _edge_margin(old[:, 0], old[:, 1], base).min() < 0.5 * ends


def _point(x: float, y: float, vx: float, vy: float) -> PointKinematics:
    return PointKinematics(x, y, vx, vy, 0.0, 0.0, math.atan2(vy, vx), 0.0, 0.0)


def test_the_closest_approach_matches_a_case_solved_by_hand():
    """Own at the origin going North at 1 m/s; the other 10 m North, 3 m East, still: the CPA is
    at t = 10 s, 3 m; with a 4 s horizon, at t = 4 s, hypot(6, 3)."""
    other = _point(10.0, 3.0, 0.0, 0.0)
    assert closest_approach(0.0, 0.0, 1.0, 0.0, other, 20.0) == pytest.approx(3.0)
    assert closest_approach(0.0, 0.0, 1.0, 0.0, other, 4.0) == pytest.approx(math.hypot(6.0, 3.0))
    assert closest_approach(0.0, 0.0, 1.0, 0.0, _point(-5.0, 0.0, 0.0, 0.0), 20.0) == pytest.approx(5.0)  # behind


def _least_distance(own: HullState, heading: float, speed: float, other: PointKinematics, horizon: float) -> float:
    t = np.linspace(0.0, horizon, 4001)
    ox, oy = own.x + speed * math.cos(heading) * t, own.y + speed * math.sin(heading) * t
    return float(np.hypot(other.x + other.x_dot * t - ox, other.y + other.y_dot * t - oy).min())


def test_giving_way_keeps_clear_of_a_leader_on_a_collision_course():
    """A leader crossing from starboard, 6 m off and on a collision course at 0.7 m/s: the velocity
    chosen keeps 2.6 m (1.6 m plus the margin) over the horizon, checked by stepping both boats;
    with nothing in the way the wanted velocity is kept as it is."""
    own = HullState(0.0, 0.0, 0.0, 0.5, 0.0, 0.0)
    settings = GiveWaySettings()
    crossing = _point(4.2857, 6.0, 0.0, -0.7)  # both at (4.29, 0) after 8.57 s
    assert _least_distance(own, 0.0, 0.5, crossing, settings.horizon_s * 2) < 0.1
    heading, speed = give_way(own, 0.0, 0.5, (crossing,), 1.6, settings)
    assert _least_distance(own, heading, speed, crossing, settings.horizon_s) >= 2.6 - 1e-3
    assert speed <= settings.max_speed_mps and speed >= settings.steerage_mps
    far = _point(50.0, 50.0, 0.0, -0.5)
    assert give_way(own, 0.3, 0.5, (far,), 1.6, settings) == (0.3, 0.5)
    assert give_way(own, 0.0, 0.5, (crossing,), None, settings) == (0.0, 0.5)  # nothing to keep


def test_giving_way_keeps_the_extra_room_a_hull_asks_for_and_sticks_to_the_side_it_chose():
    """A hull dead ahead 6 m off, still, asking 2 m beyond the separation (a lost hull's doubt):
    the velocity chosen keeps 1.6 + 1 + 2 m over the horizon (stepped), where without the extra it
    keeps 2.6 m only. With one 4 m ahead (too near to slow down for) the two sides cost alike: a
    boat already turned 10 deg to port of the wanted heading keeps to port, and one turned to
    starboard to starboard."""
    settings = GiveWaySettings()
    ahead = _point(6.0, 0.0, 0.0, 0.0)
    own = HullState(0.0, 0.0, 0.0, 0.5, 0.0, 0.0)
    heading, speed = give_way(own, 0.0, 0.5, (ahead,), 1.6, settings, (2.0,))
    assert _least_distance(own, heading, speed, ahead, settings.horizon_s) >= 4.6 - 1e-3
    plain = give_way(own, 0.0, 0.5, (ahead,), 1.6, settings)
    assert 2.6 - 1e-3 <= _least_distance(own, *plain, ahead, settings.horizon_s) < 4.6
    near = _point(4.0, 0.0, 0.0, 0.0)
    port = give_way(HullState(0.0, 0.0, math.radians(-10.0), 0.5, 0.0, 0.0), 0.0, 0.5, (near,), 1.6, settings)
    starboard = give_way(HullState(0.0, 0.0, math.radians(10.0), 0.5, 0.0, 0.0), 0.0, 0.5, (near,), 1.6, settings)
    assert port[0] < 0.0 < starboard[0], (port, starboard)


def test_a_boat_inside_a_room_comes_no_nearer_and_leaves_it_below_the_floor():
    """A boat 2.4 m from a still hull asking 2.6 m (inside its room, above the floor of 1.6 + 0.5 m)
    is asked only to come no nearer: it may go on abeam of it at the wanted speed. At 1.9 m (under
    the floor) it must open the distance: the chosen velocity takes it further off within the horizon."""
    settings = GiveWaySettings()
    own = HullState(0.0, 0.0, 0.0, 0.5, 0.0, 0.0)
    abeam = _point(0.0, 2.4, 0.0, 0.0)
    assert give_way(own, 0.0, 0.5, (abeam,), 1.6, settings) == (0.0, 0.5)  # passing abeam: no nearer
    near = _point(0.0, 1.9, 0.0, 0.0)
    heading, speed = give_way(own, 0.0, 0.5, (near,), 1.6, settings)
    t = settings.horizon_s
    assert math.hypot(speed * math.cos(heading) * t, 1.9 - speed * math.sin(heading) * t) > 2.1
    assert _least_distance(own, heading, speed, near, t) >= 1.9 - 1e-6


def _wedge():
    return formation_from_mapping({"fleet": "w", "rate_hz": 20.0, **generate("wedge", 7, 3.0)}, "w.toml")


def _closest(r, a: str, b: str) -> float:
    sa, sb = r.series[a], r.series[b]
    return float(np.hypot(sa["x"] - sb["x"], sa["y"] - sb["y"]).min())


@pytest.mark.slow
def test_a_follower_started_across_its_leaders_line_gets_in():
    """F2 started 5 m to starboard of its slot, across the line from L1 to F1 and near it: it
    rejoins on its side and converges (with each channel planned on its own it was planned back to
    the line, looped rejoin-formation and fell to failsafe, 4 m off after 150 s)."""
    r = run(_wedge(), RunSettings(duration_s=90.0, start_offsets_m=(("F2", 0.0, 5.0),), initial_speed_mps=0.5))
    s = r.series["F2"]
    assert not (s["mode"] == FAILSAFE).any()
    assert max(float(r.series[v]["error"][-1]) for v in r.series) < 0.1


@pytest.mark.slow
def test_a_follower_gives_way_to_its_leader_when_they_start_on_each_others_slots():
    """F2 and F3 started each near the other's slot (F3 follows L2 and F2, so it sees F2; F2 does not
    see F3). Without giving way their hulls pass 0.1 m apart; giving way (and the supervisor's rule)
    keeps them beyond the 1.6 m separation, and every follower gets in under 0.1 m within 90 s."""
    starts = (("F2", 1.0, 6.0), ("F3", 1.0, -6.0))
    kept = run(_wedge(), RunSettings(duration_s=90.0, start_offsets_m=starts, initial_speed_mps=0.5))
    blind = run(_wedge(), RunSettings(duration_s=30.0, start_offsets_m=starts, initial_speed_mps=0.5, give_way=False))
    assert _closest(blind, "F2", "F3") < 0.3
    assert _closest(kept, "F2", "F3") > 1.6
    assert max(float(kept.series[v]["error"][-1]) for v in kept.series) < 0.1
    pairs = itertools.combinations(kept.series, 2)
    assert min(_closest(kept, a, b) for a, b in pairs) > 1.6


def test_the_recorded_shape_error_equals_the_metrics_own():
    """The shape error is computed twice on purpose: per tick in the engine (each control point
    against its reference from the chain of references) and afterwards in the metrics (against the
    steady formation evaluated over the whole series). The two routes agree to 1e-9 m on a
    5-vessel column under a side force, where the shape matters."""
    from sim_harness.environment import EnvironmentSpec
    from sim_harness.metrics import steady_slots

    f = formation_from_mapping({"fleet": "c", "rate_hz": 20.0, **generate("column", 5, 3.0)}, "c.toml")
    r = run(f, RunSettings(duration_s=20.0, environment=EnvironmentSpec(3.0, 90.0)))
    for vid, s in r.series.items():
        track = steady_slots(r, vid)
        assert track is not None
        dist = np.hypot(s["px"] - track.point_x, s["py"] - track.point_y)
        use = track.realisable & np.isfinite(s["shape"])
        assert use.sum() > 0.9 * len(s["t"])
        assert np.max(np.abs(dist[use] - s["shape"][use])) < 1e-9, vid
