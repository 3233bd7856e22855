"""The 3-DOF hull model (eq 3-5, corrected) against closed forms and a second integrator."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vessel.model.dynamics import (
    NO_FORCE,
    BodyForces,
    HullState,
    body_acceleration,
    body_rhs,
    global_acceleration,
    global_to_body_acceleration,
    rk4_step,
)
from vessel.model.propulsion import forces_from_inputs


def integrate(state, tau, params, dt, steps, disturbance=NO_FORCE):
    for _ in range(steps):
        state = rk4_step(state, tau, params, dt, disturbance)
    return state


def test_zero_input_decays_to_rest(boat):
    state = HullState(1.0, -2.0, 0.3, 0.8, -0.3, 0.5)
    final = integrate(state, BodyForces(), boat, 0.01, 3000)  # 30 s, >> m11/d11 = 0.38 s
    assert max(abs(final.u), abs(final.v), abs(final.r)) < 1e-9
    # Energy-like check: the speed never grows without input.
    speeds = []
    s = state
    for _ in range(200):
        s = rk4_step(s, BodyForces(), boat, 0.01)
        speeds.append(math.hypot(s.u, s.v))
    assert all(b <= a + 1e-12 for a, b in itertools.pairwise(speeds))


def test_constant_thrust_settles_at_x_over_d11(boat):
    surge = 10.0
    final = integrate(HullState(0, 0, 0, 0, 0, 0), BodyForces(surge, 0, 0), boat, 0.01, 2000)
    assert final.u == pytest.approx(surge / boat.d11, rel=1e-9)
    assert final.v == pytest.approx(0.0, abs=1e-12) and final.r == pytest.approx(0.0, abs=1e-12)


def test_surge_transient_matches_closed_form(boat):
    # m11 u' = -d11 u + X  =>  u(t) = X/d11 (1 - exp(-t d11/m11)), x(t) its integral.
    surge, t_end = 8.0, 1.5
    tau_s = boat.m11 / boat.d11
    final = integrate(HullState(0, 0, 0, 0, 0, 0), BodyForces(surge, 0, 0), boat, 1e-3, 1500)
    u_exact = surge / boat.d11 * (1 - math.exp(-t_end / tau_s))
    x_exact = surge / boat.d11 * (t_end - tau_s * (1 - math.exp(-t_end / tau_s)))
    assert final.u == pytest.approx(u_exact, abs=1e-12)
    assert final.x == pytest.approx(x_exact, abs=1e-12)


def test_disturbance_is_an_input(boat):
    # A steady side force alone: v settles where d22 v = w_v, with the Munk moment turning the
    # boat only once it moves forward; with u = 0 it stays at r = 0.
    w = BodyForces(0.0, 4.2, 0.0)
    final = integrate(HullState(0, 0, 0, 0, 0, 0), BodyForces(), boat, 0.01, 2000, w)
    assert final.v == pytest.approx(4.2 / boat.d22, rel=1e-9)
    assert final.r == pytest.approx(0.0, abs=1e-12)


def _inputs(t):
    n = 70.0 + 30.0 * math.sin(0.4 * t)
    alpha = 0.35 * math.sin(0.7 * t + 0.3)
    return n, alpha


def test_body_and_global_forms_agree(boat):
    """Eq 5 integrated in global coordinates matches eq 3 integrated in body coordinates."""

    def body(t, z):
        tau = forces_from_inputs(*_inputs(t), boat)
        return body_rhs(HullState(*z), tau, boat, BodyForces(0.5, -1.0, 0.05))

    def glob(t, z):
        _x, _y, th, xd, yd, thd = z
        tau = forces_from_inputs(*_inputs(t), boat)
        acc = global_acceleration(th, xd, yd, thd, tau, boat, BodyForces(0.5, -1.0, 0.05))
        return [xd, yd, thd, *acc]

    s0 = HullState(0.0, 0.0, 0.4, 0.3, 0.05, 0.1)
    g0 = [0.0, 0.0, 0.4,
          s0.u * math.cos(s0.theta) - s0.v * math.sin(s0.theta),
          s0.u * math.sin(s0.theta) + s0.v * math.cos(s0.theta), s0.r]
    times = np.linspace(0, 30, 61)
    kw = dict(method="DOP853", rtol=1e-11, atol=1e-12, t_eval=times)
    zb = solve_ivp(body, (0, 30), [s0.x, s0.y, s0.theta, s0.u, s0.v, s0.r], **kw).y
    zg = solve_ivp(glob, (0, 30), g0, **kw).y
    np.testing.assert_allclose(zb[:3], zg[:3], atol=1e-7)  # positions and heading
    u_g = np.cos(zg[2]) * zg[3] + np.sin(zg[2]) * zg[4]
    v_g = -np.sin(zg[2]) * zg[3] + np.cos(zg[2]) * zg[4]
    np.testing.assert_allclose(zb[3], u_g, atol=1e-8)
    np.testing.assert_allclose(zb[4], v_g, atol=1e-8)


def test_global_acceleration_round_trip(boat):
    s = HullState(0, 0, 1.1, 0.6, -0.1, 0.2)
    tau = forces_from_inputs(100.0, 0.2, boat)
    xd = s.u * math.cos(s.theta) - s.v * math.sin(s.theta)
    yd = s.u * math.sin(s.theta) + s.v * math.cos(s.theta)
    acc = global_to_body_acceleration(s.theta, s.u, s.v, s.r,
                                      *global_acceleration(s.theta, xd, yd, s.r, tau, boat))
    ref = body_acceleration(s, tau, boat)
    assert (acc.u_dot, acc.v_dot, acc.r_dot) == pytest.approx((ref.u_dot, ref.v_dot, ref.r_dot),
                                                             abs=1e-12)


def test_rk4_is_fourth_order(boat):
    """Halving the step divides the global error by about 16 (2^4), against a tight reference."""
    s0 = HullState(0.0, 0.0, 0.0, 0.2, 0.0, 0.0)
    tau = forces_from_inputs(110.0, 0.3, boat)
    t_end = 4.0

    def rhs(t, z):
        return body_rhs(HullState(*z), tau, boat)

    ref = solve_ivp(rhs, (0, t_end), [0, 0, 0, 0.2, 0, 0], method="DOP853",
                    rtol=1e-13, atol=1e-14).y[:, -1]
    errors = []
    for steps in (40, 80, 160):
        s = integrate(s0, tau, boat, t_end / steps, steps)
        errors.append(np.max(np.abs(np.array([s.x, s.y, s.theta, s.u, s.v, s.r]) - ref)))
    orders = [math.log2(errors[k] / errors[k + 1]) for k in range(2)]
    assert all(3.7 < q < 4.3 for q in orders), orders
