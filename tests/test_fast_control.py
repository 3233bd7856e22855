"""The control path's fast forms against the forms they replace, to the bit (issue 17).

Each rewrite of the per-tick path keeps the same floating-point operations in the same order; these
tests hold each to the straightforward form it replaced (written out here as it was), on random
inputs. Whole runs are held to the tree before them in docs/performance.md, and lockstep to the
in-process engine by tests/test_processes.py.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
import random

import numpy as np
import pytest

from formation_config import instant
from formation_config.references import formation_references, to_numbers
from sim_harness.environment import Environment, EnvironmentSpec
from sim_harness.plant import NormalStream
from sim_harness.scenarios import built_in
from swarm.core.leaders import seen_leader, seen_reference
from vessel.control.base import ControlContext, ControlOutput
from vessel.control.gains import corner_gains, corners, output_rows
from vessel.control.observer import DisturbanceObserver, instantaneous_disturbance
from vessel.control.stack import _limited
from vessel.model.dynamics import BodyAcceleration, BodyForces, HullState
from vessel.model.params import paper_boat
from vessel.model.propulsion import ActuatorCommand, forces_from_inputs, limit_inputs
from vessel.model.relation import FollowSpec
from vessel.values import quick_init

BOAT = paper_boat()


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype=np.float64).tobytes()


def _corner_gains_before(params, state, rows, q, max_disturbance, eta):
    """`corner_gains` as it was, one output's row at a time."""
    c = corners(params)
    u, v, r = state.u, state.v, state.r
    lever, p = params.lever_arm_m, params
    nominal = np.array([(p.m22 * v * r - p.d11 * u) / p.m11 - v * r, (-p.m11 * u * r - p.d22 * v) / p.m22 + u * r,
                        ((p.m11 - p.m22) * u * v - p.d33 * r) / p.m33])
    acc = np.stack([(c.m22 * v * r - c.d11 * u) / c.m11 - v * r, (-c.m11 * u * r - c.d22 * v) / c.m22 + u * r,
                    ((c.m11 - c.m22) * u * v - c.d33 * r) / c.m33])
    df = np.abs(rows @ (acc - nominal[:, None]))
    wu, wv, wr = (abs(x) for x in max_disturbance)
    dw = (np.abs(rows[:, 0:1]) * (wu / c.m11) + np.abs(rows[:, 1:2]) * (wv / c.m22)
          + np.abs(rows[:, 2:3]) * (wr / c.m33))
    kc = c.thrust_coefficient
    b11, b21 = rows[0, 0] * kc / c.m11, rows[1, 0] * kc / c.m11
    b12 = kc * (rows[0, 1] / c.m22 - rows[0, 2] * lever / c.m33)
    b22 = kc * (rows[1, 1] / c.m22 - rows[1, 2] * lever / c.m33)
    k_t = p.thrust_coefficient
    h11, h21 = rows[0, 0] * k_t / p.m11, rows[1, 0] * k_t / p.m11
    h12 = rows[0, 1] * k_t / p.m22 - rows[0, 2] * lever * k_t / p.m33
    h22 = rows[1, 1] * k_t / p.m22 - rows[1, 2] * lever * k_t / p.m33
    det_hat = h11 * h22 - h12 * h21
    i11, i12, i21, i22 = h22 / det_hat, -h12 / det_hat, -h21 / det_hat, h11 / det_hat
    d11, d12 = b11 * i11 + b12 * i21, b11 * i12 + b12 * i22
    d21, d22 = b21 * i11 + b22 * i21, b21 * i12 + b22 * i22
    det_d = d11 * d22 - d12 * d21
    safe = np.where(np.abs(det_d) > 1e-12, det_d, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(safe != 0.0, 1.0 / np.where(safe != 0.0, safe, 1.0), np.inf)
    e11, e12, e21, e22 = (np.abs(x * inv) for x in (d22, -d12, -d21, d11))
    m1 = np.abs((1.0 - d11) * q[0] - d12 * q[1])
    m2 = np.abs(-d21 * q[0] + (1.0 - d22) * q[1])
    t1, t2 = df[0] + dw[0] + m1 + eta[0], df[1] + dw[1] + m2 + eta[1]
    return e11 * t1 + e12 * t2, e21 * t1 + e22 * t2


def test_the_gain_bound_is_the_one_output_at_a_time_form():
    rng = random.Random(17)
    for k in range(300):
        state = HullState(0.0, 0.0, rng.uniform(-3, 3), rng.uniform(-0.2, 1.5), rng.uniform(-0.3, 0.3),
                          rng.uniform(-0.5, 0.5))
        gamma = (rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi))
        rows = output_rows(gamma, 0.3, None if k % 2 else (rng.uniform(0.5, 12.0),) * 2)
        q = (rng.uniform(-2, 2), rng.uniform(-2, 2))
        args = (BOAT, state, rows, q, (3.5, 3.5, rng.choice((0.0, 1.0))), (1.4, rng.uniform(0.1, 2.0)))
        got, want = corner_gains(*args), _corner_gains_before(*args)
        assert got is not None
        assert _bits(got[0]) == _bits(want[0]) and _bits(got[1]) == _bits(want[1])


