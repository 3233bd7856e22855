"""Controllers of `vessel`: planner, gain bound, sliding mode, course keeping, observer, modes."""

from __future__ import annotations

import math
import random
from dataclasses import replace

import numpy as np
import pytest

from vessel.control.gains import corner_gains, corners, gain_bound, output_rows, worst_corner
from vessel.control.modes import Command, Mode, ModeConfig, ModeInputs, ModeState, next_state
from vessel.control.observer import instantaneous_disturbance
from vessel.control.pid import CourseKeeping, CourseReference
from vessel.control.planner import plan
from vessel.control.smc import sat
from vessel.model.dynamics import BodyAcceleration, BodyForces, HullState, body_acceleration, rk4_step
from vessel.model.geometry import PointKinematics
from vessel.model.io_models import ll_model
from vessel.model.params import paper_boat
from vessel.model.propulsion import forces_from_inputs

BOAT = paper_boat()


# --- planner (eq 27-28) -------------------------------------------------------------------------


def test_planner_closed_form_solves_eq_27():
    """Against the paper's route: invert the 6 x 6 system of eq 27 with the corrected right side."""
    seg = plan(2.0, 5.0, 1.5, max_rate=0.2)
    t0, t1 = seg.t0, seg.t0 + seg.duration_s

    def rows(t):
        return [[t**5, t**4, t**3, t**2, t, 1], [5 * t**4, 4 * t**3, 3 * t**2, 2 * t, 1, 0],
                [20 * t**3, 12 * t**2, 6 * t, 2, 0, 0]]

    coeffs = np.linalg.solve(np.array(rows(t0) + rows(t1)), [5.0, 0, 0, 1.5, 0, 0])
    for t in np.linspace(t0, t1, 23):
        expected = np.array(rows(t)) @ coeffs
        assert seg.sample(t) == pytest.approx(tuple(expected), abs=1e-7)
    # Eq 28: the peak rate is the limit, at mid-way.
    rates = [abs(seg.sample(t)[1]) for t in np.linspace(t0, t1, 2001)]
    assert max(rates) == pytest.approx(0.2, rel=1e-6)
    assert seg.sample(t0 - 1.0) == (5.0, 0.0, 0.0) and seg.sample(t1 + 1.0) == (1.5, 0.0, 0.0)


# --- gains (eq 45-47) ----------------------------------------------------------------------------


def _geometry(rng):
    f = HullState(0, 0, rng.uniform(-0.6, 0.6), rng.uniform(0.2, 0.8), rng.uniform(-0.2, 0.2),
                  rng.uniform(-0.2, 0.2))
    q1 = PointKinematics(rng.uniform(2.5, 4), rng.uniform(-1.5, -0.5), 0.5, 0, rng.uniform(-0.1, 0.1),
                         rng.uniform(-0.1, 0.1))
    q2 = PointKinematics(rng.uniform(2.5, 4), rng.uniform(0.5, 1.5), 0.5, 0, rng.uniform(-0.1, 0.1),
                         rng.uniform(-0.1, 0.1))
    return f, q1, q2


def test_sliding_condition_holds_inside_the_box_where_b_bhat_inv_is_near_diagonal():
    """Independent check of eq 45: with the true hull anywhere in the box (not only at corners),
    a disturbance within the design maximum and s outside the boundary layer, the true model's
    s' obeys s s' <= -eta |s|. With m33 known to 10 % this holds in every sample; with the paper's
    +-96 % it does not always (ERRATA: the bound is rigorous only near diagonal b b_hat^-1)."""
    nominal = replace(BOAT, uncertainty=replace(BOAT.uncertainty, m33=0.10))
    u = nominal.uncertainty
    rng = random.Random(5)
    eta, phi = 1.4, 0.2
    for _ in range(1500):
        f, q1, q2 = _geometry(rng)
        true = nominal.scaled(**{k: 1 + rng.uniform(-1, 1) * getattr(u, k) for k in
                                 ("m22", "m33", "d11", "d22", "d33", "thrust_coefficient")})
        w = BodyForces(rng.uniform(-3.5, 3.5), rng.uniform(-3.5, 3.5), 0.0)
        hat = ll_model(f, q1, q2, nominal, 2.0)
        real = ll_model(f, q1, q2, true, 2.0, w)
        s = tuple(rng.choice((-1, 1)) * rng.uniform(0.25, 1.0) for _ in range(2))
        sr_dot = (rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3))
        q = (sr_dot[0] - hat.f[0], sr_dot[1] - hat.f[1])
        gamma = (hat.bearing[0] - f.theta, hat.bearing[1] - f.theta)
        k = gain_bound(nominal, f, output_rows(gamma, 2.0, None), q, (3.5, 3.5, 0.0), (eta, eta)).k
        r = (q[0] - k[0] * sat(s[0], phi), q[1] - k[1] * sat(s[1], phi))
        (b11, b12), (b21, b22) = hat.b
        u1 = (b22 * r[0] - b12 * r[1]) / hat.det_b
        u2 = (-b21 * r[0] + b11 * r[1]) / hat.det_b
        accel = real.output_acceleration(u1, u2)
        for i in range(2):
            s_dot = accel[i] - sr_dot[i]
            assert s[i] * s_dot <= -eta * abs(s[i]) + 1e-9


