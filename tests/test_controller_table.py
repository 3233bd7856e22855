"""The controller seam: a controller is one module and one line in a table.

A station-keeping controller (`vessel.control.station`) is registered for formation mode in a
table of the test's own and flown in the in-process engine: after the hand-over the follower stays
near the point where it entered formation while its leaders sail away, which no controller of the
paper's table would do.
"""

from __future__ import annotations

import math

import numpy as np

from sim_harness.engine import RunSettings, run
from sim_harness.environment import EnvironmentSpec
from tests.formations import base, formation
from vessel.control.base import ControlContext, ControlInputs, Neutral
from vessel.control.failsafe import Failsafe
from vessel.control.modes import Command, Mode
from vessel.control.stack import ControlStack
from vessel.control.station import StationKeeper
from vessel.control.table import COURSE_KEEPING_ONLY, PAPER, TABLES
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics
from vessel.model.relation import FollowSpec

MODES = list(Mode)


def _held(table, doc):
    """How far F1's control point strays from where it entered formation, 3 N from the West, noise on."""
    result = run(formation(doc), RunSettings(duration_s=120.0, controller=table, environment=EnvironmentSpec(3.0)))
    s = result.series["F1"]
    formation_ticks = np.flatnonzero(s["mode"] == MODES.index(Mode.FORMATION))
    assert formation_ticks.size > 0
    entry = formation_ticks[0]
    assert np.all(s["mode"][entry:] == MODES.index(Mode.FORMATION))  # it stays in the mode
    return np.hypot(s["px"][entry:] - s["px"][entry], s["py"][entry:] - s["py"][entry]), s["error"][-1]


def test_a_registered_station_keeper_flies_in_the_in_process_engine():
    doc = base()
    doc["vessels"][0]["follow"] = {"scheme": "l-psi", "leader": "L1", "l_m": 2.0, "psi_deg": 180.0}
    # Without rejoin: holding station stops the propeller by design, which rejoin would treat as a
    # formation that cannot hold its slot.
    held, error = _held(PAPER.without(Mode.REJOIN).with_entry(Mode.FORMATION, "l-psi", StationKeeper), doc)
    # The side force pushes it out of the 1 m dead band again and again; it comes back each time.
    assert held.max() < 1.5 and error > 50.0  # held its station while the leader sailed on
    followed, error = _held(PAPER, doc)  # the same run with the paper's table follows the leader
    assert followed.max() > 50.0 and error < 0.1


def test_the_paper_table_and_course_keeping_only():
    assert PAPER.has(Mode.FORMATION, "l-psi") and PAPER.has(Mode.DEGRADED, "l-l")
    assert not PAPER.has(Mode.DEGRADED, "l-psi")  # one leader: nothing to fall back on
    assert not COURSE_KEEPING_ONLY.has(Mode.FORMATION, "l-l") and COURSE_KEEPING_ONLY.has(Mode.INIT, "l-l")
    assert TABLES["smc"] is PAPER and TABLES["pid"] is COURSE_KEEPING_ONLY
    assert PAPER.factory(Mode.IDLE, "l-l") is Neutral and PAPER.factory(Mode.MANUAL, "l-psi") is Neutral
    assert PAPER.factory(Mode.FAILSAFE, "l-l") is Failsafe and COURSE_KEEPING_ONLY.has(Mode.FAILSAFE, "l-psi")
    with_station = PAPER.with_entry(Mode.FORMATION, "l-psi", StationKeeper)
    assert with_station.factory(Mode.FORMATION, "l-psi") is StationKeeper
    assert PAPER.factory(Mode.FORMATION, "l-psi") is not StationKeeper  # the original is unchanged


def test_the_stack_never_enters_a_mode_its_table_has_no_controller_for(boat):
    stack = ControlStack(ControlContext(boat, FollowSpec("l-psi", (3.0, math.pi))), COURSE_KEEPING_ONLY,
                         observer_time_constant_s=None)
    modes = set()
    for k in range(800):  # 40 s, past the 30 s init time-out
        t = k * 0.05
        leader = PointKinematics(0.5 * t, 0.0, 0.5, 0.0, 0.0, 0.0)
        report = stack.tick(t, 0.05, HullState(0.5 * t - 3.0, 0.0, 0.0, 0.5, 0.0, 0.0), BodyAcceleration(0, 0, 0),
                            (leader,), Command.START if k == 0 else None)
        modes.add(report.mode)
    assert modes == {Mode.INIT}


def test_a_controller_gets_the_leaders_it_needs():
    inputs = ControlInputs(0.0, 0.05, HullState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), BodyAcceleration(0.0, 0.0, 0.0),
                           (PointKinematics(0, 0, 0, 0, 0, 0),) * 2, (True, False))
    assert len(inputs.usable) == 1
