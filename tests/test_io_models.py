"""l-l and l-psi input-output models against finite differences of integrated hulls.

Three hulls (two leaders, one follower) are integrated together with smooth, random inputs by a
high-order integrator with dense output. The outputs l (and psi) are then computed from positions
alone and differentiated by central differences; the models' y' and f + w + b u must match.

Tolerance: central differences with h = 1e-3 s have truncation error h^2/12 |y''''| (< 1e-6 for
these motions) and round-off about 1e-16 |y| / h^2 (< 1e-8); the integrator is held to 1e-12.
We allow 2e-5 in m/s^2 (rad/s^2 for psi), far below the 1.4 m/s^2 error of the printed B term.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vessel.model.dynamics import BodyForces, HullState, body_acceleration, body_rhs
from vessel.model.geometry import control_point, leader_kinematics
from vessel.model.io_models import det_b_ll, det_b_lpsi, ll_model, lpsi_model
from vessel.model.propulsion import forces_from_inputs

D = 2.0  # control-point distance of the paper's tests [m]
H = 1e-3
TOL = 2e-5


def smooth_inputs(rng: random.Random):
    """n(t) [rev/s] and alpha(t) [rad] as random sums of sinusoids."""
    terms = [(rng.uniform(0.1, 0.8), rng.uniform(0, 6.3)) for _ in range(3)]
    base = rng.uniform(60, 100)

    def inputs(t: float) -> tuple[float, float]:
        n = base + sum(15 * math.sin(w * t + ph) for w, ph in terms)
        alpha = 0.4 * math.sin(terms[0][0] * 1.3 * t + terms[1][1]) * math.cos(terms[2][0] * t)
        return n, alpha

    return inputs


def make_run(params, seed: int, disturbance: BodyForces):
    rng = random.Random(seed)
    inputs = [smooth_inputs(rng) for _ in range(3)]
    starts = [
        HullState(6.0, -1.0, 0.1, 0.5, 0.0, 0.0),
        HullState(6.0, 1.5, -0.1, 0.5, 0.0, 0.0),
        HullState(0.0, rng.uniform(-1, 1), rng.uniform(-0.3, 0.3), 0.4, 0.0, 0.0),
    ]
    dists = [BodyForces(), BodyForces(), disturbance]

    def rhs(t, z):
        out = []
        for k in range(3):
            tau = forces_from_inputs(*inputs[k](t), params)
            out.extend(body_rhs(HullState(*z[6 * k:6 * k + 6]), tau, params, dists[k]))
        return out

    z0 = [v for s in starts for v in (s.x, s.y, s.theta, s.u, s.v, s.r)]
    sol = solve_ivp(rhs, (0.0, 20.0), z0, method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True)

    def hulls(t):
        z = sol.sol(t)
        return [HullState(*z[6 * k:6 * k + 6]) for k in range(3)]

    def kin(t, k):
        s = hulls(t)[k]
        acc = body_acceleration(s, forces_from_inputs(*inputs[k](t), params), params, dists[k])
        return leader_kinematics(s, acc)

    return hulls, kin, inputs


def outputs(hulls, scheme: str):
    l1, l2, f = hulls
    px, py = control_point(f, D)
    dist1 = math.hypot(px - l1.x, py - l1.y)
    if scheme == "ll":
        return np.array([dist1, math.hypot(px - l2.x, py - l2.y)])
    return np.array([dist1, math.atan2(py - l1.y, px - l1.x) - l1.theta])


def check(params, scheme: str, seed: int, disturbance: BodyForces):
    hulls, kin, inputs = make_run(params, seed, disturbance)
    worst = 0.0
    for t in np.linspace(2.0, 18.0, 17):
        ym, y0, yp = (outputs(hulls(t + k * H), scheme) for k in (-1, 0, 1))
        if scheme == "lpsi":  # unwrap the angle across the stencil
            ym[1] = y0[1] + math.remainder(ym[1] - y0[1], math.tau)
            yp[1] = y0[1] + math.remainder(yp[1] - y0[1], math.tau)
        rate_fd = (yp - ym) / (2 * H)
        accel_fd = (yp - 2 * y0 + ym) / (H * H)
        follower = hulls(t)[2]
        if scheme == "ll":
            model = ll_model(follower, kin(t, 0), kin(t, 1), params, D, disturbance)
        else:
            model = lpsi_model(follower, kin(t, 0), params, D, disturbance)
        tau = forces_from_inputs(*inputs[2](t), params)
        k_t = params.thrust_coefficient
        accel = model.output_acceleration(tau.surge_n / k_t, tau.sway_n / k_t)
        np.testing.assert_allclose(model.y, y0 if scheme == "ll" else
                                   [y0[0], math.remainder(y0[1], math.tau)], atol=1e-12)
        np.testing.assert_allclose(model.y_dot, rate_fd, atol=1e-6)
        np.testing.assert_allclose(accel, accel_fd, atol=TOL)
        worst = max(worst, float(np.max(np.abs(np.array(accel) - accel_fd))))
    return worst


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_ll_model_matches_finite_differences(boat, seed):
    check(boat, "ll", seed, BodyForces())


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_lpsi_model_matches_finite_differences(boat, seed):
    check(boat, "lpsi", seed, BodyForces())


@pytest.mark.parametrize("scheme", ["ll", "lpsi"])
def test_disturbance_term_matches_finite_differences(boat, scheme):
    """With a side force on the follower, w = T R_z^-1 m^-1 w_l closes the balance."""
    check(boat, scheme, 7, BodyForces(1.0, -4.2, 0.3))


def test_printed_b_term_is_wrong(boat):
    """The paper's B row (x'' sin a + y'' cos a) fails the same check: the test can fail."""
    hulls, kin, inputs = make_run(boat, 1, BodyForces())
    t = 10.0
    y = [outputs(hulls(t + k * H), "ll") for k in (-1, 0, 1)]
    accel_fd = (y[2] - 2 * y[1] + y[0]) / (H * H)
    leader = kin(t, 0)
    model = ll_model(hulls(t)[2], leader, kin(t, 1), boat, D)
    tau = forces_from_inputs(*inputs[2](t), boat)
    a1 = model.bearing[0]
    correct = leader.x_ddot * math.cos(a1) + leader.y_ddot * math.sin(a1)
    printed = leader.x_ddot * math.sin(a1) + leader.y_ddot * math.cos(a1)
    accel = model.output_acceleration(tau.surge_n / 0.13, tau.sway_n / 0.13)[0]
    assert abs(accel - accel_fd[0]) < TOL
    assert abs(correct - printed) > 0.01  # the leader accelerates enough to tell them apart
    assert abs(accel + correct - printed - accel_fd[0]) > 500 * TOL


