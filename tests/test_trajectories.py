"""Virtual-leader trajectories: exact kinematics, checked against finite differences of themselves."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from formation_config.trajectories import Circle, StraightLine, Waypoints, ZigZag, smoothstep7
from vessel.errors import InputError

H = 1e-5  # central differences: truncation ~H^2 |f'''| < 1e-9, rounding ~1e-16 * 100 m / H ~ 1e-9
FD_TOL = 2e-7

TRAJECTORIES = {
    "line": StraightLine(3.5, -0.75, 0.3, 0.5, initial_speed=0.2, ramp_s=5.0),
    "circle": Circle(3.5, 0.75, 0.0, 0.75, -0.1, lead_in_s=17.4, lead_in_speed=0.5),
    "zigzag": ZigZag(0.0, 0.0, 0.2, 0.5, math.radians(30.0), 8.0, 16.0),
    "waypoints": Waypoints([(0.0, 0.0), (30.0, 0.0), (30.0, 30.0), (0.0, 45.0)], 0.5,
                           math.radians(6.0)),
}


def _times(kind: str) -> np.ndarray:
    t = np.linspace(0.3, 200.0, 997)
    if kind == "circle":  # the lead-in ends with a step in speed and yaw rate (as in the paper)
        t = t[np.abs(t - 17.4) > 1e-3]
    return t


@pytest.mark.parametrize("kind", sorted(TRAJECTORIES))
def test_kinematics_agree_with_finite_differences(kind):
    traj = TRAJECTORIES[kind]
    t = _times(kind)
    before, now, after = traj.sample(t - H), traj.sample(t), traj.sample(t + H)

    def fd(field):
        return (getattr(after, field) - getattr(before, field)) / (2 * H)

    np.testing.assert_allclose(fd("x"), now.x_dot, atol=FD_TOL)
    np.testing.assert_allclose(fd("y"), now.y_dot, atol=FD_TOL)
    np.testing.assert_allclose(fd("x_dot"), now.x_ddot, atol=FD_TOL)
    np.testing.assert_allclose(fd("y_dot"), now.y_ddot, atol=FD_TOL)
    np.testing.assert_allclose(fd("theta"), now.r, atol=FD_TOL)
    np.testing.assert_allclose(fd("r"), now.r_dot, atol=FD_TOL)
    # Motion is tangent to the path: no lateral speed (v = 0), as the paper's leaders.
    np.testing.assert_allclose(np.arctan2(now.y_dot, now.x_dot), np.remainder(now.theta + math.pi,
                               2 * math.pi) - math.pi, atol=1e-9)


def test_line_is_eq_49_with_integrated_speed():
    traj = StraightLine(3.5, 0.75, 0.0, 0.5, initial_speed=0.2, ramp_s=5.0)
    t = np.linspace(0.0, 40.0, 81)
    s = traj.sample(t)
    speed = (1 - np.exp(-t / 5)) * (0.5 - 0.2) + 0.2  # eq 49, u(t)
    np.testing.assert_allclose(s.x_dot, speed, atol=1e-12)
    x_ref = [3.5 + quad(lambda tau: (1 - math.exp(-tau / 5)) * 0.3 + 0.2, 0, ti)[0] for ti in t]
    np.testing.assert_allclose(s.x, x_ref, atol=1e-9)
    np.testing.assert_allclose(s.y, 0.75)


def test_paper_circle_yaw_rate_and_concentric_circles():
    inner = Circle(3.5, -0.75, 0.0, 0.6, -0.1, lead_in_s=17.4, lead_in_speed=0.5)
    outer = Circle(3.5, 0.75, 0.0, 0.75, -0.1, lead_in_s=17.4, lead_in_speed=0.5)
    t = np.linspace(17.4, 80.0, 200)
    for traj, radius in ((inner, 6.0), (outer, 7.5)):
        s = traj.sample(t)
        np.testing.assert_allclose(s.r, -0.1, atol=1e-15)
        np.testing.assert_allclose(np.hypot(s.x - 12.2, s.y + 6.75), radius, atol=1e-9)
    first = inner.sample(np.array([17.4]))
    assert (first.x[0], first.y[0]) == pytest.approx((12.2, -0.75))


def test_zigzag_constant_speed_and_smooth_joins():
    traj = TRAJECTORIES["zigzag"]
    t = np.linspace(0.0, 300.0, 6001)
    s = traj.sample(t)
    np.testing.assert_allclose(s.speed, 0.5, atol=1e-12)
    assert np.ptp(s.theta) == pytest.approx(math.radians(60.0), abs=1e-9)
    # Joins between holds and turns (and between periods): r, r' and r'' continuous.
    joins = [4.0, 20.0, 28.0, 44.0, 48.0, 52.0]
    eps = 1e-7
    for join in joins:
        left, right = traj.sample(np.array([join - eps])), traj.sample(np.array([join + eps]))
        assert abs(left.r[0] - right.r[0]) < 1e-9
        assert abs(left.r_dot[0] - right.r_dot[0]) < 1e-6
        assert abs(left.x[0] - right.x[0]) < 1e-6


def test_zigzag_position_matches_adaptive_quadrature():
    traj = TRAJECTORIES["zigzag"]
    for t_end in (3.0, 11.0, 25.5, 61.0):
        x_ref = quad(lambda tau: float(traj.sample(np.array([tau])).x_dot[0]), 0.0, t_end,
                     limit=200, epsabs=1e-13)[0]
        assert float(traj.sample(np.array([t_end])).x[0]) == pytest.approx(x_ref, abs=1e-9)


def test_smoothstep_is_seventh_order():
    s = np.linspace(0.0, 1.0, 11)
    value, first, second = smoothstep7(s)
    assert value[0] == 0.0 and value[-1] == pytest.approx(1.0)
    assert first[0] == first[-1] == 0.0 and second[0] == pytest.approx(0.0)
    np.testing.assert_allclose(value + value[::-1], 1.0, atol=1e-12)  # antisymmetric about 1/2


def test_waypoints_cut_corners_symmetrically_and_hold_legs():
    traj = TRAJECTORIES["waypoints"]
    t = np.linspace(0.0, 400.0, 40001)
    s = traj.sample(t)
    np.testing.assert_allclose(s.speed, 0.5, atol=1e-12)
    assert np.max(np.abs(s.r)) <= math.radians(6.0) + 1e-9
    on_first_leg = (t < 40.0) & (s.x < 20.0)  # 0.5 m/s: the first 20 m of the first leg
    np.testing.assert_allclose(s.y[on_first_leg & (s.x > 0)], 0.0, atol=1e-9)
    # The turn at (30, 0) comes equally close to both legs' lines.
    corner = np.hypot(s.x - 30.0, s.y)
    k = int(np.argmin(corner))
    assert 0.5 < corner[k] < 10.0
    assert s.x[k] == pytest.approx(30.0 - s.y[k], abs=0.01)  # on the bisector x + y = 30


def test_waypoint_errors():
    with pytest.raises(InputError, match="apart"):
        Waypoints([(0, 0), (1, 0), (1, 1)], 0.5, math.radians(6))
    with pytest.raises(InputError, match="150"):
        Waypoints([(0, 0), (10, 0), (0, 0.1)], 0.5, math.radians(6))
    with pytest.raises(InputError, match="coincide"):
        Waypoints([(0, 0), (0, 0)], 0.5, math.radians(6))
