"""Where a formation is on the water, read from its file: the origin, the home point, the geofence
and the fixed hazards (`formation_config.fileformat` reads the rest).

Places are metres North and East of the origin (the local NED frame), or latitude and longitude
converted through `[origin]` on the WGS84 ellipsoid (pymap3d).

    [[hazards]]                  # a buoy: a circle
    name = "buoy-1"
    centre = [40.0, 6.0]         # or latlon = [lat, lon]
    radius_m = 0.5
    [[hazards]]                  # a pier: a polygon
    name = "pier"
    points = [[60.0, -20.0], [64.0, -20.0], [64.0, -8.0], [60.0, -8.0]]   # or latlon = [[lat, lon], ...]
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from vessel.model.fence import Fence
from vessel.model.hazards import Hazard
from vessel.userfile import TomlReader

ORIGIN_KEYS = ("lat", "lon")
HOME_KEYS = ("x_m", "y_m")
FENCE_KEYS = ("points", "latlon", "margin_m")
HAZARD_KEYS = ("name", "centre", "radius_m", "points", "latlon")


def read_origin(reader: TomlReader, data: Mapping[str, Any]) -> tuple[float, float] | None:
    got = _pair(reader, data, "origin", ORIGIN_KEYS, "lat and lon")
    if got is not None and not (-90.0 <= got[0] <= 90.0 and -180.0 <= got[1] <= 180.0):
        raise reader.fail("origin", f"({got[0]:g}, {got[1]:g}) is not a latitude and longitude.")
    return got


def read_home(reader: TomlReader, data: Mapping[str, Any]) -> tuple[float, float] | None:
    return _pair(reader, data, "home", HOME_KEYS, "x_m and y_m (metres North and East of the origin)")


def read_fence(reader: TomlReader, data: Mapping[str, Any], origin: tuple[float, float] | None) -> Fence | None:
    table = data.get("fence")
    if table is None:
        return None
    if not isinstance(table, Mapping):
        raise reader.fail("fence", "must be a table with points (or latlon) and margin_m.")
    reader.only(table, FENCE_KEYS, "fence.")
    if ("points" in table) == ("latlon" in table):
        raise reader.fail("fence", "needs one of points = [[x_m, y_m], ...] or latlon = [[lat, lon], ...].")
    corners = _corners(reader, table, "fence.", origin)
    try:
        return Fence(corners, reader.positive(table, "margin_m", "fence.", 2.0))
    except ValueError as exc:
        raise reader.fail(f"fence.{'points' if 'points' in table else 'latlon'}", f"{exc}.") from None


def read_hazards(reader: TomlReader, data: Mapping[str, Any], origin: tuple[float, float] | None) -> tuple[Hazard, ...]:
    """The file's `[[hazards]]`: each a circle (`centre` or one `latlon` pair, and `radius_m`) or a
    polygon (`points`, or `latlon` corners); every problem of every hazard is reported."""
    raw = data.get("hazards", [])
    if not isinstance(raw, list) or not all(isinstance(t, Mapping) for t in raw):
        raise reader.fail("hazards", "must be an array of tables: [[hazards]] with a name and a circle or polygon.")
    out: list[Hazard] = []
    names: set[str] = set()
    for k, table in enumerate(raw):
        with reader.gather():
            where = f"hazards[{k}]."
            reader.only(table, HAZARD_KEYS, where)
            name = reader.string(table, "name", where)
            where = f"hazards[{name}]."
            if name in names:
                raise reader.fail(f"{where}name", "is given to two hazards; each needs its own.")
            names.add(name)
            out.append(_hazard(reader, table, where, name, origin))
    return tuple(out)


def _hazard(reader: TomlReader, table: Mapping[str, Any], where: str, name: str,
            origin: tuple[float, float] | None) -> Hazard:
    latlon = table.get("latlon")
    circle = "centre" in table or (isinstance(latlon, list) and len(latlon) == 2
                                   and all(_is_number(v) for v in latlon))
    if circle:
        if "points" in table or ("centre" in table and "latlon" in table):
            raise reader.fail(where.rstrip("."), "is a circle (centre or latlon, and radius_m) or a polygon "
                              "(points), not both.")
        if "centre" in table:
            centre = _number_pair(reader, table["centre"], f"{where}centre")
        else:
            centre = _north_east(reader, f"{where}latlon", float(latlon[0]), float(latlon[1]), origin)  # type: ignore[index]
        radius = reader.number(table, "radius_m", where, at_least=0.0)
        return Hazard(name, centre=centre, radius_m=radius)
    if ("points" in table) == ("latlon" in table):
        raise reader.fail(where.rstrip("."), "needs a circle (centre = [x_m, y_m] and radius_m) or a polygon "
                          "(points = [[x_m, y_m], ...]), or either in latlon.")
    if "radius_m" in table:
        raise reader.fail(f"{where}radius_m", "belongs to a circle; a polygon has points only.")
    corners = _corners(reader, table, where, origin)
    try:
        return Hazard(name, points=corners)
    except ValueError as exc:
        raise reader.fail(f"{where}{'points' if 'points' in table else 'latlon'}", f"{exc}.") from None


def _corners(reader: TomlReader, table: Mapping[str, Any], where: str,
             origin: tuple[float, float] | None) -> tuple[tuple[float, float], ...]:
    key = "points" if "points" in table else "latlon"
    raw = table[key]
    if not isinstance(raw, list) or not all(isinstance(p, list) and len(p) == 2 and all(map(_is_number, p))
                                            for p in raw):
        raise reader.fail(f"{where}{key}", "must be a list of [number, number] pairs, the corners in order.")
    corners = [(float(a), float(b)) for a, b in raw]
    if key == "latlon":
        corners = [_north_east(reader, f"{where}latlon", lat, lon, origin) for lat, lon in corners]
    return tuple(corners)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _number_pair(reader: TomlReader, raw: Any, where: str) -> tuple[float, float]:
    if not (isinstance(raw, list) and len(raw) == 2 and all(map(_is_number, raw))):
        raise reader.fail(where, "must be two numbers, [x_m, y_m] (metres North and East of the origin).")
    return float(raw[0]), float(raw[1])


def _north_east(reader: TomlReader, where: str, lat: float, lon: float,
                origin: tuple[float, float] | None) -> tuple[float, float]:
    """A latitude and longitude [deg] as metres North and East of the origin (WGS84, pymap3d)."""
    if origin is None:
        raise reader.fail(where, "needs the file's [origin] (lat, lon) to place it.")
    import pymap3d

    north, east, _down = pymap3d.geodetic2ned(lat, lon, 0.0, origin[0], origin[1], 0.0)
    return float(north), float(east)


def _pair(reader: TomlReader, data: Mapping[str, Any], name: str, keys: tuple[str, str],
          what: str) -> tuple[float, float] | None:
    """The two numbers of the optional top table `name` (its keys `keys`), or None without it."""
    table = data.get(name)
    if table is None:
        return None
    if not isinstance(table, Mapping):
        raise reader.fail(name, f"must be a table with {what}.")
    reader.only(table, keys, f"{name}.")
    return reader.number(table, keys[0], f"{name}."), reader.number(table, keys[1], f"{name}.")
