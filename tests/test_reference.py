"""References down the graph against independent answers: the steady formation of the whole graph
(`formation_config.steady`), Taylor shifts against evaluation later, and the view of a crabbing leader."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_config.fileformat import formation_from_mapping
from formation_config.references import (
    NUMBERS,
    advanced,
    from_numbers,
    kinematics,
    leader_reference,
    to_numbers,
    vessel_reference,
)
from formation_config.shapes import generate
from formation_config.steady import evaluation_order, steady_at
from swarm.wire.codec import REF_NUMBERS
from vessel.model.geometry import PointKinematics
from vessel.model.reference import leader_view, reference_point


def _formation(shape: str, count: int, circle: bool):
    doc = {"fleet": "r", "rate_hz": 20.0, **generate(shape, count, 3.0)}
    if circle:
        for leader in doc["leaders"]:
            leader.update({"trajectory": "circle", "yaw_rate_deg_s": 2.0})
            leader.pop("initial_speed_mps", None)
            leader.pop("ramp_s", None)
    return formation_from_mapping(doc, "r.toml")


def _down_the_graph(formation, t, wire=True):
    """Each vessel's reference from its leaders' alone, through the wire's numbers if `wire`."""
    refs = {x.id: leader_reference(x, t) for x in formation.leaders}
    points = {}
    for v in evaluation_order(formation):
        got = vessel_reference(v, refs)
        assert got is not None
        node, points[v.id] = got
        refs[v.id] = from_numbers(to_numbers(node)) if wire else node
    return refs, points


@pytest.mark.parametrize(("shape", "circle"), [("wedge", False), ("column", False), ("wedge", True),
                                               ("diamond", True)])
def test_references_down_the_graph_are_the_steady_formation(shape, circle):
    """Built vessel by vessel from the leaders' published numbers, every reference is the steady
    formation of the whole graph to the last bit (the same jets, the same operations)."""
    f = _formation(shape, 7, circle)
    t = 40.0
    refs, points = _down_the_graph(f, t)
    steady = steady_at(f, t)
    for v in f.vessels:
        k, s = kinematics(refs[v.id]), steady[v.id]
        assert (k.x, k.y) == s.cg and k.theta == s.heading and k.theta_dot == s.yaw_rate
        assert points[v.id] == s.point
        assert reference_point(k, v.settings.d_m) == pytest.approx(s.point, abs=1e-12)


def test_the_wire_carries_every_coefficient():
    assert NUMBERS == REF_NUMBERS == 15
    f = _formation("wedge", 5, True)
    node = _down_the_graph(f, 12.0, wire=False)[0]["F5"]
    assert to_numbers(from_numbers(to_numbers(node))) == to_numbers(node)


@pytest.mark.parametrize("age", [0.0, 0.05, 0.3])
def test_a_reference_carried_forward_by_its_age(age):
    """Shifted along its Taylor series, a reference of a turning wedge is the reference `age` later:
    to 1e-8 for the first follower (its order-4 jets are exact to O(age^5)); deeper nodes' jets are
    truncated (each level of the graph loses an order, padded with zeros), which costs F7 0.2 mrad at
    50 ms and 1.5 mm at 300 ms (limits 0.5 and 3 mm, and mrad)."""
    f = _formation("wedge", 7, True)
    then = _down_the_graph(f, 30.0)[0]
    later = _down_the_graph(f, 30.0 + age)[0]
    deep = 5e-4 if age <= 0.05 else 3e-3
    for vid, tol in (("F1", 1e-8), ("F4", deep), ("F7", deep)):
        a, b = kinematics(advanced(then[vid], age)), kinematics(later[vid])
        assert (a.x, a.y, a.theta) == pytest.approx((b.x, b.y, b.theta), abs=tol)
        assert (a.x_dot, a.y_dot) == pytest.approx((b.x_dot, b.y_dot), abs=10 * tol)  # one order less


def test_a_crabbing_leader_is_seen_at_its_reference():
    """A leader on its slot but crabbing 15 deg: its followers see the reference CG and heading (the
    steady formation), not the crabbed CG and hull heading."""
    ref = PointKinematics(10.0, 2.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    d = 2.0
    crab = math.radians(15.0)
    point = reference_point(ref, d)
    hull = PointKinematics(point[0] - d * math.cos(crab), point[1] - d * math.sin(crab), 0.48, 0.13, 0.0, 0.0, crab)
    seen = leader_view(hull, ref, d)
    assert (seen.x, seen.y, seen.theta) == pytest.approx((ref.x, ref.y, ref.theta), abs=1e-12)
    assert (seen.x_dot, seen.y_dot) == (ref.x_dot, ref.y_dot)
    assert leader_view(hull, None, d) is hull  # no reference yet: as measured
    off = PointKinematics(hull.x + 0.3, hull.y - 0.2, 0, 0, 0, 0, crab)  # 0.36 m off its slot
    moved = leader_view(off, ref, d)
    assert (moved.x - seen.x, moved.y - seen.y) == pytest.approx((0.3, -0.2), abs=1e-12)  # feedback


def test_numbers_are_finite_and_shaped():
    node = from_numbers(np.arange(NUMBERS, dtype=float))
    assert len(node.cg_x) == 5 and node.heading[0] == 10.0
