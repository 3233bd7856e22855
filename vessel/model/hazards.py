"""Fixed hazards: what is on the water and never moves, a buoy, a pier, a moored boat.

A hazard is a circle (a centre and a radius) or a simple polygon, in the local NED frame [m]. A boat
keeps its CG at least the formation's minimum separation from a hazard's edge, as from another
hull. Each boat looks after that itself, on every tick and with no other process's help
(`vessel.control.giveway.keep_clear`): where its CG, carried on at constant velocity for 8 s, would
come within 1 m beyond the separation of a hazard's edge (1 m more while it already keeps clear, so
that it does not flip at the bound), it leaves formation and steers round the hazard as it gives
way to a boat, the hazard then standing for points that do not move: a circle for its centre, with
its radius as the extra room; a polygon for the points of its edge within reach, `EDGE_STEP_M`
apart (`points_near`). The formation check refuses a plan whose slots pass within the separation
of a hazard (`hazard.near`, `formation_config.fences`): keeping clear is for what the plan did not
foresee.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import shapely
import shapely.ops

from vessel.model.fence import polygon

EDGE_STEP_M = 0.5  # a polygon's edge stands for points this far apart (the distance errs by < 1 cm at 2.6 m)


@dataclass(frozen=True, slots=True)
class Hazard:
    """A named circle (`centre` [m, NED] and `radius_m`) or polygon (`points`, corners in order)."""

    name: str
    centre: tuple[float, float] | None = None
    radius_m: float = 0.0
    points: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if (self.centre is None) == (not self.points):
            raise ValueError("a hazard is either a circle (centre and radius) or a polygon (points)")
        if self.centre is not None and not (math.isfinite(self.radius_m) and self.radius_m >= 0.0):
            raise ValueError(f"a hazard's radius must be a finite number >= 0, not {self.radius_m!r}")
        if self.points and len(self.points) < 3:
            raise ValueError(f"a polygon hazard needs at least 3 corners, not {len(self.points)}")
        if self.points and not polygon(self.points).is_valid:
            raise ValueError("a polygon hazard's edges must not cross (the corners in order around it)")

    def points_near(self, x: float, y: float, reach_m: float) -> tuple[tuple[float, float, float], ...]:
        """The points that stand for the hazard seen from (x, y), each with the extra room it asks
        for beyond the separation: a circle's centre and radius; a polygon's edge points within
        `reach_m`, `EDGE_STEP_M` apart, with the nearest edge point among them (the boat's own place
        where it is inside)."""
        if self.centre is not None:
            return ((self.centre[0], self.centre[1], self.radius_m),)
        shape = polygon(self.points)
        if shapely.contains_xy(shape, x, y):
            return ((x, y, 0.0),)
        ring = shape.exterior
        near = shapely.ops.nearest_points(ring, shapely.Point(x, y))[0]
        out = [(float(near.x), float(near.y), 0.0)]
        steps = max(1, math.ceil(ring.length / EDGE_STEP_M))
        for k in range(steps):
            q = ring.interpolate(k * ring.length / steps)
            if math.hypot(q.x - x, q.y - y) <= reach_m:
                out.append((float(q.x), float(q.y), 0.0))
        return tuple(out)

    def distance(self, x: float, y: float) -> float:
        """The distance [m] from (x, y) to the hazard's edge; 0 on or inside it."""
        if self.centre is not None:
            return max(0.0, math.hypot(x - self.centre[0], y - self.centre[1]) - self.radius_m)
        return float(shapely.distance(polygon(self.points), shapely.Point(x, y)))


