"""The steady formation on plain floats at one instant (`formation_config.instant`, what every node
computes each tick) against the array version over a grid (`formation_config.steady`): every
coefficient of every node's jets within 1e-12 of the array's, relative to the coefficient's size
(at least 1). Both apply the same IEEE operations in the same order; only sin, cos, atan2 and
hypot come from `math` on one side and numpy on the other, and may differ in the last bit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from formation_config import instant
from formation_config.instant import Sample, sample_at
from formation_config.jets import Jet
from formation_config.steady import evaluation_order, follower_node, leader_node, steady_at, steady_tracks
from formation_config.trajectories import Circle, StraightLine, ZigZag
from sim_harness.scenarios import built_in
from tests.test_reference import _formation

TIMES = np.array([0.0, 3.7, 41.25, 119.95])


FORMATIONS = {
    "paper-straight": lambda: built_in("paper-straight").formation,
    "paper-circle": lambda: built_in("paper-circle").formation,
    "wedge-20": lambda: _formation("wedge", 20, False),
    "column-7": lambda: _formation("column", 7, False),
    "circle wedge-7": lambda: _formation("wedge", 7, True),
    "circle diamond-7": lambda: _formation("diamond", 7, True),
}


def _close(scalar: tuple[float, ...], array: np.ndarray, what: str) -> None:
    a = array.reshape(len(scalar))
    for j, (x, y) in enumerate(zip(scalar, a, strict=True)):
        assert abs(x - y) <= 1e-12 * max(1.0, abs(y)), f"{what}[{j}]: {x!r} against {y!r}"


@pytest.mark.parametrize("name", list(FORMATIONS))
def test_every_jet_at_one_instant_is_the_array_one(name):
    f = FORMATIONS[name]()
    for t in TIMES:
        arrays, floats = {}, {}
        for leader in f.leaders:
            arrays[leader.id] = leader_node(leader, np.array([t]))[1]
            floats[leader.id] = instant.leader_instant(leader, sample_at(leader.trajectory, t))
        for vessel in evaluation_order(f):
            node, px, py, ok = follower_node(vessel, arrays)
            arrays[vessel.id] = node
            fnode, fpx, fpy, fok = instant.follower_instant(vessel, floats)
            floats[vessel.id] = fnode
            assert fok == bool(ok[0])
            _close(fpx, px.c, f"{vessel.id} px at {t}")
            _close(fpy, py.c, f"{vessel.id} py at {t}")
        for vid, a in arrays.items():
            for part in ("cg_x", "cg_y", "heading"):
                _close(getattr(floats[vid], part), getattr(a, part).c, f"{vid} {part} at {t}")


@pytest.mark.parametrize("name", ["circle wedge-7", "wedge-20"])
def test_steady_at_is_steady_tracks(name):
    """Over a grid, headings are unwrapped along it: they agree modulo 2 pi."""
    f = FORMATIONS[name]()
    tracks = steady_tracks(f, TIMES)
    for i, t in enumerate(TIMES):
        for vid, s in steady_at(f, float(t)).items():
            tr = tracks[vid]
            got = (*s.cg, s.heading, s.yaw_rate, *s.point, *s.point_velocity, *s.point_acceleration)
            turns = round((tr.heading[i] - s.heading) / (2.0 * math.pi))
            want = (tr.cg_x[i], tr.cg_y[i], tr.heading[i] - turns * 2.0 * math.pi, tr.yaw_rate[i], tr.point_x[i],
                    tr.point_y[i], tr.point_x_dot[i], tr.point_y_dot[i], tr.point_x_ddot[i], tr.point_y_ddot[i])
            _close(got, np.array(want), f"{vid} at {t}")
            assert s.realisable == bool(tr.realisable[i])


def test_a_trajectory_on_floats_is_its_sample():
    """Lines (ramp included, and before t = 0) and circles (lead-in included) on floats against their
    `sample` at [t]; other trajectories go through `sample` itself."""
    leaders = (FORMATIONS["circle wedge-7"]().leaders + built_in("paper-straight").formation.leaders
               + built_in("paper-circle").formation.leaders)
    trajectories = [x.trajectory for x in leaders] + [
        StraightLine(1.0, 2.0, 0.3, 0.5, initial_speed=0.1, ramp_s=4.0),
        Circle(0.0, 0.0, 1.0, 0.6, -0.05, lead_in_s=10.0, lead_in_speed=0.4),
        ZigZag(0.0, 0.0, 0.2, 0.5, 0.3, 10.0, 5.0)]
    names = [f.name for f in dataclasses.fields(Sample)]  # compiled, Sample is a native class: no __slots__
    for trajectory in trajectories:
        for t in (-2.5, *TIMES, 9.99, 10.0, 10.01):
            s = trajectory.sample(np.array([t]))
            want = np.array([getattr(s, f)[0] for f in names[:-1]] + [s.speed[0]])
            got = sample_at(trajectory, float(t))
            _close(tuple(getattr(got, f) for f in names), want, f"{trajectory} at {t}")
            if isinstance(trajectory, ZigZag):
                assert tuple(getattr(got, f) for f in names) == tuple(want)


def test_an_unrealisable_relation_has_no_point():
    """Leaders further apart than l13 + l23: no point, as in the array version."""
    f = _formation("wedge", 3, False)
    v = next(v for v in evaluation_order(f) if len(v.follow.leaders) == 2)
    floats = {x.id: instant.leader_instant(x, sample_at(x.trajectory, 5.0)) for x in f.leaders}
    arrays = {x.id: leader_node(x, np.array([5.0]))[1] for x in f.leaders}
    for vid in [x.id for x in evaluation_order(f)]:
        if vid == v.id:
            break
        floats[vid] = instant.follower_instant(f.vessel(vid), floats)[0]
        arrays[vid] = follower_node(f.vessel(vid), arrays)[0]
    far = v.follow.__class__(**{**{k: getattr(v.follow, k) for k in v.follow.__dataclass_fields__},
                                "l_m": (0.1, 0.1)})
    bad = v.__class__(**{**{k: getattr(v, k) for k in v.__dataclass_fields__}, "follow": far})
    assert instant.follower_instant(bad, floats)[3] is False
    assert not bool(follower_node(bad, arrays)[3][0])


def test_written_out_products_are_the_recurrences():
    """The Cauchy product written out for orders 3 and 4 is the array jet's to the bit (the same
    IEEE operations in the same order); sin and cos to rounding (math against numpy)."""
    rng = np.random.default_rng(5)
    for k in (3, 4, 5, 6):
        for _ in range(50):
            a, b = rng.normal(size=k) * 10.0 ** rng.integers(-3, 3, size=k), rng.normal(size=k)
            want = (Jet(a[:, None]) * Jet(b[:, None])).c[:, 0]
            assert instant.mul(tuple(a), tuple(b)) == tuple(want)
            sin, cos = Jet(a[:, None]).sin_cos()
            got = instant.sin_cos(tuple(a))
            _close(got[0], sin.c, "sin")
            _close(got[1], cos.c, "cos")