def test_the_observer_is_the_residual_of_eq_3_filtered():
    rng = random.Random(3)
    fast = DisturbanceObserver(BOAT, 2.0)
    estimate, primed = BodyForces(), False
    for k in range(400):
        dt = 0.05 if k % 50 else rng.choice((0.05, 0.1, 0.02))
        state = HullState(0.0, 0.0, 0.0, rng.uniform(0, 1.5), rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5))
        accel = BodyAcceleration(rng.gauss(0, 0.3), rng.gauss(0, 0.3), rng.gauss(0, 0.5))
        applied = ActuatorCommand(rng.uniform(0, 132), rng.uniform(-0.6, 0.6))
        raw = instantaneous_disturbance(state, accel, forces_from_inputs(applied.n_rps, applied.alpha_rad, BOAT), BOAT)
        a = 1.0 if not primed else 1.0 - math.exp(-dt / 2.0)
        primed = True
        lim, lim_nm = 30.0, 30.0 * BOAT.lever_arm_m
        estimate = BodyForces(min(max(estimate.surge_n + a * (raw.surge_n - estimate.surge_n), -lim), lim),
                              min(max(estimate.sway_n + a * (raw.sway_n - estimate.sway_n), -lim), lim),
                              min(max(estimate.yaw_nm + a * (raw.yaw_nm - estimate.yaw_nm), -lim_nm), lim_nm))
        assert fast.update(dt, state, accel, applied) == estimate


def test_a_command_inside_the_limits_is_kept_and_one_outside_is_limited():
    context = ControlContext(BOAT, FollowSpec("l-psi", (3.0, 0.5)))
    rng = random.Random(5)
    for _ in range(500):
        cmd = ActuatorCommand(rng.uniform(-20, 160), rng.uniform(-1.2, 1.2), rng.random() < 0.2)
        out = _limited(ControlOutput(cmd), context)
        lim = limit_inputs(cmd.n_rps, cmd.alpha_rad, BOAT)
        assert (out.command.n_rps, out.command.alpha_rad) == (lim.n_rps, lim.alpha_rad)
        assert out.command.speed_saturated == (cmd.speed_saturated or lim.speed_saturated)
        assert out.command.angle_saturated == (cmd.angle_saturated or lim.angle_saturated)


def test_gust_noise_drawn_in_batches_is_the_stream_drawn_one_at_a_time():
    spec = EnvironmentSpec(disturbance_n=4.2)
    env = Environment(spec, np.random.default_rng([1, 2, 0]))
    rng = np.random.default_rng([1, 2, 0])
    rng.uniform(0.0, 2.0 * math.pi, size=len(spec.wave_periods_s))  # the wave phases come first
    gust = 0.0
    for k in range(1000):  # past several batches, the step changing now and then
        dt = 0.01 if k % 300 else 0.02
        a = math.exp(-dt / spec.gust_time_s)
        sigma = spec.gust_fraction * spec.disturbance_n
        gust = a * gust + sigma * math.sqrt(1.0 - a * a) * float(rng.standard_normal())
        env.advance(dt)
        assert env.gust == gust


def test_navigation_noise_drawn_in_batches_is_the_stream_drawn_a_measurement_at_a_time():
    ahead, one_by_one = NormalStream(np.random.default_rng([4, 5, 2]), batch=20), np.random.default_rng([4, 5, 2])
    for k in range(200):  # 9 a measurement against batches of 20: every way a batch can end
        n = 9 if k % 7 else 1
        got = ahead.take(n) if n > 1 else [ahead.next()]
        assert got == one_by_one.standard_normal(n).tolist()


def test_a_reference_seen_as_it_is_is_the_reference_seen_through_its_numbers():
    f = built_in("paper-circle").formation
    refs, _ = formation_references(f, 23.4)
    state, accel = HullState(3.0, -1.0, 0.4, 0.9, 0.05, 0.02), BodyAcceleration(0.01, -0.02, 0.003)
    for ref in refs.values():
        for age in (0.0, 0.07):
            assert seen_reference(state, accel, ref, age, 0.3, 0.6) == seen_leader(state, accel, to_numbers(ref),
                                                                                  age, 0.3, 0.6)