def test_corners_bound_the_whole_box():
    """The eq 45 expression is largest at a corner: a 5-point grid per parameter finds no more."""
    rng = random.Random(2)
    f, q1, q2 = _geometry(rng)
    hat = ll_model(f, q1, q2, BOAT, 2.0)
    rows = output_rows((hat.bearing[0] - f.theta, hat.bearing[1] - f.theta), 2.0, None)
    q = (0.1, -0.2)
    bound = gain_bound(BOAT, f, rows, q, (3.5, 3.5, 0.0), (1.4, 1.4)).k
    assert len(corners(BOAT).m22) == 64
    u = BOAT.uncertainty
    names = ("m22", "m33", "d11", "d22", "d33", "thrust_coefficient")
    worst = [0.0, 0.0]
    for level in np.linspace(-1, 1, 5):
        for name in names:
            grid = replace(BOAT, uncertainty=replace(
                u, **{n: (abs(level) * getattr(u, n) if n == name else getattr(u, n)) for n in names}))
            k1, k2 = corner_gains(grid, f, rows, q, (3.5, 3.5, 0.0), (1.4, 1.4))
            worst = [max(worst[0], float(k1.max())), max(worst[1], float(k2.max()))]
    assert worst[0] <= bound[0] + 1e-9 and worst[1] <= bound[1] + 1e-9


def test_worst_corner_is_the_sluggish_weak_hull():
    signs = corners(BOAT).signs[worst_corner(BOAT, 2.0)]
    assert list(signs) == [-1, 1, -1, -1, -1, -1]  # m22-, m33+, d11-, d22-, d33-, K_t-


# --- course keeping (eq 29-34) -------------------------------------------------------------------


def test_feedforward_is_the_steady_state_of_the_model():
    """Eq 31-34 (corrected): at the reference's steady state the model's accelerations vanish."""
    pid = CourseKeeping(BOAT)
    for u_d, r_d in ((0.5, 0.0), (0.7, -0.1), (0.4, 0.08)):
        # The steady sway speed of a turn with N = -L Y: solve the sway and yaw rows for (v, Y).
        a = np.array([[-BOAT.d22, 1.0], [(BOAT.m11 - BOAT.m22) * u_d, -BOAT.lever_arm_m]])
        rhs = np.array([BOAT.m11 * u_d * r_d, BOAT.d33 * r_d])
        v, _ = np.linalg.solve(a, rhs)
        state = HullState(0, 0, 0, u_d, float(v), r_d)
        n2, alpha = pid.feedforward(state, CourseReference(u_d, 0.0, 0.0, r_d))
        acc = body_acceleration(state, forces_from_inputs(math.sqrt(n2), alpha, BOAT), BOAT)
        assert (acc.u_dot, acc.v_dot, acc.r_dot) == pytest.approx((0, 0, 0), abs=1e-9)


def test_course_keeping_brings_speed_and_heading_in_tune():
    pid = CourseKeeping(BOAT)
    state = HullState(0, 0, 0.4, 0.1, 0.0, 0.0)
    ref = CourseReference(0.5, 0.0, 0.0, 0.0)
    tau = BodyForces()
    for _ in range(400):  # 20 s at 20 Hz
        acc = body_acceleration(state, tau, BOAT)
        cmd = pid.step(0.05, state, acc.u_dot, ref)
        tau = forces_from_inputs(cmd.n_rps, cmd.alpha_rad, BOAT)
        for _ in range(5):
            state = rk4_step(state, tau, BOAT, 0.01)
    assert state.u == pytest.approx(0.5, abs=0.01)
    assert state.theta == pytest.approx(0.0, abs=math.radians(0.5))


def test_anti_windup_keeps_integrators_bounded():
    pid = CourseKeeping(BOAT)
    stuck = HullState(0, 0, 1.0, 0.0, 0.0, 0.0)  # far off heading, not moving: both saturate
    for _ in range(10_000):
        pid.step(0.05, stuck, 0.0, CourseReference(2.0, 0.0, 0.0, 0.0))
    assert abs(pid.integral_u) * pid.gains.ki_thrust <= BOAT.max_thrust_n + 1e-9
    assert abs(pid.integral_theta) * pid.gains.ki_alpha <= BOAT.rudder_limit_rad + 1e-9


# --- observer (eq 50 generalised) --------------------------------------------------------------------


