"""Giving way to the boats a follower can see, its leaders, while it steers by course and speed.

Course keeping (init) and rejoin steer toward a heading at a speed. Before they do, the velocity
they are about to ask for is checked against every hull they keep clear of (their leaders that are
boats, and the boats, lost hulls and hazards they are told of): the closest point of approach
(CPA) of the two CGs within `horizon_s`, the hull at constant velocity and the boat along the way
it would take: it cannot turn at once, so it swings to the new heading at `turn_rate_rad_s` and
only then runs straight. Where one would come nearer
than its room (the minimum separation plus `clear_margin_m`, plus the hull's own `extra_m`: a lost
boat's growing doubt, a buoy's radius), a velocity is chosen from a fan of candidates (headings
every `heading_step_rad` round the compass, each at steerage speed, the wanted speed and the top
speed): the one nearest the wanted velocity that keeps every room, or, where none does, the one
that keeps the most. Where the boat is already inside a room (a lost hull's grows with its
doubt; neighbours in a formation may fly nearer than the separation plus the margin), the room
asks only that the boat come no nearer than it is, down to the separation plus half the margin:
running from every room at full speed would carry the boat into the others. Where the boat already
heads to one side of the wanted heading, a candidate on the other side costs `side_cost_mps`
more: with a hull dead ahead the two sides cost alike, and a boat that picked one side on a tick
and the other on the next would go straight on. This is the velocity-obstacle idea in its simplest
form; it needs no other process, so it runs on every node. A boat with no reverse cannot stop
short, so the fan has no speed below steerage.

Formation mode needs no such rule: its planned distances move monotonically from where they were to
the slot's (`vessel.control.planner`). Boats that are not a vessel's leaders are out of its sight;
the supervisor, which sees them all, reports any pair that comes too close.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

from vessel.model.dynamics import BodyForces, HullState
from vessel.model.geometry import PointKinematics, control_point_velocity, wrap_angle
from vessel.model.hazards import Hazard


class Keep(NamedTuple):
    """A hull a boat is told to keep clear of (by the supervisor's traffic rule, or by a hazard of
    the file): by name, its kinematics now, the room to keep beyond the separation, and whether it
    is a conflict (a closest approach inside the separation plus that room: the boat leaves
    formation for it) or only a hull near enough that a boat already manoeuvring steers round it."""

    name: str
    at: PointKinematics
    extra_m: float = 0.0
    conflict: bool = True
    by: str = "supervisor"  # who named it: the supervisor, or the boat's own look-out (`swarm.core.neighbours`)


CLEAR_MARGIN_M = 1.0  # giving way keeps this much beyond the formation's minimum separation [m]
NEAR_ROOM_M = 0.6  # a hull only near (not a conflict) is kept this much beyond the separation [m]
HAZARD_HORIZON_S = 8.0  # how far ahead a boat looks for a hazard [s], as far as giving way looks
HAZARD_AHEAD_M = 1.0  # a boat starts keeping clear this much beyond the separation (the hazard is known) [m]
HAZARD_RELEASE_M = 1.0  # ... and goes on until this much further [m]


@dataclass(frozen=True, slots=True)
class GiveWaySettings:
    clear_margin_m: float = CLEAR_MARGIN_M
    horizon_s: float = 8.0  # how far ahead a closest approach counts [s]
    heading_step_rad: float = math.radians(15.0)
    steerage_mps: float = 0.25  # the least speed at which the rudder still turns the boat
    max_speed_mps: float = 0.9
    side_cost_mps: float = 0.3  # the cost of a candidate on the other side of the wanted heading [m/s]
    side_after_rad: float = math.radians(5.0)  # ... once the boat heads this far off the wanted heading
    turn_rate_rad_s: float = math.radians(25.0)  # how fast the boat swings to a new heading (it reaches 40-50 deg/s)
    turn_step_s: float = 0.5  # the swing is sampled this often [s]


def approach(rx: float, ry: float, wx: float, wy: float, horizon_s: float) -> tuple[float, float]:
    """The least distance [m] of a relative position (rx, ry) moving at (wx, wy) from the origin
    over [0, horizon_s], and when [s]."""
    w2 = wx * wx + wy * wy
    t = 0.0 if w2 < 1e-12 else min(horizon_s, max(0.0, -(rx * wx + ry * wy) / w2))
    return math.hypot(rx + wx * t, ry + wy * t), t


def closest_approach(own_x: float, own_y: float, vx: float, vy: float, other: PointKinematics,
                     horizon_s: float) -> float:
    """The least distance [m] between a point at (own_x, own_y) moving at (vx, vy) and `other`
    moving at its own velocity, over [0, horizon_s]."""
    return approach(other.x - own_x, other.y - own_y, other.x_dot - vx, other.y_dot - vy, horizon_s)[0]


class Push(NamedTuple):
    """A steady force on the boat in the earth frame [N] (its disturbance estimate, turned from
    the body frame) and its sway damping d22 [kg/s]: on a heading theta the boat is set aside at
    the force's component across theta over d22 (its surge component the speed loop takes up)."""

    x_n: float
    y_n: float
    d22: float

    @classmethod
    def of(cls, own: HullState, force: BodyForces, d22: float) -> Push:
        c, s = math.cos(own.theta), math.sin(own.theta)
        return cls(force.surge_n * c - force.sway_n * s, force.surge_n * s + force.sway_n * c, d22)

    def set_aside(self, theta: float) -> tuple[float, float]:
        """The drift velocity [m/s] on the heading `theta`."""
        nx, ny = -math.sin(theta), math.cos(theta)
        k = (self.x_n * nx + self.y_n * ny) / self.d22
        return k * nx, k * ny


