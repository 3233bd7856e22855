"""The fleet's picture (`swarm.observe.scene`) in Foxglove's own message types, from the Foxglove SDK
(`foxglove.messages`: the SDK defines them and encodes them as protobuf with their schemas).

- A `SceneUpdate` for the 3D panel: per node a hull (a box along its heading with an arrow at the
  bow; a virtual leader is an arrow alone), a label with its id and mode, its control point, the
  slot its relation asks for with a line from the control point to it, and lines from its leaders;
  the formation's geofence (its polygon, with the margin inside it) and fixed hazards (circles and
  polygons, labelled); and round a lost vessel's hull (one that stopped publishing) a ring of the
  minimum separation, labelled "lost"; and each craft outside the formation (a contact: AIS, the
  operator's, a scenario's) as a box of its size on its course, in a ring of the room kept from it.
  Everything is drawn in the frame "ned" (x north, y east, z down: the swarm's own numbers).
- A `FrameTransform` from "map" (x east, y north, z up, as Foxglove's 3D panel shows the world)
  to "ned", so that north is up and east to the right seen from above.
- A `LocationFix` per node for the Map panel, where the formation has a geodetic origin.
- A `Log` per alert for the Log panel.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import pymap3d
import shapely
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    LocationFix,
    Log,
    LogLevel,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from formation_config.model import Formation
from swarm.observe.scene import Boat
from swarm.wire import codec

MAP_FRAME = "map"
NED_FRAME = "ned"
# Drawing sizes [m], not model parameters (the hull model has no length or beam).
HULL_LENGTH_M = 1.0
HULL_BEAM_M = 0.4
HULL_HEIGHT_M = 0.2
POINT_SIZE_M = 0.2
MODE_COLOURS = {  # r, g, b
    "formation": (0.15, 0.7, 0.3), "init": (0.2, 0.5, 0.9), "degraded": (0.95, 0.6, 0.1),
    "failsafe": (0.9, 0.15, 0.15), "manual": (0.6, 0.3, 0.8), "idle": (0.55, 0.55, 0.55),
}
LEADER_COLOUR = (0.95, 0.8, 0.1)
SLOT_COLOUR = Color(r=0.1, g=0.9, b=0.9, a=0.6)
LINK_COLOUR = Color(r=0.8, g=0.8, b=0.8, a=0.8)
FENCE_COLOUR = Color(r=1.0, g=0.45, b=0.1, a=0.9)
MARGIN_COLOUR = Color(r=1.0, g=0.45, b=0.1, a=0.4)
HAZARD_COLOUR = Color(r=0.95, g=0.2, b=0.2, a=0.9)
CONTACT_COLOUR = Color(r=0.85, g=0.35, b=0.95, a=0.9)
LEVELS = {"info": LogLevel.Info, "warning": LogLevel.Warning, "error": LogLevel.Error}


def timestamp(t_ns: int) -> Timestamp:
    return Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)


def _yaw(theta: float) -> Quaternion:
    """A heading theta [rad; clockwise from north] as a rotation about the NED frame's z (down)."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2.0), w=math.cos(theta / 2.0))


def _pose(x: float, y: float, theta: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=0.0), orientation=_yaw(theta))


def _colour(boat: Boat) -> Color:
    r, g, b = LEADER_COLOUR if boat.kind == "leader" else MODE_COLOURS.get(boat.mode, MODE_COLOURS["idle"])
    return Color(r=r, g=g, b=b, a=0.35 if boat.stopped else 1.0)


def _entity(t: Timestamp, entity_id: str, **primitives: object) -> SceneEntity:
    return SceneEntity(timestamp=t, frame_id=NED_FRAME, id=entity_id, **primitives)  # type: ignore[arg-type]


def _ring(points: list[tuple[float, float]], colour: Color, thickness: float = 0.05) -> LinePrimitive:
    """A closed line through `points` [m, NED]."""
    return LinePrimitive(type=LinePrimitiveLineType.LineLoop, thickness=thickness,
                         points=[Point3(x=x, y=y) for x, y in points], color=colour)


