"""The filter of a follower's own rates (`vessel.control.smoothing`) against closed forms, and what it
does to a formation under a following force with sensor noise on."""

from __future__ import annotations

import math

import numpy as np

from formation_config.fileformat import formation_from_mapping
from formation_config.shapes import generate
from sim_harness.engine import RunSettings, run
from sim_harness.environment import EnvironmentSpec
from sim_harness.metrics import run_metrics
from vessel.control.smoothing import RateSmoother
from vessel.model.dynamics import BodyAcceleration, HullState

T = 0.05


def _truth(t: float) -> tuple[HullState, BodyAcceleration]:
    u, v, r = 0.5 + 0.1 * math.sin(0.7 * t), 0.05 * math.cos(1.3 * t), 0.2 * math.sin(0.4 * t)
    accel = BodyAcceleration(0.07 * math.cos(0.7 * t), -0.065 * math.sin(1.3 * t), 0.08 * math.cos(0.4 * t))
    return HullState(t, -t, 0.1 * t, u, v, r), accel


def test_true_rates_come_through_without_lag():
    """With exact rates and accelerations the filter gives the rates back: the error is the trapezoid
    rule's, O(T^3) a step (here under 1e-5), where a first-order low-pass of the same time constant
    would lag by about tau times the rate's derivative (0.2 s x 0.08 rad/s^2)."""
    smoother = RateSmoother(0.2)
    worst = 0.0
    for k in range(2000):
        state, accel = _truth(k * T)
        out = smoother.update(T, state, accel)
        assert (out.x, out.y, out.theta) == (state.x, state.y, state.theta)
        worst = max(worst, abs(out.u - state.u), abs(out.v - state.v), abs(out.r - state.r))
    assert worst < 1e-5


def test_white_rate_noise_is_cut_by_the_closed_form_factor():
    """Rate noise sigma comes out as sigma sqrt((1 - a) / (1 + a)), a = tau / (tau + T): a third at
    tau = 0.2 s and 20 Hz (within 5 % over 40 000 samples)."""
    rng = np.random.default_rng(3)
    smoother = RateSmoother(0.2)
    still = BodyAcceleration(0.0, 0.0, 0.0)
    sigma = 0.01
    out = [smoother.update(T, HullState(0.0, 0.0, 0.0, *(sigma * rng.standard_normal(3))), still)
           for _ in range(40_000)]
    a = 0.2 / (0.2 + T)
    expected = sigma * math.sqrt((1 - a) / (1 + a))
    for name in ("u", "v", "r"):
        got = float(np.std([getattr(s, name) for s in out[100:]]))
        assert abs(got / expected - 1.0) < 0.05, (name, got, expected)


def test_a_gap_in_the_samples_starts_again_from_the_measurement():
    smoother = RateSmoother(0.2)
    still = BodyAcceleration(0.0, 0.0, 0.0)
    first = HullState(0.0, 0.0, 0.0, 0.5, 0.0, 0.0)
    assert smoother.update(T, first, still) is first  # the first sample: nothing to filter with
    assert smoother.update(T, HullState(0.0, 0.0, 0.0, 0.7, 0.0, 0.0), still).u == 0.8 * 0.5 + 0.2 * 0.7
    later = HullState(0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
    assert smoother.update(2.0, later, still) is later  # 2 s without a sample
    assert smoother.update(0.0, later, still) is later  # a repeated time: no step to filter over


def test_a_following_force_no_longer_chatters_the_actuators():
    """The 7-vessel wedge with 6 N from astern and Table 2 noise: the thrust wanted is small, and with
    the measured rates the command flips between zero thrust and full rudder (4-5 % of the ticks
    saturated); with the filtered rates under 1 %, at the same tracking error."""
    f = formation_from_mapping({"fleet": "w", "rate_hz": 20.0, **generate("wedge", 7, 3.0)}, "w.toml")
    env = EnvironmentSpec(6.0, 180.0)
    filtered = run_metrics(run(f, RunSettings(duration_s=120.0, seed=2, environment=env)))
    measured = run_metrics(run(f, RunSettings(duration_s=120.0, seed=2, environment=env, smoothing=False)))
    assert max(m["saturated_fraction"] for m in filtered.values()) < 0.01
    assert min(m["saturated_fraction"] for m in measured.values()) > 0.03
    for vid, m in filtered.items():
        assert m["rms_error_m"] < 1.2 * measured[vid]["rms_error_m"] and m["rms_error_m"] < 0.02, vid
