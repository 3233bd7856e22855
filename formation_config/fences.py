"""The geofence and the hazards against the plan: every virtual leader's path and every vessel's
slot over the checks' horizon must keep the fence's margin inside it (`vessel.model.fence`), and
every vessel's slot the minimum separation from every fixed hazard (`vessel.model.hazards`).

A breach is an error (`fence.breach`) that names the node, the leg (a waypoint path's leg by its
two waypoints, else the kind of path; a vessel's slot by its relation), the first time and the
distance: a plan that would take a boat within the margin, or out, is refused before it flies. A
hazard too near a slot is an error too (`hazard.near`, naming the vessel, the hazard, the time and
the distance): at run time a boat would leave formation to keep clear of it.
"""

from __future__ import annotations

import itertools

import numpy as np
import shapely

from formation_config.model import Formation, Leader, Vessel
from formation_config.steady import Track
from formation_config.structure import Finding, error
from vessel.model.fence import Fence, polygon
from vessel.model.hazards import Hazard


def _clearances(fence: Fence, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The signed distance of each sample to the boundary: positive inside (shapely, vectorised)."""
    shape = polygon(fence.points)
    d = np.asarray(shapely.distance(shape.exterior, shapely.points(x, y)), dtype=float)
    inside = np.asarray(shapely.contains_xy(shape, x, y), dtype=bool)
    return np.where(inside, d, -d)


def _leg(leader: Leader, x: float, y: float) -> str:
    """Which part of the leader's path (x, y) is on."""
    points = getattr(leader.trajectory, "points", None)
    if leader.trajectory.kind != "waypoints" or not points:
        return f"on its {leader.trajectory.kind}"
    legs = list(itertools.pairwise(points))
    distance = [float(shapely.distance(shapely.LineString([a, b]), shapely.Point(x, y))) for a, b in legs]
    k = int(np.argmin(distance))
    return f"on leg {k + 1} (waypoint {k + 1} to {k + 2})"


def check_fence(formation: Formation, tracks: dict[str, Track], vessels: list[Vessel]) -> list[Finding]:
    """`fence.breach` for the first sample of each leader's path and each vessel's hull (its CG in
    the steady formation) that comes within the fence's margin."""
    fence = formation.fence
    if fence is None:
        return []
    findings = []
    nodes: list[tuple[str, str, Leader | None]] = [(x.id, "path", x) for x in formation.leaders]
    nodes += [(v.id, "hull", None) for v in vessels]
    for node_id, what, leader in nodes:
        track = tracks.get(node_id)
        if track is None:
            continue
        c = _clearances(fence, track.cg_x, track.cg_y)
        bad = np.flatnonzero(np.isfinite(c) & (c < fence.margin_m))
        if bad.size == 0:
            continue
        k = int(bad[0])
        x, y, t = float(track.cg_x[k]), float(track.cg_y[k]), float(track.t[k])
        leg = _leg(leader, x, y) if leader is not None else "in its slot"
        side = f"{c[k]:.2f} m inside the fence" if c[k] >= 0.0 else f"{-c[k]:.2f} m outside the fence"
        findings.append(error(
            "fence.breach", node_id,
            f"{node_id}'s {what} {leg} is {side} at t = {t:.1f} s, at ({x:.1f}, {y:.1f}) m "
            f"(margin {fence.margin_m:g} m)",
            "move the leaders' paths or the fence, or shrink the formation"))
    return findings


def check_hazards(formation: Formation, tracks: dict[str, Track], vessels: list[Vessel]) -> list[Finding]:
    """`hazard.near` for each vessel whose hull (its CG in the steady formation) comes within the
    minimum separation of a hazard's edge, naming the closest sample and the first; and a hazard
    named as a node."""
    findings = []
    nodes = set(formation.node_ids())
    separation = formation.checks.min_separation_m
    for hazard in formation.hazards:
        if hazard.name in nodes:
            findings.append(error("hazard.near", hazard.name, f"hazard '{hazard.name}' has the name of a node",
                                  "give the hazard a name of its own"))
        for vessel in vessels:
            track = tracks.get(vessel.id)
            if track is None:
                continue
            d = hazard_distances(hazard, track.cg_x, track.cg_y)
            bad = np.flatnonzero(np.isfinite(d) & (d < separation))
            if bad.size == 0:
                continue
            k = int(bad[np.argmin(d[bad])])
            findings.append(error(
                "hazard.near", vessel.id,
                f"{vessel.id}'s hull in its slot is {d[k]:.2f} m from hazard '{hazard.name}' at "
                f"t = {float(track.t[k]):.1f} s, at ({float(track.cg_x[k]):.1f}, {float(track.cg_y[k]):.1f}) m, "
                f"within the minimum separation ({separation:g} m) from t = {float(track.t[int(bad[0])]):.1f} s",
                "move the leaders' paths so that the formation passes the hazard, or shrink the formation"))
    return findings


def hazard_distances(hazard: Hazard, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The distance of each sample to the hazard's edge (0 inside), vectorised."""
    if hazard.centre is not None:
        return np.asarray(np.maximum(0.0, np.hypot(x - hazard.centre[0], y - hazard.centre[1]) - hazard.radius_m),
                          dtype=float)
    return np.asarray(shapely.distance(polygon(hazard.points), shapely.points(x, y)), dtype=float)
