"""Formations that hold at every depth: each mechanism against an independent answer.

- the psi channel planned at the distance the follower is at (the planned lateral speed l psi');
- the observer's bounds in their own units;
- the hand-over from course keeping with noise on, for followers of vessels;
- rejoin: an l-l follower started on its mirror point, and a follower started ahead of its slot;
- references: the wedge under a side force keeps the shape the file describes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_config.fileformat import formation_from_mapping
from formation_config.instant import body_state
from formation_config.shapes import generate
from sim_harness.engine import MODES, RunSettings, run
from sim_harness.environment import EnvironmentSpec
from sim_harness.metrics import run_metrics
from tests.formations import base, formation
from vessel.control.base import Neutral
from vessel.control.modes import Mode
from vessel.control.observer import DisturbanceObserver
from vessel.control.smc import SlidingModeController, SlidingModeSettings
from vessel.control.table import PAPER
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics
from vessel.model.propulsion import ActuatorCommand

FORMATION_MODE = MODES.index(Mode.FORMATION)
REJOIN_MODE = MODES.index(Mode.REJOIN)


def test_the_psi_plan_keeps_the_lateral_speed_within_xi_from_a_far_entry(boat):
    """Entering at l = 11 m for a 3.16 m slot 90 deg round: the planned l(t) psi'(t) stays within xi
    all along the plan (it was 0.66 m/s against xi = 0.2 with the psi rate scaled by the target)."""
    xi = 0.2
    law = SlidingModeController(boat, SlidingModeSettings(planner_rate_mps=xi), "l-psi", (3.16, math.pi))
    leader = PointKinematics(0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0)
    follower = HullState(-2.0, 11.0 - 2.0 * 0.0, -math.pi / 2, 0.3, 0.0, 0.0)  # p about 11 m abeam
    law.enter(0.0, follower, (leader,))
    assert law.plan is not None
    lateral = [abs(law.plan.sample(t)[0][0] * law.plan.sample(t)[1][1]) for t in np.linspace(0.0, law.plan.end_s, 400)]
    assert max(lateral) <= xi * (1.0 + 1e-9)
    assert max(lateral) > 0.25 * xi  # and it is used, not planned needlessly slowly


def test_the_observer_bounds_each_component_in_its_own_unit(boat):
    obs = DisturbanceObserver(boat, time_constant_s=2.0)
    still = HullState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # Accelerations no thrust explains: 100 N of sway and 100 N m of yaw.
    est = obs.update(0.05, still, BodyAcceleration(0.0, 100.0 / boat.m22, 100.0 / boat.m33), ActuatorCommand(0.0, 0.0))
    assert est.sway_n == pytest.approx(30.0)
    assert est.yaw_nm == pytest.approx(30.0 * boat.lever_arm_m)  # 6.3 N m, not 30


def _column(count: int):
    return formation_from_mapping({"fleet": "c", "rate_hz": 20.0, **generate("column", count, 3.0)}, "c.toml")


def _entries(r) -> dict[str, float]:
    return {vid: float(s["t"][np.flatnonzero(s["mode"] == FORMATION_MODE)[0]]) for vid, s in r.series.items()}


def test_followers_of_vessels_hand_over_in_tune_with_noise_on():
    """Noise on: every follower of a 5-vessel column leaves course keeping because it is in tune,
    within seconds; with its reference built from its leader's measured state instead, a follower of
    a vessel seldom stays in tune for the 3 s it needs and waits for the 30 s time-out."""
    entries = _entries(run(_column(5), RunSettings(duration_s=40.0)))
    assert max(entries.values()) < 10.0, entries
    measured = _entries(run(_column(5), RunSettings(duration_s=40.0, references=False)))
    assert measured["F5"] >= 29.9, measured


def _side(s, f) -> np.ndarray:
    """F1's signed distance from the line L1 -> L2, positive on the file's side (right)."""
    q1 = np.array([(h.x, h.y) for h, _ in (body_state(f.leaders[0].trajectory, t) for t in s["t"])])
    q2 = np.array([(h.x, h.y) for h, _ in (body_state(f.leaders[1].trajectory, t) for t in s["t"])])
    e = q2 - q1
    return (e[:, 0] * (s["py"] - q1[:, 1]) - e[:, 1] * (s["px"] - q1[:, 0])) / np.hypot(e[:, 0], e[:, 1])


def test_an_l_l_follower_started_on_its_mirror_point_rejoins_on_its_side():
    """Started 3 m ahead of its slot, 1.5 m ahead of the line of its leaders, where both distances
    already hold: it goes to rejoin, comes back round behind the line, and flies formation only on the
    file's side, converging there."""
    f = formation(base())
    r = run(f, RunSettings(duration_s=150.0, initial_offset_m=(3.0, 0.0), initial_speed_mps=0.5))
    s = r.series["F1"]
    side = _side(s, f)
    assert side[0] < 0.0  # it did start on the mirror side
    assert (s["mode"] == REJOIN_MODE).any()
    in_formation = s["mode"] == FORMATION_MODE
    assert in_formation.any() and np.all(side[in_formation] > 0.0)
    assert s["error"][-1] < 0.1


