"""Propulsion (eq 6-11) and the servo-card pulse maps (eq 1-2)."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vessel.model import pulse
from vessel.model.params import paper_boat
from vessel.model.propulsion import (
    forces_from_inputs,
    inputs_from_controller_input,
    inputs_from_force,
    limit_inputs,
    thrust_n,
)

BOAT = paper_boat()
LIMIT = BOAT.rudder_limit_rad


def test_thrust_and_wrench(boat):
    assert thrust_n(132.0, boat) == pytest.approx(22.06, abs=0.01)
    f = forces_from_inputs(90.0, math.radians(6.0), boat)
    t = boat.thrust_gain * 90.0**2
    assert (f.surge_n, f.sway_n, f.yaw_nm) == pytest.approx(
        (t * math.cos(math.radians(6)), t * math.sin(math.radians(6)),
         -0.21 * t * math.sin(math.radians(6))), rel=1e-12)


@given(st.floats(0.0, 132.0), st.floats(-LIMIT, LIMIT))
def test_inverse_after_forward_is_identity(n, alpha):
    f = forces_from_inputs(n, alpha, BOAT)
    cmd = inputs_from_force(f.surge_n, f.sway_n, BOAT)
    assert cmd.n_rps == pytest.approx(n, abs=1e-9)
    if n > 1e-3:
        assert cmd.alpha_rad == pytest.approx(alpha, abs=1e-9)
    assert not cmd.angle_saturated
    assert not cmd.speed_saturated or n == pytest.approx(132.0)


@given(st.floats(-60.0, 60.0), st.floats(-60.0, 60.0))
def test_limited_inverse_is_the_nearest_reachable_force(x, y):
    """Projection onto the reachable sector: no grid point of the sector is nearer."""
    cmd = inputs_from_force(x, y, BOAT)
    assert 0.0 <= cmd.n_rps <= BOAT.max_rps + 1e-12
    assert abs(cmd.alpha_rad) <= LIMIT + 1e-12
    got = forces_from_inputs(cmd.n_rps, cmd.alpha_rad, BOAT)
    best = math.hypot(got.surge_n - x, got.sway_n - y)
    t_max = BOAT.max_thrust_n
    for i in range(41):
        for j in range(41):
            t = t_max * i / 40
            a = -LIMIT + 2 * LIMIT * j / 40
            assert best <= math.hypot(t * math.cos(a) - x, t * math.sin(a) - y) + 1e-9
    inside = math.hypot(x, y) <= t_max and (x > 0 and abs(math.atan2(y, x)) <= LIMIT)
    assert cmd.saturated != inside or math.hypot(x, y) == 0


def test_backwards_request_stops_the_motor_and_says_so(boat):
    cmd = inputs_from_force(-5.0, 0.0, boat)
    assert cmd.n_rps == 0.0 and cmd.speed_saturated


def test_controller_input_scaling(boat):
    # u = [X, Y] / K_t; n|n| = |u| / (2 rho D^4).
    cmd = inputs_from_controller_input(10.0 / 0.13, 1.0 / 0.13, boat)
    assert cmd.n_rps**2 == pytest.approx(math.hypot(10.0, 1.0) / boat.thrust_gain, rel=1e-12)
    assert cmd.alpha_rad == pytest.approx(math.atan2(1.0, 10.0))


def test_limit_inputs_flags(boat):
    cmd = limit_inputs(150.0, -1.0, boat)
    assert cmd.n_rps == boat.max_rps and cmd.alpha_rad == -LIMIT and cmd.saturated
    assert not limit_inputs(50.0, 0.1, boat).saturated


def test_eq1_endpoints_and_monotone():
    assert pulse.esc_pulse_us(0.0, 132.0).value == pytest.approx(1528.0)
    assert pulse.esc_pulse_us(132.0, 132.0).value == pytest.approx(1239.61, abs=0.01)
    widths = [pulse.esc_pulse_us(n / 10, 132.0).value for n in range(1321)]
    assert all(b < a for a, b in itertools.pairwise(widths))


def test_eq2_values():
    assert pulse.servo_pulse_us(0.0, LIMIT).value == 1506.0
    assert pulse.servo_pulse_us(LIMIT, LIMIT).value == pytest.approx(1993.5)
    assert pulse.servo_pulse_us(-LIMIT, LIMIT).value == pytest.approx(1018.5)


@given(st.floats(0.0, 132.0))
def test_esc_inverse_after_forward(n):
    width = pulse.esc_pulse_us(n, 132.0)
    back = pulse.esc_speed_rps(width.value, 132.0)
    assert not width.clamped and not back.clamped
    assert back.value == pytest.approx(n, abs=1e-7)


@given(st.floats(-LIMIT, LIMIT))
def test_servo_inverse_after_forward(alpha):
    width = pulse.servo_pulse_us(alpha, LIMIT)
    back = pulse.servo_angle_rad(width.value, LIMIT)
    assert not back.clamped and back.value == pytest.approx(alpha, abs=1e-12)


def test_out_of_range_clamps_and_says_so():
    high = pulse.esc_pulse_us(150.0, 132.0)
    assert high.clamped and high.value == pulse.esc_pulse_us(132.0, 132.0).value
    assert "clamped" in high.describe("propeller speed", "rev/s")
    assert pulse.esc_pulse_us(-3.0, 132.0).value == 1528.0
    assert pulse.esc_speed_rps(1600.0, 132.0).clamped
    assert pulse.esc_speed_rps(1600.0, 132.0).value == 0.0
    assert pulse.esc_speed_rps(1000.0, 132.0).value == pytest.approx(132.0)
    wide = pulse.servo_pulse_us(math.radians(45), LIMIT)
    assert wide.clamped and wide.value == pytest.approx(1993.5)
    assert pulse.servo_angle_rad(2500.0, LIMIT).value == pytest.approx(LIMIT)
    assert not pulse.servo_pulse_us(0.1, LIMIT).clamped
    with pytest.raises(ValueError):
        pulse.servo_pulse_us(math.nan, LIMIT)
