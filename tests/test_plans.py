"""Missions in latitude and longitude: QGroundControl plans imported and exported through the
formation's origin, and add-leader --latlon."""

from __future__ import annotations

import json

import pymap3d
import pytest

from formation_config.fileformat import load_formation
from swarm.cli import main

ORIGIN = (47.2853, 8.5652)
ROUTE = [(47.2853, 8.5652), (47.2863, 8.5652), (47.28635, 8.5672), (47.2855, 8.5690)]


def _formation(path, origin=True):
    path.write_text('fleet = "plan"\nrate_hz = 20.0\n'
                    + (f"[origin]\nlat = {ORIGIN[0]}\nlon = {ORIGIN[1]}\n" if origin else ""), encoding="utf-8")
    return path


def _plan(path, route):
    items = [{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, None, lat, lon, 5.0]}
             for lat, lon in route[:2]]
    items.insert(1, {"type": "SimpleItem", "command": 178, "params": [1, 0.8, -1, 0, 0, 0, 0]})  # a speed change
    items += [{"type": "SimpleItem", "command": 16, "coordinate": [lat, lon, 0]} for lat, lon in route[2:]]
    path.write_text(json.dumps({"fileType": "Plan", "version": 1, "mission": {"items": items}}), encoding="utf-8")
    return path


def test_a_plan_imported_and_exported_again_keeps_every_waypoint_within_1_mm(tmp_path, capsys):
    f = _formation(tmp_path / "f.toml")
    plan = _plan(tmp_path / "in.plan", ROUTE)
    assert main(["formation", "import-plan", str(f), str(plan), "--leader", "L1", "--speed", "0.5"]) == 0
    leader = load_formation(f).leaders[0]
    assert leader.trajectory.kind == "waypoints" and len(leader.trajectory.points) == len(ROUTE)
    assert main(["formation", "export-plan", str(f), str(tmp_path / "out.plan")]) == 0
    out = json.loads((tmp_path / "out.plan").read_text(encoding="utf-8"))
    back = [(item["params"][4], item["params"][5]) for item in out["mission"]["items"]]
    assert out["fileType"] == "Plan" and len(back) == len(ROUTE)
    for (lat, lon), (lat2, lon2) in zip(ROUTE, back, strict=True):
        north, east, _ = pymap3d.geodetic2ned(lat2, lon2, 0.0, lat, lon, 0.0)
        assert (north**2 + east**2) ** 0.5 < 1e-3
    # ... and imported once more into the same leader, the same points.
    assert main(["formation", "import-plan", str(f), str(tmp_path / "out.plan")]) == 0
    again = load_formation(f).leaders[0].trajectory.points
    assert all(abs(a - b) < 1e-6 for p, q in zip(leader.trajectory.points, again, strict=True)
               for a, b in zip(p, q, strict=True))


def test_add_leader_takes_waypoints_in_latitude_and_longitude(tmp_path):
    f = _formation(tmp_path / "f.toml")
    assert main(["formation", "add-leader", str(f), "--id", "L1", "--trajectory", "waypoints", "--speed", "0.5",
                 "--latlon", *(f"{lat},{lon}" for lat, lon in ROUTE[:3])]) == 0
    points = load_formation(f).leaders[0].trajectory.points
    assert abs(points[0][0]) < 1e-6 and abs(points[1][0] - 111.18) < 0.01 and abs(points[1][1]) < 1e-6


@pytest.mark.parametrize(("text", "words"), [
    ('{"mission": ', "is not JSON"),
    ('{"fileType": "Survey"}', "is not a QGroundControl plan"),
    ('{"fileType": "Plan", "mission": {}}', "has no mission.items"),
    ('{"fileType": "Plan", "mission": {"items": [{"type": "ComplexItem", "complexItemType": "survey"}]}}',
     "a survey item"),
    ('{"fileType": "Plan", "mission": {"items": [{"command": 16, "params": [0, 0, 0, 0, 95, 8, 0]}]}}',
     "is not a latitude and longitude"),
    ('{"fileType": "Plan", "mission": {"items": [{"command": 16, "params": [0, 0, 0, 0, 47, 8, 0]}]}}',
     "at least two"),
])
def test_a_bad_plan_is_one_sentence_naming_the_file(tmp_path, capsys, text, words):
    f = _formation(tmp_path / "f.toml")
    plan = tmp_path / "bad.plan"
    plan.write_text(text, encoding="utf-8")
    assert main(["formation", "import-plan", str(f), str(plan), "--leader", "L1", "--speed", "0.5"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"swarm: error: plan file '{plan}'") and words in err and "Traceback" not in err
    assert err.count("\n") == 0


def test_latitudes_need_the_files_origin(tmp_path, capsys):
    f = _formation(tmp_path / "f.toml", origin=False)
    assert main(["formation", "import-plan", str(f), str(_plan(tmp_path / "in.plan", ROUTE)), "--leader", "L1",
                 "--speed", "0.5"]) == 2
    err = capsys.readouterr().err.strip()
    assert "has no [origin]" in err and str(f) in err and err.count("\n") == 0