def _circle(x: float, y: float, radius: float, steps: int = 36) -> list[tuple[float, float]]:
    return [(x + radius * math.cos(2.0 * math.pi * k / steps), y + radius * math.sin(2.0 * math.pi * k / steps))
            for k in range(steps)]


def _label(x: float, y: float, text: str) -> TextPrimitive:
    return TextPrimitive(pose=Pose(position=Vector3(x=x, y=y, z=-0.6)), billboard=True, font_size=12.0,
                         scale_invariant=True, color=Color(r=1, g=1, b=1, a=1), text=text)


def places(formation: Formation, t: Timestamp) -> list[SceneEntity]:
    """The formation's geofence and hazards as scene entities (`formation_config.places`)."""
    out = []
    fence = formation.fence
    if fence is not None:
        lines = [_ring(list(fence.points), FENCE_COLOUR, 0.08)]
        inner = shapely.Polygon(fence.points).buffer(-fence.margin_m)
        if isinstance(inner, shapely.Polygon) and not inner.is_empty:
            lines.append(_ring([(float(x), float(y)) for x, y in inner.exterior.coords[:-1]], MARGIN_COLOUR, 0.03))
        out.append(_entity(t, "fence", lines=lines))
    for hazard in formation.hazards:
        corners = (list(hazard.points) if hazard.centre is None
                   else _circle(hazard.centre[0], hazard.centre[1], hazard.radius_m))
        cx, cy = hazard.centre if hazard.centre is not None else corners[0]
        out.append(_entity(t, f"hazard/{hazard.name}", lines=[_ring(corners, HAZARD_COLOUR, 0.06)],
                           texts=[_label(cx, cy, hazard.name)]))
    return out


def contact_entities(contacts: Sequence[codec.ContactReport], t: Timestamp, separation: float | None) -> list[Any]:
    """Each craft outside the formation: its hull (its length and beam, a dinghy's where unknown)
    on its course, labelled with its name and speed, in a ring of the room the fleet keeps from it."""
    out = []
    for c in contacts:
        length = c.length_m if math.isfinite(c.length_m) else 4.0
        beam = c.beam_m if math.isfinite(c.beam_m) else 1.5
        hull = CubePrimitive(pose=_pose(c.x, c.y, c.course_rad), size=Vector3(x=length, y=beam, z=HULL_HEIGHT_M),
                             color=CONTACT_COLOUR)
        lines = [] if separation is None else [_ring(_circle(c.x, c.y, separation + 1.0 + 0.5 * length),
                                                     CONTACT_COLOUR, 0.04)]
        text = f"{c.name or c.id} {c.speed_mps:.1f} m/s ({c.source})"
        out.append(_entity(t, f"contact/{c.id}", cubes=[hull], lines=lines, texts=[_label(c.x, c.y + 1.0, text)]))
    return out


