"""Missions in latitude and longitude: QGroundControl's JSON plan files, read and written, and
waypoints carried through the formation's origin (WGS84, pymap3d).

A plan's mission items that place the vehicle are NAV_WAYPOINT (command 16) simple items: their
latitude, longitude and altitude are `params[4..6]` (QGroundControl's current files) or
`coordinate` (older ones). Other simple items (speed changes, delays, return to launch) do not
place a waypoint and are passed over; a complex item (a survey, a corridor scan) is refused, since
its path is QGroundControl's to compute. The altitude is dropped: a boat's waypoint is where it
is on the water. `plan_document` writes the waypoints back as such a file, for a ground station
to show the virtual leader's route.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pymap3d

from vessel.errors import InputError

NAV_WAYPOINT = 16
FRAME_GLOBAL_RELATIVE_ALT = 3
FIRMWARE_ARDUPILOT = 3  # MAV_AUTOPILOT_ARDUPILOTMEGA
VEHICLE_SURFACE_BOAT = 11  # MAV_TYPE_SURFACE_BOAT
LatLon = tuple[float, float]


def north_east(points: Sequence[LatLon], origin: LatLon) -> list[tuple[float, float]]:
    """Latitudes and longitudes [deg] as metres North and East of `origin` (on the water: altitude 0)."""
    out = []
    for lat, lon in points:
        north, east, _ = pymap3d.geodetic2ned(lat, lon, 0.0, origin[0], origin[1], 0.0)
        out.append((float(north), float(east)))
    return out


def lat_lon(points: Sequence[tuple[float, float]], origin: LatLon) -> list[LatLon]:
    """Metres North and East of `origin` as latitudes and longitudes [deg]."""
    out = []
    for north, east in points:
        lat, lon, _ = pymap3d.ned2geodetic(north, east, 0.0, origin[0], origin[1], 0.0)
        out.append((float(lat), float(lon)))
    return out


def _bad(path: str | Path, problem: str) -> InputError:
    return InputError(f"plan file '{path}' {problem}")


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _item_point(item: Any, k: int, path: str | Path) -> LatLon | None:
    """The waypoint of mission item `k`, None when it places nothing."""
    if not isinstance(item, dict):
        raise _bad(path, f"has mission item {k} that is not an object.")
    if item.get("type") == "ComplexItem":
        raise _bad(path, f"has mission item {k}, a {item.get('complexItemType', 'complex')} item, whose path "
                   "QGroundControl computes: convert it to waypoints first.")
    if item.get("command") != NAV_WAYPOINT:
        return None
    if "params" in item:
        params = item["params"]
        if not (isinstance(params, list) and len(params) >= 7 and _number(params[4]) and _number(params[5])):
            raise _bad(path, f"has waypoint item {k} whose params are not [.., .., .., .., lat, lon, alt].")
        lat, lon = float(params[4]), float(params[5])
    elif "coordinate" in item:
        c = item["coordinate"]
        if not (isinstance(c, list) and len(c) >= 2 and _number(c[0]) and _number(c[1])):
            raise _bad(path, f"has waypoint item {k} whose coordinate is not [lat, lon, alt].")
        lat, lon = float(c[0]), float(c[1])
    else:
        raise _bad(path, f"has waypoint item {k} with neither params nor coordinate.")
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise _bad(path, f"has waypoint item {k} at ({lat:g}, {lon:g}), which is not a latitude and longitude.")
    return lat, lon


def parse_plan(text: str, path: str | Path) -> list[LatLon]:
    """The waypoints of a QGroundControl plan, in order; `InputError` naming the file and the problem."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise _bad(path, f"is not JSON (line {exc.lineno}, column {exc.colno}: {exc.msg}).") from None
    if not isinstance(data, dict) or data.get("fileType") != "Plan":
        raise _bad(path, "is not a QGroundControl plan: it has no \"fileType\": \"Plan\".")
    mission = data.get("mission")
    items = mission.get("items") if isinstance(mission, dict) else None
    if not isinstance(items, list):
        raise _bad(path, "has no mission.items list.")
    points = [p for k, item in enumerate(items) if (p := _item_point(item, k, path)) is not None]
    if len(points) < 2:
        raise _bad(path, f"has {len(points)} NAV_WAYPOINT item{'s' if len(points) != 1 else ''}; a virtual "
                   "leader's route needs at least two.")
    return points


def read_plan(path: str | Path) -> list[LatLon]:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise _bad(path, f"cannot be read ({exc.__class__.__name__}: {exc}).") from None
    return parse_plan(text, path)


def plan_document(points: Sequence[LatLon], home: LatLon) -> dict[str, Any]:
    """A QGroundControl plan of NAV_WAYPOINT items through `points`, planned home at `home`."""
    items = [{"type": "SimpleItem", "command": NAV_WAYPOINT, "frame": FRAME_GLOBAL_RELATIVE_ALT,
              "autoContinue": True, "doJumpId": k + 1, "AMSLAltAboveTerrain": None, "Altitude": 0,
              "AltitudeMode": 1, "params": [0, 0, 0, None, lat, lon, 0]} for k, (lat, lon) in enumerate(points)]
    return {"fileType": "Plan", "groundStation": "usv-swarm", "version": 1,
            "mission": {"version": 2, "firmwareType": FIRMWARE_ARDUPILOT, "vehicleType": VEHICLE_SURFACE_BOAT,
                        "cruiseSpeed": 1, "hoverSpeed": 1, "globalPlanAltitudeMode": 1,
                        "plannedHomePosition": [home[0], home[1], 0], "items": items},
            "geoFence": {"version": 2, "circles": [], "polygons": []},
            "rallyPoints": {"version": 2, "points": []}}


def parse_latlon(text: str) -> LatLon:
    """'LAT,LON' [deg]; `ValueError` with the reason."""
    parts = text.split(",")
    try:
        lat, lon = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"must be LAT,LON in degrees, not {text!r}") from None
    if not (math.isfinite(lat) and math.isfinite(lon) and -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise ValueError(f"({text}) is not a latitude and longitude")
    return lat, lon