def test_observer_recovers_the_disturbance_exactly_with_the_true_model():
    state = HullState(0, 0, 0.2, 0.5, 0.1, 0.05)
    tau = forces_from_inputs(90.0, 0.1, BOAT)
    w = BodyForces(-1.0, 4.2, 0.3)
    acc = body_acceleration(state, tau, BOAT, w)
    est = instantaneous_disturbance(state, acc, tau, BOAT)
    assert (est.surge_n, est.sway_n, est.yaw_nm) == pytest.approx((-1.0, 4.2, 0.3), abs=1e-12)
    # Eq 50 is its steady sway row: v' = 0, r = 0.
    steady = HullState(0, 0, 0, 0.5, 0.2, 0.0)
    tau = forces_from_inputs(90.0, math.radians(6), BOAT)
    est = instantaneous_disturbance(steady, BodyAcceleration(0.0, 0.0, 0.0), tau, BOAT)
    assert est.sway_n == pytest.approx(BOAT.d22 * 0.2 - tau.sway_n, abs=1e-12)


# --- modes ------------------------------------------------------------------------------------------


def step(state, t=1.0, nav=True, fresh=(True, True), geometry=True, converged=False, manual=False,
         command=None, config=ModeConfig()):
    return next_state(state, ModeInputs(t, nav, fresh, geometry, converged, manual, command), config)


def test_start_init_formation():
    s = step(ModeState(), command=Command.START)
    assert s.mode is Mode.INIT and s.running
    assert step(s, t=2.0).mode is Mode.INIT  # not yet in tune
    assert step(s, t=2.0, converged=True).mode is Mode.FORMATION
    assert step(s, t=31.5).mode is Mode.FORMATION  # init timeout (30 s)
    assert step(s, t=2.0, converged=True, fresh=(True, False)).mode is Mode.INIT  # needs all
    assert step(s, t=2.0, converged=True, geometry=False).mode is Mode.INIT
    assert step(s, t=40.0, config=ModeConfig(formation_enabled=False)).mode is Mode.INIT


def test_degraded_and_back():
    s = step(step(ModeState(), command=Command.START), converged=True)
    degraded = step(s, fresh=(True, False))
    assert degraded.mode is Mode.DEGRADED
    assert step(degraded).mode is Mode.FORMATION
    assert step(degraded, fresh=(False, False)).mode is Mode.FAILSAFE
    assert step(s, fresh=(True, False), config=ModeConfig(degraded_allowed=False)).mode is Mode.FAILSAFE
    single = step(step(ModeState(), fresh=(True,), command=Command.START), fresh=(True,), converged=True)
    assert single.mode is Mode.FORMATION
    assert step(single, fresh=(False,)).mode is Mode.FAILSAFE  # l-psi has no fallback


def test_failsafe_causes_and_recovery():
    s = step(step(ModeState(), command=Command.START), converged=True)
    assert step(s, nav=False).mode is Mode.FAILSAFE
    assert step(s, geometry=False).mode is Mode.FAILSAFE
    lost = step(s, fresh=(False, False))
    assert lost.mode is Mode.FAILSAFE
    assert step(lost).mode is Mode.INIT  # leaders back: through course keeping again
    assert step(step(ModeState(), command=Command.START), nav=False).mode is Mode.FAILSAFE


def test_commands_hold_stop_abort():
    s = step(step(ModeState(), command=Command.START), converged=True)
    held = step(s, command=Command.HOLD)
    assert held.mode is Mode.INIT and held.held
    assert step(held, converged=True).mode is Mode.INIT  # hold keeps course keeping
    assert step(held, command=Command.START).mode is Mode.INIT
    assert step(step(held, command=Command.START), converged=True).mode is Mode.FORMATION
    stopped = step(s, command=Command.STOP)
    assert stopped.mode is Mode.IDLE and not stopped.running
    assert step(stopped, converged=True).mode is Mode.IDLE
    aborted = step(s, command=Command.ABORT)
    assert aborted.mode is Mode.FAILSAFE and aborted.latched
    assert step(aborted).mode is Mode.FAILSAFE  # latched: leaders and navigation do not lift it
    assert step(aborted, command=Command.START).mode is Mode.INIT
    assert step(ModeState(), command=Command.HOLD).mode is Mode.IDLE  # nothing to hold


def test_manual_switch():
    s = step(step(ModeState(), command=Command.START), converged=True)
    manual = step(s, manual=True)
    assert manual.mode is Mode.MANUAL
    assert step(manual, manual=True, fresh=(False, False)).mode is Mode.MANUAL  # radio rules
    assert step(manual).mode is Mode.INIT  # back to computer: re-seed through init
    idle_manual = step(ModeState(), manual=True)
    assert step(idle_manual).mode is Mode.IDLE
