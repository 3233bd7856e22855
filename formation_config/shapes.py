"""Shape generators: N vessels behind two virtual leaders, as a formation document.

Hull positions are laid out in the formation's own frame (x forward, y to starboard; the formation
heads North from the origin at `speed`). Each vessel's control point is d ahead of its CG. Vessels
are attached front to back; each takes as l-l leaders the pair of already placed nodes within
reach that passes on the least error (the angle at its control point between the two kept within
40..140 deg, so that the l-l determinant stays large), and otherwise l-psi to the node within reach
that passes on the least error (the nearest of those; the nearest placed node where none is within
reach): down a column each boat follows the one two ahead, so that a 16-boat column is two chains of
8, not one of 16 (whose tail rode a head-on gust at 0.26 m rms). The graph is acyclic by construction
and its distances are those of the layout.

The error a pair passes on: a slot of two leaders at angle theta moves by up to 1/sin(theta) times
a leader's error (the two distance equations, differentiated), and a leader's own error is that of
its slot again. So each node is weighed (virtual leaders 0, a vessel 1 + the larger of its leaders'
weights / sin(theta), or 1 + its l-psi leader's) and the pair that gives the least weight is taken:
a well-conditioned pair of deep boats across the formation loses to a nearly as good pair of a
virtual leader and a boat beside it.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

from vessel.errors import InputError
from vessel.model.geometry import DEFAULT_CONTROL_POINT_M

SHAPES = ("line-abreast", "column", "wedge", "diamond", "grid")
REACH_SPACINGS = 2.2  # leaders farther than this many spacings from the control point are not used
# ... and for l-l, nearer than this many: a leader 1 m from the control point leaves the triangle of
# the two distances so little slack that a leader a metre off its slot (a hull crabbing under a side
# force) leaves the slot with no point at all.
LL_NEAREST_SPACINGS = 0.6
MIN_ANGLE_RAD = math.radians(40.0)


def layout(shape: str, count: int, spacing: float) -> list[tuple[float, float]]:
    """CG positions (forward, starboard) [m] of `count` vessels, the front one at the origin."""
    if shape not in SHAPES:
        raise InputError(f"unknown shape '{shape}'; choose one of {', '.join(SHAPES)}")
    if count < 1:
        raise InputError(f"a formation needs at least one vessel, not {count}")
    if spacing <= 0.0:
        raise InputError(f"the spacing must be positive, not {spacing:g} m")
    s = spacing
    if shape == "line-abreast":
        return [(0.0, (k - (count - 1) / 2.0) * s) for k in range(count)]
    if shape == "column":
        return [(-k * s, 0.0) for k in range(count)]
    if shape == "wedge":
        points = [(0.0, 0.0)]
        for k in range(1, count):
            rank = (k + 1) // 2
            side = -1.0 if k % 2 else 1.0
            points.append((-rank * s, side * rank * s))
        return points
    if shape == "diamond":
        m = math.ceil(math.sqrt(count))
        lattice = sorted(itertools.product(range(m), repeat=2), key=lambda ij: (ij[0] + ij[1], ij[1] - ij[0]))
        h = s / math.sqrt(2.0)
        return [(-(i + j) * h, (j - i) * h) for i, j in lattice[:count]]
    cols = math.ceil(math.sqrt(count))
    return [(-(k // cols) * s, ((k % cols) - (cols - 1) / 2.0) * s) for k in range(count)]


def _bearing(origin: tuple[float, float], target: tuple[float, float]) -> float:
    return math.atan2(target[1] - origin[1], target[0] - origin[0])


def attach(points: list[tuple[float, float]], spacing: float, d: float,
           leaders: dict[str, tuple[float, float]]) -> list[dict[str, Any]]:
    """Follow relations for hulls at `points` (all heading North, x forward) behind `leaders`."""
    placed: list[tuple[str, tuple[float, float]]] = list(leaders.items())
    weight = dict.fromkeys(leaders, 0.0)  # the error each node passes on (see the module docstring)
    vessels: list[dict[str, Any]] = []
    order = sorted(range(len(points)), key=lambda k: (-points[k][0], abs(points[k][1]), points[k][1]))
    reach = REACH_SPACINGS * spacing
    for rank, k in enumerate(order, start=1):
        cg = points[k]
        p = (cg[0] + d, cg[1])
        near = [(name, q, math.dist(p, q)) for name, q in placed
                if LL_NEAREST_SPACINGS * spacing <= math.dist(p, q) <= reach]
        best: tuple[float, float, float, int, int] | None = None
        for a, b in itertools.combinations(range(len(near)), 2):
            angle = abs(math.remainder(_bearing(near[a][1], p) - _bearing(near[b][1], p), math.tau))
            if MIN_ANGLE_RAD <= angle <= math.pi - MIN_ANGLE_RAD:
                passed = 1.0 + max(weight[near[a][0]], weight[near[b][0]]) / math.sin(angle)
                score = (round(passed, 9), -math.sin(angle), near[a][2] + near[b][2], a, b)
                if best is None or score[:3] < best[:3]:
                    best = score
        vid = f"F{rank}"
        follow: dict[str, Any]
        if best is not None:
            (n1, q1, l1), (n2, q2, l2) = near[best[3]], near[best[4]]
            weight[vid] = best[0]
            ex, ey = q2[0] - q1[0], q2[1] - q1[1]
            right = (p[0] - q1[0]) * (-ey) + (p[1] - q1[1]) * ex > 0.0
            follow = {"scheme": "l-l", "leaders": [n1, n2], "l_m": [round(l1, 4), round(l2, 4)],
                      "side": "right" if right else "left"}
        else:
            if not placed:
                raise InputError("no leader to attach to")
            within = [(name, q) for name, q, _ in near] or placed
            name, q = min(within, key=lambda item: (weight[item[0]], math.dist(p, item[1]), item[0]))
            psi = math.degrees(_bearing(q, p))  # every hull heads North, so psi is the bearing
            follow = {"scheme": "l-psi", "leader": name, "l_m": round(math.dist(p, q), 4),
                      "psi_deg": round(psi, 4)}
            weight[vid] = 1.0 + weight[name]
        vessels.append({"id": vid, "follow": follow})
        placed.append((vid, cg))
    return vessels


def generate(shape: str, count: int, spacing: float = 3.0, d: float = DEFAULT_CONTROL_POINT_M,
             speed: float = 0.5) -> dict[str, Any]:
    """A formation document (plain data in the file layout) for `count` vessels in `shape`."""
    points = layout(shape, count, spacing)
    front = max(x for x, _ in points)
    lead_x = front + d + spacing
    half = 0.5 * spacing  # as the paper's leaders, one spacing apart
    leader_points = {"L1": (lead_x, -half), "L2": (lead_x, half)}
    leaders = [
        {"id": name, "trajectory": "line",
         "start": {"x_m": round(float(q[0]), 4), "y_m": round(float(q[1]), 4), "heading_deg": 0.0},
         "speed_mps": speed}
        for name, q in leader_points.items()
    ]
    return {"leaders": leaders, "vessels": attach(points, spacing, d, leader_points)}
