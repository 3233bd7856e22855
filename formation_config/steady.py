"""The steady formation: every node's desired motion when each follower holds its relation exactly.

Virtual leaders move on their trajectories. Each vessel's desired control point follows from its
leaders' CGs (and, for l-psi, the leader's heading) in topological order of the graph:

- l-psi: p = q1 + l (cos(theta1 + psi), sin(theta1 + psi));
- l-l:   p is the intersection of the circles |p - q1| = l13 and |p - q2| = l23 on the chosen side of
  the line from q1 to q2 (where they do not meet, the point on that line is taken and the sample is
  marked not realisable).

A vessel's hull is placed along its path: heading = direction of p's velocity, CG = p - d (cos, sin)
of that heading. Time derivatives are carried exactly as Taylor jets (`formation_config.jets`), so a
deep chain of followers costs no accuracy to numerical differentiation; the only truncation is in
the 4th derivative of a follower's heading, exact on lines and circles.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_config import instant, jets
from formation_config.jets import Jet
from formation_config.model import LL, Formation, Leader, LPsi, Vessel
from vessel.model.dynamics import HullState

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Track:
    """One node of the steady formation sampled at times `t` [s] (global NED, SI units).

    cg_*: the CG (for a virtual leader, its trajectory point). point_*: the control point (equal to
    the CG for a virtual leader). heading, yaw_rate: of the hull. realisable: False where an l-l
    relation has no solution at that sample.
    """

    id: str
    virtual: bool
    t: FloatArray
    cg_x: FloatArray
    cg_y: FloatArray
    heading: FloatArray
    yaw_rate: FloatArray
    point_x: FloatArray
    point_y: FloatArray
    point_x_dot: FloatArray
    point_y_dot: FloatArray
    point_x_ddot: FloatArray
    point_y_ddot: FloatArray
    realisable: NDArray[np.bool_]

    @property
    def point_speed(self) -> FloatArray:
        return np.hypot(self.point_x_dot, self.point_y_dot)


@dataclass(frozen=True, slots=True)
class NodeJet:
    """A node's CG and heading as Taylor jets (over a grid of instants, or at one instant)."""

    cg_x: Jet
    cg_y: Jet
    heading: Jet


def evaluation_order(formation: Formation) -> list[Vessel]:
    """Vessels whose leaders all exist and are acyclically reachable, in topological order."""
    known = {leader.id for leader in formation.leaders}
    pending = {v.id: v for v in formation.vessels}
    if len(pending) != len(formation.vessels) or known & set(pending):
        return []  # duplicate ids: the graph is not defined
    waiting = {v.id: {x for x in v.follow.leaders if x not in known} for v in formation.vessels}
    users: dict[str, list[str]] = {}
    for vid, needs in waiting.items():
        for need in needs:
            users.setdefault(need, []).append(vid)
    ready = deque(sorted(vid for vid, needs in waiting.items() if not needs))
    order: list[Vessel] = []
    while ready:
        vid = ready.popleft()
        vessel = pending[vid]
        if isinstance(vessel.follow, LL) and (len(vessel.follow.leaders) != 2
                                              or len(vessel.follow.l_m) != 2):
            continue  # malformed relation: the structure checks report it
        if isinstance(vessel.follow, LPsi) and vessel.follow.extra_leaders:
            continue
        order.append(vessel)
        for user in users.get(vid, []):
            waiting[user].discard(vid)
            if not waiting[user]:
                ready.append(user)
    return order


def _point(vessel: Vessel, nodes: Mapping[str, NodeJet]) -> tuple[Jet, Jet, NDArray[np.bool_]]:
    follow = vessel.follow
    if isinstance(follow, LPsi):
        lead = nodes[follow.leader]
        sin, cos = (lead.heading + follow.psi_rad).sin_cos()
        px = lead.cg_x + cos * follow.l_m
        py = lead.cg_y + sin * follow.l_m
        return px, py, np.ones(px.value.shape, dtype=bool)
    assert isinstance(follow, LL)
    first, second = nodes[follow.leaders[0]], nodes[follow.leaders[1]]
    l13, l23 = follow.l_m[0], follow.l_m[1]
    ex = second.cg_x - first.cg_x
    ey = second.cg_y - first.cg_y
    dist = (ex * ex + ey * ey).sqrt()
    degenerate = dist.value < 1e-12
    dist.c[0] = np.where(degenerate, 1.0, dist.c[0])
    ux, uy = ex / dist, ey / dist
    along = (dist * dist + (l13 * l13 - l23 * l23)) / (dist * 2.0)
    h2 = (along * along - l13 * l13) * -1.0
    realisable = (h2.value > 1e-12) & ~degenerate
    h2.c[:, ~realisable] = 0.0
    h2.c[0] = np.where(realisable, h2.c[0], 1.0)
    h = h2.sqrt()
    h.c[:, ~realisable] = 0.0
    sign = 1.0 if follow.side == "right" else -1.0
    # Right of the direction (ux, uy) in NED is (-uy, ux).
    px = first.cg_x + along * ux - h * uy * sign
    py = first.cg_y + along * uy + h * ux * sign
    return px, py, realisable


