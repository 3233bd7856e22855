"""Fixed hazards: their geometry, their place in the formation file, the check of the plan against
them, and a boat that keeps the minimum separation from one its slot would take it over."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_config.checks import check_formation
from formation_config.errors import FormationFileError
from formation_config.fileformat import formation_from_mapping
from sim_harness.engine import MODES, RunSettings, run
from vessel.control.giveway import keep_clear
from vessel.control.modes import Mode
from vessel.model.hazards import Hazard

LEADERS = [{"id": f"L{k}", "trajectory": "line", "start": {"x_m": 3.5, "y_m": y}, "speed_mps": 0.5}
           for k, y in ((1, -0.75), (2, 0.75))]
F1 = {"id": "F1", "follow": {"scheme": "l-l", "leaders": ["L1", "L2"], "l_m": [1.677, 1.677], "side": "right"}}
PIER = [[30.0, -3.0], [34.0, -3.0], [34.0, -0.6], [30.0, -0.6]]  # its edge 0.6 m West of F1's track


def _straight(*hazards: dict[str, object], **top: object) -> dict[str, object]:
    return {"fleet": "s", "rate_hz": 20.0, "leaders": LEADERS, "vessels": [F1], "hazards": list(hazards), **top}


def test_a_hazard_is_a_circle_or_a_polygon_with_a_distance_to_its_edge():
    buoy = Hazard("buoy", centre=(10.0, 0.0), radius_m=0.5)
    assert buoy.distance(10.0, 3.0) == pytest.approx(2.5) and buoy.distance(10.2, 0.0) == 0.0
    assert buoy.points_near(0.0, 0.0, 5.0) == ((10.0, 0.0, 0.5),)  # its centre, with its radius as extra room
    pier = Hazard("pier", points=tuple(tuple(p) for p in PIER))  # type: ignore[misc]
    assert pier.distance(32.0, 0.0) == pytest.approx(0.6) and pier.distance(32.0, -2.0) == 0.0
    assert pier.distance(37.0, 3.4) == pytest.approx(5.0)  # off a corner: 3-4-5
    near = pier.points_near(32.0, 1.0, 2.0)  # the nearest edge point, then the edge within 2 m, 0.5 m apart
    assert near[0] == pytest.approx((32.0, -0.6, 0.0))
    assert all(math.hypot(px - 32.0, py - 1.0) <= 2.0 and extra == 0.0 for px, py, extra in near[1:])
    assert max(abs(px - 32.0) for px, _, _ in near) > 0.9 and len(near) >= 5
    # At 0.5 m/s North from 6.5 m short of the buoy: 2.0 m from its edge within 8 s, inside the
    # 1.6 m separation + 1 m ahead, named; from 7.5 m short (3.0 m) it is not; a boat passing 3.5 m
    # abeam (3.0 m from its edge) is not either, unless it already keeps clear (1 m more).
    ((name, point, extra, conflict, _),) = keep_clear((buoy,), 3.5, 0.0, 0.5, 0.0, 1.6)
    assert conflict  # a hazard always takes the boat out of formation
    assert (name, point.x, point.y, point.x_dot, extra) == ("buoy", 10.0, 0.0, 0.0, 0.5)
    assert keep_clear((buoy,), 2.5, 0.0, 0.5, 0.0, 1.6) == ()
    assert keep_clear((buoy,), 6.0, 3.5, 0.5, 0.0, 1.6) == ()
    assert keep_clear((buoy,), 6.0, 3.5, 0.5, 0.0, 1.6, frozenset({"buoy"}))
    with pytest.raises(ValueError, match="either a circle"):
        Hazard("x")
    with pytest.raises(ValueError, match="must not cross"):
        Hazard("x", points=((0.0, 0.0), (1.0, 1.0), (0.0, 1.0), (1.0, 0.0)))


def test_the_file_takes_circles_and_polygons_in_metres_or_latitude_and_longitude():
    f = formation_from_mapping(_straight({"name": "buoy", "centre": [20.0, 4.0], "radius_m": 0.5},
                                         {"name": "pier", "points": PIER}), "f.toml")
    assert f.hazards[0] == Hazard("buoy", centre=(20.0, 4.0), radius_m=0.5)
    assert f.hazards[1].points[0] == (30.0, -3.0) and f.vessel("F1").settings.hazards == f.hazards
    north = 47.0 + 100.0 / 111_000.0
    geo = formation_from_mapping(_straight({"name": "b", "latlon": [north, 8.0], "radius_m": 1.0},
                                           origin={"lat": 47.0, "lon": 8.0}), "f.toml").hazards[0]
    assert geo.centre == pytest.approx((100.0, 0.0), abs=0.5)


@pytest.mark.parametrize(("hazard", "words"), [
    ({"centre": [1.0, 2.0], "radius_m": 1.0}, "hazards[0].name"),
    ({"name": "b", "latlon": [47.0, 8.0], "radius_m": 1.0}, "needs the file's [origin]"),
    ({"name": "b", "radius_m": 1.0}, "needs a circle"),
    ({"name": "b", "centre": [1.0], "radius_m": 1.0}, "hazards[b].centre"),
    ({"name": "b", "centre": [1.0, 2.0], "radius_m": -1.0}, "hazards[b].radius_m"),
    ({"name": "b", "centre": [1.0, 2.0], "points": PIER, "radius_m": 1.0}, "not both"),
    ({"name": "b", "points": [[0, 0], [1, 1], [0, 1], [1, 0]]}, "must not cross"),
    ({"name": "b", "points": PIER, "radius_m": 1.0}, "belongs to a circle"),
    ({"name": "b", "centre": [1.0, 2.0], "radius_m": 1.0, "colour": "red"}, "hazards[0].colour"),
])
def test_a_bad_hazard_is_one_sentence_naming_its_key(hazard, words):
    with pytest.raises(FormationFileError) as info:
        formation_from_mapping(_straight(hazard), "f.toml")
    assert words in str(info.value), str(info.value)


def test_two_hazards_of_one_name_are_refused():
    buoy = {"name": "b", "centre": [1.0, 2.0], "radius_m": 1.0}
    with pytest.raises(FormationFileError, match="two hazards"):
        formation_from_mapping(_straight(buoy, buoy), "f.toml")


def _near(doc: dict[str, object]) -> list[str]:
    return [f.message for f in check_formation(formation_from_mapping(doc, "f.toml")) if f.code == "hazard.near"]


def test_check_refuses_a_plan_whose_slot_passes_a_hazard_naming_vessel_hazard_time_and_distance():
    assert _near(_straight({"name": "buoy", "centre": [40.0, 4.0], "radius_m": 0.5})) == []  # 4 m abeam
    (found,) = _near(_straight({"name": "pier", "points": PIER}))
    assert found.startswith("F1's hull in its slot is 0.60 m from hazard 'pier' at t = "), found
    assert "within the minimum separation (1.6 m) from t = 57.5 s" in found
    assert _near(_straight({"name": "F1", "centre": [90.0, 40.0], "radius_m": 0.5})) == [
        "hazard 'F1' has the name of a node"]


def test_a_boat_whose_slot_runs_past_a_pier_keeps_the_separation_and_rejoins():
    """paper-straight (worst-corner plant, noise on) with a pier whose edge is 0.6 m from F1's
    track: the plan's check refuses it, and flown anyway F1 leaves formation to keep clear of the
    pier ("keeping clear of pier (hazard)"), never comes within the 1.6 m separation of its edge,
    and is back in formation under 0.10 m by the end, with nothing said by any other process."""
    f = formation_from_mapping(_straight({"name": "pier", "points": PIER}), "f.toml")
    result = run(f, RunSettings(duration_s=150.0, traffic=False))
    s = result.series["F1"]
    pier = f.hazards[0]
    after = s["t"] > 1.0
    gap = min(pier.distance(float(x), float(y)) for x, y in zip(s["x"][after], s["y"][after], strict=True))
    assert gap >= 1.6, gap
    modes = set(s["mode"].tolist())
    assert MODES.index(Mode.REJOIN) in modes, modes
    assert s["mode"][-1] == MODES.index(Mode.FORMATION)
    assert float(np.abs(s["error"][-200:]).max()) < 0.10
    assert math.isfinite(float(s["error"][-1]))