def test_det_b_matches_closed_forms(boat):
    rng = random.Random(11)
    zero = leader_kinematics(HullState(0, 0, 0, 0, 0, 0), body_acceleration(
        HullState(0, 0, 0, 0, 0, 0), BodyForces(), boat))
    for _ in range(50):
        f = HullState(rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3, 3),
                      rng.uniform(0, 1), rng.uniform(-0.2, 0.2), rng.uniform(-0.3, 0.3))
        d = rng.uniform(0.5, 3.0)
        q1 = type(zero)(rng.uniform(8, 12), rng.uniform(-3, 3), 0.5, 0, 0, 0, 0.2)
        q2 = type(zero)(rng.uniform(8, 12), rng.uniform(4, 8), 0.5, 0, 0, 0, 0.2)
        m = ll_model(f, q1, q2, boat, d)
        assert m.det_b == pytest.approx(det_b_ll(boat, d, *m.bearing), rel=1e-10, abs=1e-15)
        m1 = lpsi_model(f, q1, boat, d)
        assert m1.det_b == pytest.approx(det_b_lpsi(boat, d, m1.y[0]), rel=1e-10)


def test_det_b_vanishes_at_singular_d_and_collinear_leaders(boat):
    kin0 = leader_kinematics(HullState(0, 0, 0, 0, 0, 0),
                             body_acceleration(HullState(0, 0, 0, 0, 0, 0), BodyForces(), boat))
    follower = HullState(0.0, 0.0, 0.0, 0.5, 0.0, 0.0)
    q1 = type(kin0)(5.0, -0.75, 0.5, 0, 0, 0)
    q2 = type(kin0)(5.0, 0.75, 0.5, 0, 0, 0)
    typical = abs(ll_model(follower, q1, q2, boat, 2.0).det_b)
    d_s = boat.m33 / (boat.lever_arm_m * boat.m22)
    assert abs(ll_model(follower, q1, q2, boat, d_s).det_b) < 1e-12 * typical
    assert abs(lpsi_model(follower, q1, boat, d_s).det_b) < 1e-12 * typical
    # Collinear: p = (2, 0) and both leaders on the x axis (same side, and either side).
    for a, b in [((5.0, 0.0), (9.0, 0.0)), ((5.0, 0.0), (-3.0, 0.0))]:
        c1 = type(kin0)(*a, 0.5, 0, 0, 0)
        c2 = type(kin0)(*b, 0.5, 0, 0, 0)
        assert abs(ll_model(follower, c1, c2, boat, 2.0).det_b) < 1e-12 * typical
    # l-psi has no geometric singularity.
    assert abs(lpsi_model(follower, type(kin0)(5.0, 0.0, 0.5, 0, 0, 0), boat, 2.0).det_b) > 0.1 * typical