def leader_node(leader: Leader, t: FloatArray) -> tuple[Track, NodeJet]:
    """A virtual leader's track and jets at the times `t`."""
    s = leader.trajectory.sample(t)
    speed = s.speed
    along = (s.x_dot * s.x_ddot + s.y_dot * s.y_ddot) / np.where(speed > 0.0, speed, 1.0)
    sin, cos = jets.from_derivatives(s.theta, s.r, s.r_dot, order=jets.ORDER - 1).sin_cos()
    u = jets.from_derivatives(speed, along, order=jets.ORDER - 1)
    x = (u * cos).integral(s.x)
    y = (u * sin).integral(s.y)
    x.c[2], y.c[2] = 0.5 * s.x_ddot, 0.5 * s.y_ddot  # exact, whatever the truncation above
    track = Track(
        id=leader.id, virtual=True, t=t, cg_x=s.x, cg_y=s.y, heading=s.theta, yaw_rate=s.r,
        point_x=s.x, point_y=s.y, point_x_dot=s.x_dot, point_y_dot=s.y_dot,
        point_x_ddot=s.x_ddot, point_y_ddot=s.y_ddot, realisable=np.ones_like(t, dtype=bool),
    )
    heading = jets.from_derivatives(s.theta, s.r, s.r_dot)
    return track, NodeJet(x, y, heading)


def follower_node(vessel: Vessel, nodes: Mapping[str, NodeJet]) -> tuple[NodeJet, Jet, Jet, NDArray[np.bool_]]:
    """A vessel's steady node from its leaders' nodes: its jets, its control point's jets (x, y) and
    where its relation is realisable. The hull lies along the control point's path."""
    px, py, realisable = _point(vessel, nodes)
    vx, vy = px.derivative(), py.derivative()
    moving = np.hypot(vx.value, vy.value) > 1e-9
    with np.errstate(divide="ignore", invalid="ignore"):  # a point at rest has no direction: fallback below
        heading = jets.atan2(vy, vx).padded(jets.ORDER)
    fallback = nodes[vessel.follow.leaders[0]].heading
    heading.c[:, ~moving] = fallback.c[:, ~moving]
    sin, cos = heading.sin_cos()
    d = vessel.settings.d_m
    return NodeJet(px - cos * d, py - sin * d, heading), px, py, realisable


def steady_tracks(formation: Formation, t: ArrayLike) -> dict[str, Track]:
    """Every evaluable node of the steady formation at the times `t`."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    tracks: dict[str, Track] = {}
    nodes: dict[str, NodeJet] = {}
    for leader in formation.leaders:
        tracks[leader.id], nodes[leader.id] = leader_node(leader, t)
    for vessel in evaluation_order(formation):
        node, px, py, realisable = follower_node(vessel, nodes)
        nodes[vessel.id] = node
        heading = node.heading
        tracks[vessel.id] = Track(
            id=vessel.id, virtual=False, t=t, cg_x=node.cg_x.value, cg_y=node.cg_y.value,
            heading=heading.value, yaw_rate=heading.rate,
            point_x=px.value, point_y=py.value, point_x_dot=px.rate, point_y_dot=py.rate,
            point_x_ddot=px.acceleration, point_y_ddot=py.acceleration, realisable=realisable,
        )
    return tracks


@dataclass(frozen=True, slots=True)
class NodeState:
    """One node of the steady formation at one instant (SI units, global NED)."""

    id: str
    virtual: bool
    cg: tuple[float, float]
    heading: float
    yaw_rate: float
    point: tuple[float, float]
    point_velocity: tuple[float, float]
    point_acceleration: tuple[float, float]
    realisable: bool

    @property
    def speed(self) -> float:
        return math.hypot(*self.point_velocity)


def steady_at(formation: Formation, t: float) -> dict[str, NodeState]:
    """The steady formation at time `t`, on plain floats (`formation_config.instant`: the same
    numbers as the references the nodes build, and those of `steady_tracks` to rounding)."""
    out: dict[str, NodeState] = {}
    nodes: dict[str, instant.Reference] = {}
    for leader in formation.leaders:
        s = instant.sample_at(leader.trajectory, t)
        nodes[leader.id] = instant.leader_instant(leader, s)
        out[leader.id] = NodeState(leader.id, True, (s.x, s.y), s.theta, s.r, (s.x, s.y), (s.x_dot, s.y_dot),
                                   (s.x_ddot, s.y_ddot), True)
    for vessel in evaluation_order(formation):
        node, px, py, realisable = instant.follower_instant(vessel, nodes)
        nodes[vessel.id] = node
        h = node.heading
        out[vessel.id] = NodeState(vessel.id, False, (node.cg_x[0], node.cg_y[0]), h[0], h[1], (px[0], py[0]),
                                   (px[1], py[1]), (2.0 * px[2], 2.0 * py[2]), realisable)
    return out


START_OFFSET_M = (-1.0, 0.5)  # ahead (negative: behind) and to starboard of the steady place [m]
START_SPEED_MPS = 0.3


def _offset(place: NodeState, offset_m: tuple[float, float], speed_mps: float) -> HullState:
    ahead, right = offset_m
    c, sn = math.cos(place.heading), math.sin(place.heading)
    return HullState(place.cg[0] + ahead * c - right * sn, place.cg[1] + ahead * sn + right * c,
                     place.heading, speed_mps, 0.0, 0.0)


def start_pose(formation: Formation, vessel_id: str, offset_m: tuple[float, float] = START_OFFSET_M,
               speed_mps: float = START_SPEED_MPS) -> HullState:
    """Where a hull starts: by default 1 m behind and 0.5 m to starboard of its steady place at
    t = 0, on the steady heading, at `speed_mps` forward and no sway or yaw rate."""
    return _offset(steady_at(formation, 0.0)[vessel_id], offset_m, speed_mps)


def start_poses(formation: Formation, offset_m: tuple[float, float] = START_OFFSET_M,
                speed_mps: float = START_SPEED_MPS) -> dict[str, HullState]:
    """`start_pose` of every vessel of the formation, by id."""
    steady = steady_at(formation, 0.0)
    return {vessel.id: _offset(steady[vessel.id], offset_m, speed_mps) for vessel in formation.vessels}
