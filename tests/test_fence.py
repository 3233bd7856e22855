"""The geofence: its geometry, its place in the formation file, the check of the plan against it,
and a boat that stops following before its predicted position or its slot breaks the margin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_config.checks import check_formation
from formation_config.errors import FormationFileError
from formation_config.fileformat import formation_from_mapping
from sim_harness.engine import MODES, RunSettings, run
from sim_harness.environment import EnvironmentSpec, Event
from swarm.cli import main
from vessel.control.modes import Mode
from vessel.model.fence import Fence, clearance, predicted_breach, slot_breach
from vessel.model.params import paper_boat

SQUARE = ((0.0, 0.0), (0.0, 10.0), (10.0, 10.0), (10.0, 0.0))
LEADERS = [{"id": f"L{k}", "trajectory": "line", "start": {"x_m": 3.5, "y_m": y}, "speed_mps": 0.5}
           for k, y in ((1, -0.75), (2, 0.75))]
F1 = {"id": "F1", "follow": {"scheme": "l-l", "leaders": ["L1", "L2"], "l_m": [1.677, 1.677], "side": "right"}}


def _straight(fence: dict[str, object] | None = None, **top: object) -> dict[str, object]:
    doc: dict[str, object] = {"fleet": "s", "rate_hz": 20.0, "leaders": LEADERS, "vessels": [F1], **top}
    if fence is not None:
        doc["fence"] = fence
    return doc


def test_clearance_is_the_signed_distance_to_the_boundary():
    fence = Fence(SQUARE, 2.0)
    assert clearance(fence, 5.0, 5.0) == pytest.approx(5.0)
    assert clearance(fence, 1.0, 5.0) == pytest.approx(1.0)
    assert clearance(fence, -3.0, 5.0) == pytest.approx(-3.0)
    assert clearance(fence, 13.0, 14.0) == pytest.approx(-5.0)  # outside, off a corner: 3-4-5
    assert predicted_breach(fence, 5.0, 5.0, 0.0, 0.0) == ""
    assert predicted_breach(fence, 5.0, 5.0, 0.5, 0.0) == ""  # (7.5, 5) in 5 s: 2.5 m inside
    assert predicted_breach(fence, 5.0, 5.0, 1.0, 0.0) == "fence: 0.00 m inside it in 5 s (margin 2 m)"
    assert predicted_breach(fence, 1.0, 5.0, 0.0, 0.0).startswith("fence: 1.00 m inside it now")
    assert slot_breach(fence, 11.0, 5.0) == "fence: its slot is 1.00 m outside it (margin 2 m)"
    with pytest.raises(ValueError, match="at least 3 corners"):
        Fence(SQUARE[:2])
    with pytest.raises(ValueError, match="must not cross"):
        Fence(((0.0, 0.0), (10.0, 10.0), (0.0, 10.0), (10.0, 0.0)))


def test_the_file_takes_corners_in_metres_or_in_latitude_and_longitude():
    f = formation_from_mapping(_straight({"points": [list(p) for p in SQUARE], "margin_m": 1.5}), "f.toml")
    assert f.fence == Fence(SQUARE, 1.5) and f.vessel("F1").settings.fence == f.fence
    origin = {"lat": 47.0, "lon": 8.0}
    north = 47.0 + 100.0 / 111_000.0  # about 100 m North
    east = 8.0 + 100.0 / (111_000.0 * math.cos(math.radians(47.0)))  # about 100 m East
    geo = formation_from_mapping(_straight({"latlon": [[47.0, 8.0], [47.0, east], [north, east], [north, 8.0]]},
                                           origin=origin), "f.toml").fence
    assert geo is not None and geo.margin_m == 2.0
    assert geo.points[0] == pytest.approx((0.0, 0.0), abs=1e-6)
    assert geo.points[2] == pytest.approx((100.0, 100.0), abs=0.5)


@pytest.mark.parametrize(("fence", "words"), [
    ({"latlon": [[47.0, 8.0], [47.0, 8.1], [47.1, 8.1]]}, "needs the file's [origin]"),
    ({"margin_m": 2.0}, "needs one of points"),
    ({"points": [[0, 0], [0, 1]], "latlon": [[0, 0]]}, "needs one of points"),
    ({"points": [[0, 0], [0, "a"], [1, 1]]}, "list of [number, number] pairs"),
    ({"points": [[0, 0], [10, 10], [0, 10], [10, 0]]}, "edges must not cross"),
    ({"points": [[0, 0], [0, 10], [10, 10]], "margin_m": -1}, "fence.margin_m"),
    ({"points": [[0, 0], [0, 10], [10, 10]], "gap": 1}, "fence.gap"),
])
def test_a_bad_fence_is_one_sentence_naming_its_key(fence, words):
    with pytest.raises(FormationFileError) as info:
        formation_from_mapping(_straight(fence), "f.toml")
    assert words in str(info.value), str(info.value)


def _breaches(doc: dict[str, object]) -> list[str]:
    return [f.message for f in check_formation(formation_from_mapping(doc, "f.toml")) if f.code == "fence.breach"]


def test_check_refuses_a_plan_that_comes_within_the_margin_naming_leg_time_and_distance(tmp_path, capsys):
    aside = {"points": [[-20.0, -30.0], [-20.0, 20.0], [200.0, 20.0], [200.0, -30.0]], "margin_m": 2.0}
    assert _breaches(_straight(aside)) == []  # 20 m to the side of the leaders' path: clear
    across = {"points": [[-20.0, -30.0], [-20.0, 20.0], [40.0, 20.0], [40.0, -30.0]], "margin_m": 2.0}
    found = _breaches(_straight(across))
    assert len(found) == 3, found  # both leaders' paths and F1's hull
    assert found[0].startswith("L1's path on its line is 1.75 m inside the fence at t = 69.5 s")
    assert "(margin 2 m)" in found[0] and found[2].startswith("F1's hull in its slot is")
    waypoints = [{"id": "L1", "trajectory": "waypoints", "points": [[0.0, 0.0], [30.0, 0.0], [30.0, 30.0]],
                  "speed_mps": 0.5}, {**LEADERS[1], "start": {"x_m": 0.0, "y_m": 1.5}}]
    leg = _breaches({**_straight(aside), "leaders": waypoints})
    assert leg and leg[0].startswith("L1's path on leg 2 (waypoint 2 to 3)"), leg
    path = tmp_path / "across.toml"
    path.write_text('fleet = "s"\nrate_hz = 20.0\n[fence]\npoints = [[-20.0, -30.0], [-20.0, 20.0], [40.0, 20.0], '
                    '[40.0, -30.0]]\n' + "".join(
                        f'[[leaders]]\nid = "{x["id"]}"\ntrajectory = "line"\nspeed_mps = 0.5\n'
                        f'start = {{ x_m = 3.5, y_m = {x["start"]["y_m"]} }}\n' for x in LEADERS)  # type: ignore[index]
                    + '[[vessels]]\nid = "F1"\nfollow = { scheme = "l-l", leaders = ["L1", "L2"], '
                    'l_m = [1.677, 1.677], side = "right" }\n')
    assert main(["formation", "check", str(path)]) == 1
    assert "fence.breach" in capsys.readouterr().out


def test_the_stack_fails_safe_on_the_tick_its_predicted_position_breaks_the_margin():
    """A follower in formation heading North at 0.5 m/s for a fence 40 m ahead (margin 2 m), its
    states given tick by tick: formation until the tick on which its CG 5 s ahead is inside the
    margin (x > 35.5 m), failsafe (reason `fence: ...`) from that tick on."""
    from vessel.control.base import ControlContext
    from vessel.control.modes import Command
    from vessel.control.stack import ControlStack
    from vessel.model.dynamics import BodyAcceleration, HullState
    from vessel.model.geometry import PointKinematics
    from vessel.model.relation import FollowSpec

    fence = Fence(((-20.0, -30.0), (-20.0, 20.0), (40.0, 20.0), (40.0, -30.0)), 2.0)
    stack = ControlStack(ControlContext(paper_boat(), FollowSpec("l-psi", (3.0, math.pi)), fence=fence),
                         observer_time_constant_s=None, smoothing_time_constant_s=None)
    still = BodyAcceleration(0.0, 0.0, 0.0)
    modes, first = [], None
    for k in range(1600):
        t = 0.05 * k
        x = 0.5 * t
        leader = PointKinematics(x + 5.0, 0.0, 0.5, 0.0, 0.0, 0.0)  # its slot 3 m behind: 2 m ahead of the CG
        tel = stack.tick(t, 0.05, HullState(x, 0.0, 0.0, 0.5, 0.0, 0.0), still, (leader,),
                         Command.START if k == 0 else None)
        modes.append(tel.mode)
        if first is None and tel.mode is Mode.FAILSAFE:
            first = (x, tel.reason)
    assert Mode.FORMATION in modes and first is not None
    x, reason = first
    assert 35.5 < x <= 35.5 + 0.025 + 1e-9, x  # the first tick past the bound (0.025 m a tick)
    assert reason.startswith("fence: ") and "in 5 s (margin 2 m)" in reason
    assert all(m is Mode.FAILSAFE for m in modes[modes.index(Mode.FAILSAFE):])  # the slot is beyond it too


def test_a_fleet_flying_at_a_fence_holds_short_of_it():
    across = {"points": [[-20.0, -30.0], [-20.0, 20.0], [40.0, 20.0], [40.0, -30.0]], "margin_m": 2.0}
    formation = formation_from_mapping(_straight(across), "f.toml")
    s = run(formation, RunSettings(duration_s=150.0, environment=EnvironmentSpec(2.0))).series["F1"]
    fence = formation.fence
    assert fence is not None
    failsafe = s["mode"] == MODES.index(Mode.FAILSAFE)
    assert failsafe.any()
    entries = int(np.sum(failsafe[1:] & ~failsafe[:-1]))
    assert entries == 1, entries  # held until 1 m clear of the margin: no flipping at the bound
    assert min(clearance(fence, x, y) for x, y in zip(s["x"], s["y"], strict=True)) > 1.0  # short of it


def test_with_the_leaders_cut_and_6_n_towards_a_fence_20_m_aside_no_hull_crosses_it():
    east = {"points": [[-20.0, -40.0], [-20.0, 20.0], [300.0, 20.0], [300.0, -40.0]], "margin_m": 2.0}
    formation = formation_from_mapping(_straight(east), "f.toml")
    events = (Event(40.0, cut="L1"), Event(40.0, cut="L2"))
    s = run(formation, RunSettings(duration_s=160.0, environment=EnvironmentSpec(6.0, from_deg=270.0),
                                   events=events)).series["F1"]
    fence = formation.fence
    assert fence is not None
    assert min(clearance(fence, x, y) for x, y in zip(s["x"], s["y"], strict=True)) > fence.margin_m
