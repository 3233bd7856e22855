"""The rules of the road for the fleet as one vessel: which encounter a contact is, and what to do.

The formation meets another craft as one power-driven vessel (the collision regulations, rules
13-17), its hulls the points of one rigid group moving at the fleet's velocity:

- *overtaken* (rule 13): the contact comes up from more than 22.5 deg abaft the fleet's beam
  (relative bearing beyond 112.5 deg either side): the contact keeps clear, the fleet stands on;
- *overtaking* (rule 13): the fleet comes up on the contact from more than 22.5 deg abaft the
  contact's beam, or on a craft that is not making way (slower than `STOPPED_MPS`): the fleet gives way;
- *head-on* (rule 14): courses reciprocal within `HEAD_ON_RAD` and the contact within `HEAD_ON_RAD`
  of the fleet's bow: both alter to starboard, so the fleet gives way by a turn to starboard;
- *crossing* (rule 15): the vessel that has the other on her own starboard side keeps out of the
  way: a contact to starboard makes the fleet the give-way vessel, one to port the stand-on.

A risk of collision (rule 7) is a closest point of approach inside the room (`room_m`) within
`RISK_HORIZON_S`, the contact predicted at constant course and speed from its last report, its room
growing with the time ahead at `DOUBT_MPS` (it may turn, its report is old). The give-way fleet
acts early and substantially (rule 16, rule 8: an alteration large enough to be readily apparent,
at least `LEAST_ALTERATION_RAD`): the smallest alteration to starboard, at the plan's speed where it
can and slower where it must, that clears every hull by the room over the horizon. The stand-on
fleet keeps its course and speed (rule 17(a)) until the last moment: the decision at which acting
`LAST_MOMENT_DELAY_S` later would no longer clear, when it acts alone (rule 17(b)), and not by a
turn to port for a contact on its own port side (rule 17(c)).

Every function is pure and on plain numbers, so that every process that has the same reports makes
the same decision; numpy evaluates a candidate's whole track at once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from swarm.core.contacts import Contact
from swarm.core.smooth_steps import Course

HEAD_ON_RAD = math.radians(15.0)  # reciprocal within this, and the contact within this of the bow
ABAFT_BEAM_RAD = math.radians(112.5)  # 22.5 deg abaft the beam (rule 13)
STOPPED_MPS = 0.1  # a craft slower than this is not making way: the fleet keeps clear of it
RISK_HORIZON_S = 120.0  # a closest approach within this is a risk of collision [s]
DOUBT_MPS = 0.05  # the room kept from a contact grows this fast with the time ahead [m/s]
LEAST_ALTERATION_RAD = math.radians(30.0)  # readily apparent (rule 8(b))
LAST_MOMENT_DELAY_S = 6.0  # the stand-on fleet acts when acting this much later would not clear [s]
CLEAR_BUFFER_M = 1.0  # ... by this much more: a manoeuvre is judged to clear with this to spare [m]
MAX_ACCEL_MPS2 = 0.05  # the fleet changes its speed no faster than this [m/s^2]
STEP_S = 1.0  # the tracks are compared this often [s]
BEYOND_S = 240.0  # ... and beyond the horizon in closed form, this much further [s]
MIN_SPEED_MPS = 0.25  # the fleet keeps steerage way
HULL_SPEED_SHARE = 0.7  # a hull turning with the fleet keeps within this share of its top speed
MAX_TURN_RATE_RAD_S = 0.15
MIN_TURN_RATE_RAD_S = 0.005


class Situation(Enum):
    HEAD_ON = "head-on"
    CROSSING_GIVE_WAY = "crossing from starboard"
    CROSSING_STAND_ON = "crossing from port"
    OVERTAKING = "overtaking"
    OVERTAKEN = "being overtaken"

    @property
    def gives_way(self) -> bool:
        return self in (Situation.HEAD_ON, Situation.CROSSING_GIVE_WAY, Situation.OVERTAKING)


def wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def situation(centre: tuple[float, float], velocity: tuple[float, float], contact: Contact) -> Situation:
    """The encounter a contact is for the fleet at `centre` moving at `velocity` (earth, NED)."""
    course = math.atan2(velocity[1], velocity[0])
    bearing = wrap(math.atan2(contact.y - centre[1], contact.x - centre[0]) - course)  # + to starboard
    if abs(bearing) > ABAFT_BEAM_RAD:
        return Situation.OVERTAKEN
    if contact.speed_mps < STOPPED_MPS:
        return Situation.OVERTAKING
    aspect = wrap(math.atan2(centre[1] - contact.y, centre[0] - contact.x) - contact.course_rad)
    if abs(aspect) > ABAFT_BEAM_RAD:
        return Situation.OVERTAKING
    if abs(wrap(contact.course_rad - course - math.pi)) < HEAD_ON_RAD and abs(bearing) < HEAD_ON_RAD:
        return Situation.HEAD_ON
    return Situation.CROSSING_GIVE_WAY if bearing > 0.0 else Situation.CROSSING_STAND_ON


STRAIGHT, PLAN_SPEED = Course(0.0), Course(1.0)  # the plan's course and speed, no step under way


@dataclass(frozen=True, slots=True)
class FleetMotion:
    """The fleet now, as one rigid group turning about its virtual leaders' mean point (`pivot`):
    its hulls' control points [m] and each hull's control distance d [m] (its CG is d behind the
    point, along the course), the plan's velocity [m/s], the course alteration from the plan's
    [rad] (+ to starboard) and the speed factor, each with the steps under way (times from now),
    and the slowest boat's top speed [m/s]."""

    points: tuple[tuple[float, float], ...]
    d_m: tuple[float, ...]
    pivot: tuple[float, float]
    plan_velocity: tuple[float, float]
    turn: Course = STRAIGHT
    speed: Course = PLAN_SPEED
    top_speed_mps: float = 1.0

    @property
    def reach_m(self) -> float:
        """The outermost hull's distance from the pivot [m]."""
        return max((math.hypot(p[0] - self.pivot[0], p[1] - self.pivot[1]) for p in self.points), default=0.0)

    def turn_rate_rad_s(self, speed_factor: float) -> float:
        """How fast the formation may turn at a speed factor: its outermost hull keeps between
        steerage and `HULL_SPEED_SHARE` of its top speed."""
        speed = math.hypot(*self.plan_velocity) * speed_factor
        room = min(HULL_SPEED_SHARE * self.top_speed_mps - speed, speed - MIN_SPEED_MPS)
        return max(MIN_TURN_RATE_RAD_S, min(MAX_TURN_RATE_RAD_S, room / max(self.reach_m, 1e-6)))

    @property
    def turn_rad(self) -> float:
        return self.turn.jet(0.0)[0]

    @property
    def speed_factor(self) -> float:
        return self.speed.jet(0.0)[0]

    @property
    def centre(self) -> tuple[float, float]:
        n = max(1, len(self.points))
        return sum(p[0] for p in self.points) / n, sum(p[1] for p in self.points) / n

    @property
    def velocity(self) -> tuple[float, float]:
        c, n = math.cos(self.turn_rad), math.sin(self.turn_rad)
        vx, vy = self.plan_velocity
        return self.speed_factor * (c * vx - n * vy), self.speed_factor * (n * vx + c * vy)

    @property
    def course(self) -> float:
        return math.atan2(self.plan_velocity[1], self.plan_velocity[0])

    def steered(self, manoeuvre: Manoeuvre, after_s: float) -> tuple[Course, Course]:
        """The course alteration and the speed factor with a step to `manoeuvre` from `after_s`
        (the turn as fast as the formation can turn at the lower of the two speeds)."""
        speed = max(math.hypot(*self.plan_velocity), 1e-9)
        rate = self.turn_rate_rad_s(min(self.speed.target, manoeuvre[1]))
        return (self.turn.then(manoeuvre[0], after_s, rate),
                self.speed.then(manoeuvre[1], after_s, MAX_ACCEL_MPS2 / speed))