NO_PUSH = Push(0.0, 0.0, 1.0)


def give_way(own: HullState, heading_rad: float, speed_mps: float, leaders: Sequence[PointKinematics],
             min_separation_m: float | None, settings: GiveWaySettings = GiveWaySettings(),
             extra_m: Sequence[float] = (), push: Push = NO_PUSH) -> tuple[float, float]:
    """The heading [rad] and speed [m/s] to steer instead of (`heading_rad`, `speed_mps`) so as to
    keep clear of every hull in `leaders` (see the module docstring), the k-th by `extra_m[k]` more
    than the separation where given; the wanted ones where they already do, or where there is no
    separation to keep (None). `push`: the steady force that sets the boat aside on each heading
    (its disturbance estimate): the hulls it keeps clear of are set aside too, and their measured
    velocities say so, so a boat that left its own out would see neighbours closing that are not."""
    if min_separation_m is None or not leaders:
        return heading_rad, speed_mps
    clears = [min_separation_m + settings.clear_margin_m + (extra_m[k] if k < len(extra_m) else 0.0)
              for k in range(len(leaders))]

    # A hull already nearer than its room (a lost hull's room grows with its doubt, a formation's
    # neighbours fly nearer than the separation plus the margin) asks only that the boat come no
    # nearer than it is, down to the separation plus half the margin (`floor`): fleeing every room
    # at full speed would carry the boat into the others.
    floor = min_separation_m + 0.5 * settings.clear_margin_m
    clears = [min(c, max(floor, math.hypot(q.x - own.x, q.y - own.y))) for q, c in zip(leaders, clears, strict=True)]
    # The boat cannot turn at once: it swings to a new heading at `turn_rate_rad_s`, its speed
    # going from what it is to the new one meanwhile, and only then goes straight. Each velocity is
    # judged along that way: sampled every `turn_step_s` through the swing, then the closest
    # approach of the straight run that follows.
    u0 = math.hypot(*control_point_velocity(own, 0.0))
    horizon = settings.horizon_s

    def room(heading: float, speed: float) -> float:
        """The least distance beyond what each hull asks for along the way (negative: inside it)."""
        delta = wrap_angle(heading - own.theta)
        swing = min(horizon, abs(delta) / settings.turn_rate_rad_s)
        x, y, t, least = own.x, own.y, 0.0, math.inf
        dt = settings.turn_step_s
        while t < swing:
            step = min(dt, swing - t)
            mid = t + 0.5 * step
            theta = own.theta + math.copysign(settings.turn_rate_rad_s * mid, delta)
            v = u0 + (speed - u0) * mid / swing
            ax, ay = push.set_aside(theta)
            x, y = x + (v * math.cos(theta) + ax) * step, y + (v * math.sin(theta) + ay) * step
            t += step
            least = min(least, min(math.hypot(q.x + q.x_dot * t - x, q.y + q.y_dot * t - y) - c
                                   for q, c in zip(leaders, clears, strict=True)))
        ax, ay = push.set_aside(heading)
        vx, vy = speed * math.cos(heading) + ax, speed * math.sin(heading) + ay
        if horizon > t:
            least = min(least, min(
                approach(q.x + q.x_dot * t - x, q.y + q.y_dot * t - y, q.x_dot - vx, q.y_dot - vy, horizon - t)[0] - c
                for q, c in zip(leaders, clears, strict=True)))
        return least

    if room(heading_rad, speed_mps) >= 0.0:
        return heading_rad, speed_mps
    want_x, want_y = speed_mps * math.cos(heading_rad), speed_mps * math.sin(heading_rad)
    turned = wrap_angle(own.theta - heading_rad)
    side = 0.0 if abs(turned) < settings.side_after_rad else math.copysign(1.0, turned)
    steps = max(1, round(2.0 * math.pi / settings.heading_step_rad))
    best: tuple[float, float, float, float] | None = None  # (-room up to 0, cost, heading, speed)
    for k in range(steps):
        offset = wrap_angle(k * 2.0 * math.pi / steps)
        heading = heading_rad + offset
        other_side = side != 0.0 and offset * side < 0.0
        for speed in (min(speed_mps, settings.steerage_mps), speed_mps, settings.max_speed_mps):
            r = room(heading, speed)
            cost = math.hypot(speed * math.cos(heading) - want_x, speed * math.sin(heading) - want_y)
            key = (-min(r, 0.0), cost + (settings.side_cost_mps if other_side else 0.0))
            if best is None or key < best[:2]:
                best = (key[0], key[1], heading, speed)
    assert best is not None
    return wrap_angle(best[2]), best[3]