def scene_update(boats: list[Boat], t_ns: int, formation: Formation | None = None,
                 contacts: Sequence[codec.ContactReport] = ()) -> SceneUpdate:
    """Every node of the picture as scene entities, replaced by id at each update, with the
    formation's places where it is given and the craft about."""
    t = timestamp(t_ns)
    entities = places(formation, t) if formation is not None else []
    separation = formation.checks.min_separation_m if formation is not None else None
    entities += contact_entities(contacts, t, separation)
    by_id = {b.id: b for b in boats}
    for boat in boats:
        colour = _colour(boat)
        bow = ArrowPrimitive(pose=_pose(boat.x, boat.y, boat.theta), shaft_length=0.6 * HULL_LENGTH_M,
                             shaft_diameter=0.08, head_length=0.3, head_diameter=0.25, color=colour)
        label = TextPrimitive(pose=Pose(position=Vector3(x=boat.x, y=boat.y, z=-0.6)), billboard=True,
                              font_size=14.0, scale_invariant=True, color=Color(r=1, g=1, b=1, a=1),
                              text=f"{boat.id} {boat.mode}")
        if boat.kind == "leader":
            entities.append(_entity(t, f"leader/{boat.id}", arrows=[bow], texts=[label]))
            continue
        hull = CubePrimitive(pose=_pose(boat.x, boat.y, boat.theta),
                             size=Vector3(x=HULL_LENGTH_M, y=HULL_BEAM_M, z=HULL_HEIGHT_M), color=colour)
        entities.append(_entity(t, f"hull/{boat.id}", cubes=[hull], arrows=[bow], texts=[label]))
        if boat.stopped and separation is not None:
            entities.append(_entity(t, f"lost/{boat.id}", lines=[_ring(_circle(boat.x, boat.y, separation),
                                                                       HAZARD_COLOUR, 0.04)],
                                    texts=[_label(boat.x + separation, boat.y, f"{boat.id} lost")]))
        px, py = boat.point
        size = Vector3(x=POINT_SIZE_M, y=POINT_SIZE_M, z=POINT_SIZE_M)
        entities.append(_entity(t, f"point/{boat.id}", spheres=[SpherePrimitive(pose=_pose(px, py), size=size,
                                                                                color=colour)]))
        if boat.slot is not None:
            sx, sy = boat.slot
            to_slot = LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=0.03,
                                    points=[Point3(x=px, y=py), Point3(x=sx, y=sy)], color=SLOT_COLOUR)
            slot = SpherePrimitive(pose=_pose(sx, sy), size=Vector3(x=0.5, y=0.5, z=0.05), color=SLOT_COLOUR)
            entities.append(_entity(t, f"slot/{boat.id}", spheres=[slot], lines=[to_slot]))
        links = [Point3(x=by_id[lid].point[0], y=by_id[lid].point[1]) for lid in boat.leaders if lid in by_id]
        if links:
            points = [p for leader in links for p in (leader, Point3(x=px, y=py))]
            entities.append(_entity(t, f"links/{boat.id}", lines=[LinePrimitive(
                type=LinePrimitiveLineType.LineList, thickness=0.02, points=points, color=LINK_COLOUR)]))
    return SceneUpdate(entities=entities)


def frame_transform(t_ns: int) -> FrameTransform:
    """map (east, north, up) -> ned (north, east, down): half a turn about the axis (1, 1, 0)/sqrt 2."""
    half = math.sqrt(0.5)
    return FrameTransform(timestamp=timestamp(t_ns), parent_frame_id=MAP_FRAME, child_frame_id=NED_FRAME,
                          translation=Vector3(x=0.0, y=0.0, z=0.0), rotation=Quaternion(x=half, y=half, z=0.0, w=0.0))


def location_fix(boat: Boat, origin: tuple[float, float], t_ns: int) -> LocationFix:
    """A node's CG as latitude and longitude [deg] about the geodetic origin (WGS84, pymap3d), and its
    heading [rad; clockwise from north, as LocationFix has it too]."""
    lat, lon, _alt = pymap3d.ned2geodetic(boat.x, boat.y, 0.0, origin[0], origin[1], 0.0)
    r, g, b = LEADER_COLOUR if boat.kind == "leader" else MODE_COLOURS.get(boat.mode, MODE_COLOURS["idle"])
    return LocationFix(timestamp=timestamp(t_ns), frame_id=boat.id, latitude=float(lat), longitude=float(lon),
                       altitude=0.0, heading=boat.theta % math.tau, color=Color(r=r, g=g, b=b, a=1.0))


def log(alert: codec.Alert, t_ns: int) -> Log:
    return Log(timestamp=timestamp(t_ns), level=LEVELS.get(alert.level, LogLevel.Unknown),
               message=f"{alert.code}: {alert.text}", name=alert.id)