Manoeuvre = tuple[float, float]  # (course altered from the plan's [rad], + to starboard; speed factor)


def room_of(contact: Contact, min_separation_m: float, margin_m: float) -> float:
    """The distance [m] every hull keeps from a contact's reported position: the separation, the
    margin and half the contact's length (its reported position is somewhere on its hull)."""
    return min_separation_m + margin_m + 0.5 * (contact.length_m or 0.0)


FloatArray = NDArray[np.float64]
_TIMES = np.arange(0.0, RISK_HORIZON_S + 1e-9, STEP_S)


def margin(fleet: FleetMotion, manoeuvre: Manoeuvre | None, after_s: float, contact: Contact, room_m: float,
           beyond: bool = True) -> tuple[float, float]:
    """The least (distance - room) [m] of any hull's CG from the contact over the horizon, and when
    [s]: the fleet going on as it is (its steps under way) and, unless `manoeuvre` is None, coming
    to it from `after_s` by another step; the hulls turning with it about the pivot and each CG d
    behind its point along the course; and, if `beyond`, on at the last velocities for `BEYOND_S`
    more (a manoeuvre must clear, not only put the meeting off)."""
    t = _TIMES
    turn_course, speed_course = (fleet.turn, fleet.speed) if manoeuvre is None else fleet.steered(manoeuvre, after_s)
    turn, factor = turn_course.along(t), speed_course.along(t)
    course = fleet.course + turn
    speed = math.hypot(*fleet.plan_velocity) * factor
    vx, vy = speed * np.cos(course), speed * np.sin(course)
    # the pivot's way: the trapezoid rule on the grid
    px = np.concatenate(([0.0], np.cumsum(0.5 * (vx[1:] + vx[:-1]) * STEP_S)))
    py = np.concatenate(([0.0], np.cumsum(0.5 * (vy[1:] + vy[:-1]) * STEP_S)))
    swing = turn - turn[0]
    cs, sn = np.cos(swing), np.sin(swing)
    hx, hy = np.cos(course), np.sin(course)
    cvx, cvy = contact.speed_mps * math.cos(contact.course_rad), contact.speed_mps * math.sin(contact.course_rad)
    cx, cy = contact.x + cvx * t, contact.y + cvy * t
    need = room_m + DOUBT_MPS * t
    least, when = math.inf, 0.0
    ox, oy = fleet.pivot
    for (qx, qy), d in zip(fleet.points, fleet.d_m, strict=True):
        rx, ry = qx - ox, qy - oy
        gx = ox + px + cs * rx - sn * ry - d * hx
        gy = oy + py + sn * rx + cs * ry - d * hy
        gap = np.hypot(cx - gx, cy - gy) - need
        k = int(np.argmin(gap))
        if float(gap[k]) < least:
            least, when = float(gap[k]), float(t[k])
        if not beyond:
            continue
        # Beyond the horizon both go straight on: the rest of the approach in closed form (a fleet
        # that only slows down still meets a craft ahead of it, later).
        rx, ry = float(cx[-1] - gx[-1]), float(cy[-1] - gy[-1])
        wx, wy = cvx - float(vx[-1]), cvy - float(vy[-1])
        gap_after, tau = approach(rx, ry, wx, wy, BEYOND_S)
        gap_after -= room_m + DOUBT_MPS * (float(t[-1]) + tau)
        if gap_after < least:
            least, when = gap_after, float(t[-1]) + tau
    return least, when