def keep_clear(hazards: tuple[Hazard, ...], x: float, y: float, vx: float, vy: float, separation_m: float,
               keeping: frozenset[str] = frozenset(),
               horizon_s: float = HAZARD_HORIZON_S) -> tuple[Keep, ...]:
    """The hazards a CG at (x, y) moving at (vx, vy) must keep clear of now, each as the points that
    stand for it (at rest) with the extra room they ask for, by the hazard's name: those whose edge
    the CG, at constant velocity over `horizon_s`, would come within `separation_m` + `HAZARD_AHEAD_M` of
    (`HAZARD_RELEASE_M` more for those in `keeping`, the ones it kept clear of on the tick before)."""
    out: list[Keep] = []
    for hazard in hazards:
        # The least distance to the edge over the horizon, where the CG is now and where it gets to
        # (a circle: the closest approach to its centre; a polygon: the two ends and the middle).
        if hazard.centre is not None:  # the centre, at rest, as seen from the boat moving at (vx, vy)
            cpa = approach(hazard.centre[0] - x, hazard.centre[1] - y, -vx, -vy, horizon_s)[0]
            least = max(0.0, cpa - hazard.radius_m)
        else:
            least = min(hazard.distance(x + vx * s, y + vy * s) for s in (0.0, 0.5 * horizon_s, horizon_s))
        bound = separation_m + HAZARD_AHEAD_M + (HAZARD_RELEASE_M if hazard.name in keeping else 0.0)
        if least < bound:
            reach = bound + HAZARD_RELEASE_M + math.hypot(vx, vy) * horizon_s + 2.0  # what a give-way fan can get to
            out += [Keep(hazard.name, PointKinematics(px, py, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), extra)
                    for px, py, extra in hazard.points_near(x, y, reach)]
    return tuple(out)


def room_of(keep: Keep) -> float:
    """The room giving way keeps from a hull beyond the separation and its margin: a conflict's own
    (a lost hull's doubt); a hull only near, less the margin but `NEAR_ROOM_M` (so a grid's 3 m lanes pass)."""
    return keep.extra_m if keep.conflict else keep.extra_m - (CLEAR_MARGIN_M - NEAR_ROOM_M)


def give_way_reason(traffic: tuple[Keep, ...], hazards: frozenset[str]) -> str:
    """The mode's reason while the boat keeps clear of boats named to it (by whom) and of hazards
    (conflicts only: a hull merely near is steered round, not left formation for)."""
    named: dict[str, set[str]] = {}
    for k in traffic:
        if k.conflict and k.name not in hazards:
            named.setdefault(k.by, set()).add(k.name)
    parts = [f"giving way to {', '.join(sorted(boats))} ({by})" for by, boats in sorted(named.items())]
    if hazards:
        parts.append(f"keeping clear of {', '.join(sorted(hazards))} (hazard)")
    return "; ".join(parts)
