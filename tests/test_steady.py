"""The steady formation: exact relations on straight lines, consistent derivatives on curves."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from formation_config.fileformat import load_formation
from formation_config.shapes import generate
from formation_config.steady import steady_at, steady_tracks
from tests.formations import base, formation, line_leader

EXAMPLES = Path(__file__).resolve().parents[1] / "formation_config" / "examples"


def test_ll_point_is_at_exact_distances_on_the_chosen_side():
    for side, sign in (("right", -1.0), ("left", 1.0)):
        doc = base()
        doc["vessels"][0]["follow"]["side"] = side
        for t in (0.0, 17.0, 60.0):
            s = steady_at(formation(doc), t)
            p, q1, q2 = s["F1"].point, s["L1"].cg, s["L2"].cg
            assert math.dist(p, q1) == pytest.approx(1.677, abs=1e-12)
            assert math.dist(p, q2) == pytest.approx(1.677, abs=1e-12)
            # Right of L1 -> L2 (pointing East) is South: behind the leaders.
            assert np.sign(p[0] - q1[0]) == sign


def test_lpsi_chain_holds_exact_l_and_psi():
    doc = {"fleet": "t", "rate_hz": 20.0, "leaders": [line_leader("L1", 0.0)],
           "vessels": [{"id": "F1", "follow": {"scheme": "l-psi", "leader": "L1", "l_m": 3.0,
                                               "psi_deg": 150.0}},
                       {"id": "F2", "follow": {"scheme": "l-psi", "leader": "F1", "l_m": 2.5,
                                               "psi_deg": -120.0}}]}
    s = steady_at(formation(doc), 12.0)
    for vid, lead, dist, psi in (("F1", "L1", 3.0, 150.0), ("F2", "F1", 2.5, -120.0)):
        p, q = s[vid].point, s[lead].cg
        assert math.dist(p, q) == pytest.approx(dist, abs=1e-12)
        bearing = math.atan2(p[1] - q[1], p[0] - q[0]) - s[lead].heading
        assert math.degrees(math.remainder(bearing, math.tau)) == pytest.approx(psi, abs=1e-9)
        assert s[vid].heading == pytest.approx(0.0, abs=1e-12)  # along the straight path
        assert s[vid].point_velocity == pytest.approx((0.5, 0.0), abs=1e-12)


def test_deep_column_stays_rigid():
    f = formation({"fleet": "t", "rate_hz": 20.0, **generate("column", 60, 3.0)})
    tracks = steady_tracks(f, np.linspace(0.0, 120.0, 241))
    last = tracks["F60"]
    np.testing.assert_allclose(last.heading, 0.0, atol=1e-9)
    # Rigid: the tail holds its place abeam to 1e-9 m (where the file's four decimals put it: F2
    # follows L1 at a rounded bearing, a few micrometres off the line, and F60 follows F2's chain).
    np.testing.assert_allclose(last.cg_y, last.cg_y[0], atol=1e-9)
    assert abs(last.cg_y[0]) < 1e-4
    np.testing.assert_allclose(last.point_speed, 0.5, atol=1e-9)


@pytest.mark.parametrize("name", ["paper-circle", "paper-zigzag"])
def test_derivatives_agree_with_finite_differences_on_curves(name):
    """The jets' velocity and acceleration against central differences of the sampled positions.

    Tolerance: h = 0.01 s gives truncation h^2/6 |p'''| < 1e-5; the jets truncate at the 4th
    derivative of a follower's heading, which is exact on circles and small on the zig-zag.
    """
    f = load_formation(f"{EXAMPLES}/{name}.toml")
    t = np.linspace(20.0, 70.0, 5001)
    h = t[1] - t[0]
    tr = steady_tracks(f, t)["F1"]
    inner = slice(2, -2)
    np.testing.assert_allclose(np.gradient(tr.point_x, h)[inner], tr.point_x_dot[inner], atol=1e-4)
    np.testing.assert_allclose(np.gradient(tr.point_y_dot, h)[inner], tr.point_y_ddot[inner], atol=1e-3)
    np.testing.assert_allclose(np.gradient(tr.heading, h)[inner], tr.yaw_rate[inner], atol=1e-4)


def test_circle_follower_turns_with_the_leaders():
    f = load_formation(f"{EXAMPLES}/paper-circle.toml")
    states = steady_at(f, 40.0)
    s = states["F1"]
    assert s.yaw_rate == pytest.approx(states["L1"].yaw_rate, abs=1e-12)
    assert s.yaw_rate == pytest.approx(-0.1, abs=1e-9)
    radius = math.dist(s.point, (12.2, -6.75))
    assert radius == pytest.approx(math.hypot(6.75, 1.5), abs=0.01)  # 1.5 m behind, mid-way
    assert s.speed == pytest.approx(0.1 * radius, abs=1e-6)


def test_not_realisable_samples_are_marked():
    doc = base()
    doc["vessels"][0]["follow"]["l_m"] = [0.5, 0.5]  # the leaders are 1.5 m apart
    s = steady_at(formation(doc), 0.0)
    assert not s["F1"].realisable