def approach(rx: float, ry: float, wx: float, wy: float, horizon_s: float) -> tuple[float, float]:
    """The least distance [m] of a relative position (rx, ry) moving at (wx, wy) from the origin
    over [0, horizon_s], and when [s]."""
    w2 = wx * wx + wy * wy
    t = 0.0 if w2 < 1e-12 else min(horizon_s, max(0.0, -(rx * wx + ry * wy) / w2))
    return math.hypot(rx + wx * t, ry + wy * t), t


def at_risk(fleet: FleetMotion, contact: Contact, room_m: float) -> bool:
    """A risk of collision: the room entered within `RISK_HORIZON_S` as the fleet goes."""
    return margin(fleet, None, 0.0, contact, room_m, beyond=False)[0] < 0.0


def candidates(fleet: FleetMotion, must_turn: bool, starboard_only: bool, max_speed_mps: float,
               alterations_deg: Sequence[float] = (30, 45, 60, 75, 90, 110, 130),
               speed_factors: Sequence[float] = (1.0, 0.6, 0.35, 1.3)) -> list[tuple[float, Manoeuvre]]:
    """The manoeuvres the fleet may take, each with its cost, cheapest first: an alteration of
    the plan's course (to starboard; to port too unless `starboard_only`) with a change of speed,
    and, unless it `must_turn`, a change of speed alone."""
    speed = math.hypot(*fleet.plan_velocity)
    out: list[tuple[float, Manoeuvre]] = []
    factors = [f for f in speed_factors if MIN_SPEED_MPS <= speed * f <= max_speed_mps] or [1.0]
    turns = [(sign, deg) for sign in ((1.0,) if starboard_only else (1.0, -1.0)) for deg in alterations_deg]
    if not must_turn:
        turns.append((1.0, 0.0))
    for sign, deg in turns:
        for f in factors:
            if deg == 0.0 and f == 1.0:
                continue
            cost = deg / 90.0 + 1.5 * abs(f - 1.0) + (0.5 if sign < 0 else 0.0)
            out.append((cost, (sign * math.radians(deg), f)))
    out.sort(key=lambda c: c[0])
    return out


def choose(fleet: FleetMotion, contacts: Sequence[tuple[Contact, float]], after_s: float, must_turn: bool,
           starboard_only: bool, max_speed_mps: float) -> tuple[Manoeuvre, float]:
    """The cheapest manoeuvre that clears every (contact, room) by `CLEAR_BUFFER_M`, taken after
    `after_s`; where none does, the one with the most room. Returns it and its least margin [m]."""
    best: tuple[float, float, Manoeuvre] | None = None  # (-margin, cost, manoeuvre)
    for cost, m in candidates(fleet, must_turn, starboard_only, max_speed_mps):
        least = min(margin(fleet, m, after_s, c, room)[0] for c, room in contacts)
        if least >= CLEAR_BUFFER_M:
            return m, least
        if best is None or -least < best[0]:
            best = (-least, cost, m)
    assert best is not None
    return best[2], -best[0]


def passed(fleet: FleetMotion, contact: Contact, room_m: float) -> bool:
    """The contact is past: every hull opening from it at the fleet's velocity, and clear of its room."""
    cvx, cvy = contact.speed_mps * math.cos(contact.course_rad), contact.speed_mps * math.sin(contact.course_rad)
    vx, vy = fleet.velocity
    wx, wy = cvx - vx, cvy - vy
    hx, hy = math.cos(fleet.course + fleet.turn_rad), math.sin(fleet.course + fleet.turn_rad)
    for (px, py), d in zip(fleet.points, fleet.d_m, strict=True):
        rx, ry = contact.x - (px - d * hx), contact.y - (py - d * hy)
        if rx * wx + ry * wy < 0.0 or math.hypot(rx, ry) < room_m:
            return False
    return True
