"""The robustness sweep (`swarm sim sweep`) and the per-follower metrics it judges runs by."""

from __future__ import annotations

import math
import random
from dataclasses import replace

import numpy as np
import pytest

from formation_config.model import LPsi
from formation_config.steady import steady_at
from sim_harness.engine import CHANNELS, MODES, RunResult, RunSettings
from sim_harness.metrics import follower_metrics, longest_run, right_of_line, run_metrics
from sim_harness.scenarios import built_in
from vessel.control.modes import Mode
from vessel.model.geometry import PointKinematics
from vessel.model.relation import FollowSpec, desired_point

# ---------------------------------------------------------------- metrics on hand-built series

DT = 0.25
ENTRY = 5.0


def on_slot_series(duration: float = 60.0) -> tuple[RunResult, dict[str, np.ndarray]]:
    """paper-straight's F1 exactly on its steady slot (from `steady_at`, one instant at a time),
    course keeping until ENTRY, formation control after, propeller at 10 rev/s."""
    formation = built_in("paper-straight").formation
    t = np.arange(0.0, duration, DT)
    s = {c: np.zeros_like(t) for c in CHANNELS}
    s["t"] = t
    for k, tk in enumerate(t):
        place = steady_at(formation, float(tk))["F1"]
        s["px"][k], s["py"][k] = place.point
        s["x"][k], s["y"][k] = place.cg
    s["mode"] = np.where(t < ENTRY, MODES.index(Mode.INIT), MODES.index(Mode.FORMATION)).astype(float)
    s["n_cmd"] = np.full_like(t, 10.0)
    return RunResult(formation, RunSettings(), {"F1": s}, {}), s


def between(t: np.ndarray, a: float, b: float) -> np.ndarray:
    return (t >= a - 1e-9) & (t < b - 1e-9)


def test_on_the_steady_slot_the_shape_error_is_zero():
    result, _ = on_slot_series()
    m = run_metrics(result)["F1"]
    assert m["shape_error_rms_m"] < 1e-9 and m["shape_error_max_m"] < 1e-9
    assert m["wrong_side_s"] == 0.0 and m["zero_thrust_formation_s"] == 0.0
    assert m["min_separation_m"] is None  # a lone follower


def test_known_wrong_side_and_zero_thrust_intervals():
    result, s = on_slot_series()
    t = s["t"]
    # The leaders of paper-straight sit abreast (L1 West, L2 East) heading North, so the line from L1
    # to L2 points East and "right" is South of it: mirror the point North across that line.
    leader_x = 3.5 + 0.5 * t
    for a, b in ((2.0, 4.0), (40.0, 42.5)):  # the first before the entry: not counted
        mirror = between(t, a, b)
        s["px"][mirror] = 2.0 * leader_x[mirror] - s["px"][mirror]
    for a, b in ((0.5, 4.75), (20.0, 23.5), (30.0, 31.0)):  # the first in course keeping: not counted
        s["n_cmd"][between(t, a, b)] = 0.3
    m = follower_metrics(result, "F1")
    assert m["wrong_side_s"] == pytest.approx(2.5)
    assert m["zero_thrust_formation_s"] == pytest.approx(3.5)
    assert m["shape_error_max_m"] > 1.0  # the mirrored stretch lies in the window (from 35 s)


def test_wrong_side_is_none_for_l_psi():
    formation = built_in("paper-straight").formation
    vessel = formation.vessels[0]
    lpsi = replace(formation, vessels=(replace(vessel, follow=LPsi("L1", 1.6, math.pi)),))
    result, _ = on_slot_series(20.0)
    assert follower_metrics(replace(result, formation=lpsi), "F1")["wrong_side_s"] is None


def test_right_of_line_agrees_with_desired_point():
    # by hand: the line from (0, 0) to (0, 1) points East; (-1, 0.5) is South of it, to its right
    one = np.array([0.0, 0.0, 0.0, 1.0, -1.0, 0.5])
    assert right_of_line(*(np.array([v]) for v in one))[0] == pytest.approx(1.0)
    rng = random.Random(4)
    for _ in range(200):
        q1 = PointKinematics(rng.uniform(-5, 5), rng.uniform(-5, 5), 0.0, 0.0, 0.0, 0.0)
        q2 = PointKinematics(rng.uniform(-5, 5), rng.uniform(-5, 5), 0.0, 0.0, 0.0, 0.0)
        base = math.hypot(q2.x - q1.x, q2.y - q1.y)
        if base < 0.5:
            continue
        l13, l23 = base * rng.uniform(0.6, 1.5), base * rng.uniform(0.6, 1.5)
        for side, sign in (("right", 1.0), ("left", -1.0)):
            target = desired_point(FollowSpec("l-l", (l13, l23), side), (q1, q2))
            if target is None:
                continue
            (px, py), _ = target
            d = right_of_line(*(np.array([v]) for v in (q1.x, q1.y, q2.x, q2.y, px, py)))[0]
            assert sign * d > 0.0 or abs(d) < 1e-9


def test_longest_run():
    mask = np.array([1, 1, 0, 1, 1, 1, 0, 1], dtype=bool)
    assert longest_run(mask, np.full(8, 0.5)) == pytest.approx(1.5)
    assert longest_run(np.zeros(3, dtype=bool), np.ones(3)) == 0.0