@dataclasses.dataclass(frozen=True, slots=True)
class _Plain:
    x: float
    y: float = 2.0
    z: tuple[float, ...] = dataclasses.field(default_factory=tuple)


@quick_init
@dataclasses.dataclass(frozen=True, slots=True)
class _Quick:
    x: float
    y: float = 2.0
    z: tuple[float, ...] = dataclasses.field(default_factory=tuple)


def test_a_quick_init_value_behaves_as_its_dataclass():
    for args, kwargs in (((1.0,), {}), ((1.0, 3.0), {}), ((1.0,), {"z": (4.0,)}), ((), {"x": 5.0, "y": 6.0})):
        plain, quick = _Plain(*args, **kwargs), _Quick(*args, **kwargs)
        assert dataclasses.astuple(plain) == dataclasses.astuple(quick)
        assert repr(quick) == repr(plain).replace("_Plain", "_Quick") and hash(quick) == hash(_Quick(*args, **kwargs))
        assert pickle.loads(pickle.dumps(quick)) == quick
        assert dataclasses.replace(quick, y=9.0) == _Quick(quick.x, 9.0, quick.z)
    with pytest.raises(dataclasses.FrozenInstanceError):
        _Quick(1.0).x = 2.0  # type: ignore[misc]
    for bad_args, bad_kwargs in (((), {}), ((1.0, 2.0, (), 4.0), {}), ((1.0,), {"w": 1.0})):
        with pytest.raises(TypeError):
            _Quick(*bad_args, **bad_kwargs)
    with pytest.raises(TypeError, match="frozen dataclasses with slots"):
        quick_init(dataclasses.dataclass(type("Mutable", (), {"__annotations__": {"a": int}})))


def test_the_order_3_bearing_jet_is_the_general_one():
    """`instant.atan2` on four coefficients, written out, against the general path of products,
    difference, quotient and integral (signed zeros and tiny values included)."""
    rng = random.Random(11)

    def general(y, x):
        xs, ys = instant.padded(x, 2), instant.padded(y, 2)
        rate = instant.div(instant.sub(instant.mul(xs, instant.derivative(y)), instant.mul(ys, instant.derivative(x))),
                           instant.add(instant.mul(xs, xs), instant.mul(ys, ys)))
        return instant.integral(rate, math.atan2(y[0], x[0]))

    def coefficient():
        return rng.choice((rng.gauss(0, 1), rng.gauss(0, 1e-3), rng.gauss(0, 50), 0.0, -0.0))

    for _ in range(3000):
        x = (rng.gauss(0, 5), *(coefficient() for _ in range(3)))
        y = tuple(coefficient() for _ in range(4))
        assert repr(instant.atan2(y, x)) == repr(general(y, x))


def test_jets_of_five_written_out_are_the_general_loops():
    """add, sub, scale, derivative, div and sqrt of `formation_config.instant` on five coefficients
    against their general forms (as they were before the written-out paths)."""
    rng = random.Random(12)

    def coefficient():
        return rng.choice((rng.gauss(0, 1), rng.gauss(0, 1e-3), rng.gauss(0, 1e6), 0.0, -0.0))

    def div(a, b):
        q = []
        for n in range(len(a)):
            s = 0.0
            for j in range(1, n + 1):
                s += b[j] * q[n - j]
            q.append((a[n] - s) / b[0])
        return tuple(q)

    def sqrt(a):
        s = [math.sqrt(a[0])]
        for n in range(1, len(a)):
            acc = 0.0
            for j in range(1, n):
                acc += s[j] * s[n - j]
            s.append((a[n] - acc) / (2.0 * s[0]))
        return tuple(s)

    for _ in range(3000):
        a, b, k = tuple(coefficient() for _ in range(5)), (rng.uniform(0.1, 9.0), *(coefficient() for _ in range(4))), \
            coefficient()
        pairs = ((instant.add(a, b), tuple(x + y for x, y in zip(a, b, strict=True))),
                 (instant.sub(a, b), tuple(x + -y for x, y in zip(a, b, strict=True))),
                 (instant.scale(a, k), tuple(x * k for x in a)),
                 (instant.derivative(a), tuple(x * j for x, j in zip(a[1:], (1.0, 2.0, 3.0, 4.0), strict=True))),
                 (instant.div(a, b), div(a, b)), (instant.sqrt(b), sqrt(b)))
        for fast, general in pairs:
            assert repr(fast) == repr(general)
