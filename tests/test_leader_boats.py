"""Leader boats: a `[[leaders]]` entry with `boat = true` is a vessel of the paper's hull flying its
plan (its CG on the plan's point), the plan a virtual leader of its own; followers take it as they
take a virtual leader, and the checks and the traffic rule count it as a boat. The paper's set-up
with two leader boats flies F1 within 0.01 m rms of the virtual-leader run, in lockstep processes
as in-process (bit for bit)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_config.errors import FormationFileError
from formation_config.fileformat import load_formation, parse_formation, plan_of
from formation_config.model import LPsi
from sim_harness.engine import RunSettings, run
from swarm.core.traffic import TrafficRule
from tests.zenoh_helpers import ROOT, assert_series_equal
from vessel.model.dynamics import HullState

EXAMPLES = ROOT / "formation_config" / "examples"
BOATS = EXAMPLES / "paper-straight-boats.toml"


def test_a_leader_boat_is_a_vessel_on_its_plan_and_a_boat_to_the_rule():
    f = load_formation(BOATS)
    assert [x.id for x in f.leaders] == ["L1_plan", "L2_plan"] and plan_of("L1") == "L1_plan"
    assert [v.id for v in f.vessels] == ["L1", "L2", "F1"]
    l1 = f.vessel("L1")
    assert isinstance(l1.follow, LPsi) and l1.follow.leader == "L1_plan"
    assert l1.follow.l_m == l1.settings.d_m and l1.follow.psi_rad == 0.0  # its CG on the plan's point
    assert f.vessel("F1").follow.leaders == ("L1", "L2")
    # A leader boat is a boat to the traffic rule: F1 closing on L1 is named (a virtual leader is not).
    t = 10.0
    near = {"L1": (t, HullState(0.0, 0.0, 0.0, 0.3, 0.0, 0.0)), "F1": (t, HullState(-0.9, 0.0, 0.0, 0.6, 0.0, 0.0))}
    assert {(a.give_way, a.stand_on) for a in TrafficRule(f).advise(near, None, {"L1": "formation", "F1": "init"})} \
        == {("F1", "L1")}


def test_a_leader_boat_takes_vessel_keys_and_a_plain_leader_refuses_them():
    text = BOATS.read_text()
    f = parse_formation(text.replace('id = "L2"\nboat = true', 'id = "L2"\nboat = true\nd_m = 2.5'), "b.toml", EXAMPLES)
    assert f.vessel("L2").settings.d_m == 2.5 and f.vessel("L2").follow.l_m == 2.5
    with pytest.raises(FormationFileError, match=r"boat.*must be true or false"):
        parse_formation(text.replace('id = "L2"\nboat = true', 'id = "L2"\nboat = "yes"'), "b.toml", EXAMPLES)
    with pytest.raises(FormationFileError, match="d_m"):
        parse_formation(text.replace('id = "L2"\nboat = true', 'id = "L2"\nd_m = 2.5'), "b.toml", EXAMPLES)


def test_two_leader_boats_fly_f1_within_a_centimetre_of_the_virtual_leaders_run():
    virtual = run(load_formation(EXAMPLES / "paper-straight.toml"), RunSettings(duration_s=90.0))
    boats = run(load_formation(BOATS), RunSettings(duration_s=90.0))
    a, b = virtual.series["F1"], boats.series["F1"]
    after = a["t"] >= 30.0  # the boats start 1 m behind their plans, as every vessel does
    gap = np.hypot(a["x"][after] - b["x"][after], a["y"][after] - b["y"][after])
    assert math.sqrt(float(np.mean(gap**2))) < 0.01, float(np.max(gap))
    for boat in ("L1", "L2"):
        error = boats.series[boat]["error"][after]
        assert math.sqrt(float(np.mean(error**2))) < 0.02, boat  # each boat on its plan


def test_leader_boats_in_lockstep_processes_equal_the_in_process_engine(lockstep_fleet):
    fleet = lockstep_fleet(BOATS, duration_s=20.0)
    reference = run(load_formation(BOATS), RunSettings(duration_s=20.0))
    assert_series_equal(fleet.folder / "series.npz", reference)