def test_a_follower_ahead_of_its_slot_converges_without_stopping_its_propeller():
    """Started 4 m ahead of its slot behind one leader (1 m ahead of the leader itself): it comes
    round to the slot with thrust on; no stretch of formation with the propeller stopped lasts 2 s."""
    doc = base()
    doc["vessels"][0]["follow"] = {"scheme": "l-psi", "leader": "L1", "l_m": 3.0, "psi_deg": 180.0}
    r = run(formation(doc), RunSettings(duration_s=150.0, initial_offset_m=(4.0, 0.0), initial_speed_mps=0.5))
    m = run_metrics(r)["F1"]
    assert m["zero_thrust_formation_s"] < 2.0
    assert r.series["F1"]["error"][-1] < 0.1


def test_formation_without_thrust_gives_way_to_a_rejoin_that_keeps_steerage_way():
    """A formation controller that stops the propeller (here `Neutral` put in the table, as the
    sliding-mode law does when it asks for a force astern): after 1.5 s the stack goes to rejoin,
    whose manoeuvre keeps the propeller turning, and back; no such stretch of formation lasts 2 s."""
    doc = base()
    doc["vessels"][0]["follow"] = {"scheme": "l-psi", "leader": "L1", "l_m": 3.0, "psi_deg": 180.0}
    table = PAPER.with_entry(Mode.FORMATION, "l-psi", Neutral)
    r = run(formation(doc), RunSettings(duration_s=60.0, controller=table))
    s = r.series["F1"]
    m = run_metrics(r)["F1"]
    rejoin = s["mode"] == REJOIN_MODE
    assert rejoin.any() and np.mean(s["n_cmd"][rejoin]) > 10.0  # steerage way: the propeller turns
    assert 0.0 < m["zero_thrust_formation_s"] < 2.0


@pytest.mark.slow
def test_the_wedge_keeps_its_shape_under_a_side_force():
    """The 7-vessel wedge under 6 N from the East, noise on: every follower within 0.3 m of its slot
    in the steady formation (shape error), none saturated over 5 %, with references; taking the
    vessel leaders as measured instead, the tail is metres off its slot."""
    f = formation_from_mapping({"fleet": "w", "rate_hz": 20.0, **generate("wedge", 7, 3.0)}, "w.toml")
    env = EnvironmentSpec(6.0, 90.0)
    shaped = run_metrics(run(f, RunSettings(duration_s=150.0, environment=env)))
    measured = run_metrics(run(f, RunSettings(duration_s=150.0, environment=env, references=False)))
    assert max(m["shape_error_max_m"] for m in shaped.values()) < 0.30
    assert max(m["saturated_fraction"] for m in shaped.values()) <= 0.05
    assert max(m["shape_error_max_m"] for m in measured.values()) > 1.0


def _ticks(stack, start_s: float, seconds: float, behind_m: float):
    """The stack fed a boat `behind_m` behind its slot (3 m astern of a leader going North at
    0.5 m/s: the control point 2 m ahead of the CG), tick by tick; its reports."""
    from vessel.control.modes import Command

    reports = []
    for k in range(round(seconds / 0.05)):
        t = start_s + 0.05 * k
        leader = PointKinematics(0.5 * t + 5.0, 0.0, 0.5, 0.0, 0.0, 0.0)
        own = HullState(0.5 * t - behind_m, 0.0, 0.0, 0.5, 0.0, 0.0)
        reports.append(stack.tick(t, 0.05, own, BodyAcceleration(0.0, 0.0, 0.0), (leader,),
                                  Command.START if t == 0.0 else None))
    return reports


def test_a_boat_that_held_its_slot_and_falls_far_behind_rejoins_to_catch_up():
    """A follower that has held its slot, then 8 m behind it (more than `far_behind_m`), leaves
    formation for rejoin at once ("8.0 m behind its slot"), which catches up at up to its top speed
    rather than at the planner's 0.2 m/s; one that starts 8 m behind and has never held it enters
    formation through the planner, as the paper's start does."""
    from vessel.control.base import ControlContext
    from vessel.control.stack import ControlStack
    from vessel.model.params import paper_boat
    from vessel.model.relation import FollowSpec

    def stack() -> ControlStack:
        return ControlStack(ControlContext(paper_boat(), FollowSpec("l-psi", (3.0, math.pi))),
                            observer_time_constant_s=None, smoothing_time_constant_s=None)

    held = stack()
    before = _ticks(held, 0.0, 20.0, 0.0)
    assert before[-1].mode is Mode.FORMATION
    (first, *_) = _ticks(held, 20.0, 1.0, 8.0)
    assert first.mode is Mode.REJOIN
    assert first.reason == "8.0 m behind its slot: rejoin catches up at up to its top speed"
    fresh = stack()
    modes = [r.mode for r in _ticks(fresh, 0.0, 20.0, 8.0)]
    assert Mode.FORMATION in modes and Mode.REJOIN not in modes
