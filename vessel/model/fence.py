"""A geofence: the polygon the boats must stay inside, with a margin, and how far a point is from it.

The polygon is given by its corners in the local NED frame [m] (North x, East y), in order; it must
be simple (its edges do not cross). `clearance` is the signed distance of a point to the polygon's
boundary: positive inside, negative outside. A point is clear of the fence where its clearance is
at least the margin. A boat stops following (the failsafe mode) while its CG, now or as predicted
`PREDICT_S` ahead at constant velocity, or its slot is not clear (`predicted_breach`,
`slot_breach`), and follows again only once both are `RELEASE_M` clear of the margin (so that it
does not flip between following and holding at the bound): it does not fly on towards a slot it
must not reach. The geometry is shapely's (a
prepared polygon, built once per fence), which the formation check uses over the plan's samples
too (`formation_config.fences`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import shapely
from shapely.geometry import Polygon

PREDICT_S = 5.0  # how far ahead a boat predicts its CG for the fence [s] (constant velocity)
RELEASE_M = 1.0  # a boat stopped by the fence follows again only this much clear of its margin [m]


@dataclass(frozen=True, slots=True)
class Fence:
    """The corners [m, NED] in order and the margin [m] to keep from the boundary inside."""

    points: tuple[tuple[float, float], ...]
    margin_m: float = 2.0

    def __post_init__(self) -> None:
        if len(self.points) < 3:
            raise ValueError(f"a fence needs at least 3 corners, not {len(self.points)}")
        if not polygon(self.points).is_valid:
            raise ValueError("a fence's edges must not cross (the corners in order around it)")


@cache
def polygon(points: tuple[tuple[float, float], ...]) -> Polygon:
    """The shapely polygon of `points`, prepared for repeated queries."""
    shape = Polygon([(x, y) for x, y in points])
    shapely.prepare(shape)
    return shape


def clearance(fence: Fence, x: float, y: float) -> float:
    """The signed distance [m] of (x, y) to the fence's boundary: positive inside, negative outside."""
    shape = polygon(fence.points)
    d = float(shapely.distance(shape.exterior, shapely.Point(x, y)))
    return d if shapely.contains_xy(shape, x, y) else -d


def predicted_breach(fence: Fence, x: float, y: float, vx: float, vy: float,
                     horizon_s: float = PREDICT_S, margin_m: float | None = None) -> str:
    """Why a CG at (x, y) moving at (vx, vy) [m/s] breaks the fence's margin (or `margin_m`)
    within `horizon_s` ("" when it does not): checked now and at the end of the horizon, at
    constant velocity."""
    margin = fence.margin_m if margin_m is None else margin_m
    for ahead in (0.0, horizon_s):
        c = clearance(fence, x + vx * ahead, y + vy * ahead)
        if c < margin:
            where = f"{abs(c):.2f} m {'inside' if c >= 0.0 else 'outside'}"
            when = "now" if ahead == 0.0 else f"in {ahead:.0f} s"
            return f"fence: {where} it {when} (margin {margin:g} m)"
    return ""


def slot_breach(fence: Fence, x: float, y: float, margin_m: float | None = None) -> str:
    """Why a slot (a desired point) at (x, y) is no place to go ("" when it keeps the margin, or
    `margin_m`)."""
    margin = fence.margin_m if margin_m is None else margin_m
    c = clearance(fence, x, y)
    if c >= margin:
        return ""
    return f"fence: its slot is {abs(c):.2f} m {'inside' if c >= 0.0 else 'outside'} it (margin {margin:g} m)"
