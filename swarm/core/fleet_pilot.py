"""The formation gives way as one: its virtual leaders' plan is turned and slowed, and every slot follows.

A `FleetPilot` watches the contacts against the fleet (`swarm.core.rules_of_road`: which encounter,
who gives way, when the stand-on fleet must act) and answers with a `Shift`: a rigid motion of
the virtual leaders away from their plan, the same for all of them. The pivot (the hulls' centre
in the steady formation, fixed in the frame of the plan's heading) goes on at its planned velocity
turned by the course alteration and scaled by the speed factor; each leader keeps its place about
the pivot turned by the alteration, and its heading is the plan's plus the alteration. The
formation is defined about its leaders' headings (l-psi from a leader's heading, l-l from two
leaders), so the whole graph turns with them: the shape is the file's own, on the new course,
which is how the alteration to starboard is seen from the contact.

The alteration and the speed factor each move by ramped smooth steps (`swarm.core.smooth_steps`:
value, rate, acceleration and jerk continuous), the course no faster than the formation's outer
hulls can turn within their speeds and the speed no faster than `MAX_ACCEL_MPS2`. They must be
that smooth: a deep node's slot is built from its leaders' CGs and headings, and a leader's
heading from its own leaders' velocities, so a slot n hops down the graph moves with the n-th
derivative of the virtual leaders' motion (a step of 0.005 rad/s^2 in the turn's acceleration
moves the 7-vessel wedge's deepest slots by 6 m).
`swarm.core.rules_of_road` foresees the fleet's track with the same steps.

When every contact is past, the fleet steers back to its planned track (at the velocity that
takes it back over `RETURN_S`, at most `RETURN_MPS` off the plan's) unless that would bring a
contact into its room again. Decisions are taken every `DECIDE_EVERY_S` of the run on the states
of that tick alone, so that the in-process engine and every process that has the same contacts
shift the same.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from formation_config.instant import Coeffs, Reference, add, derivative, integral, mul, scale, sin_cos, sub
from formation_config.model import Formation
from formation_config.references import formation_references
from swarm.core.contacts import Contact
from swarm.core.rules_of_road import (
    CLEAR_BUFFER_M,
    LAST_MOMENT_DELAY_S,
    FleetMotion,
    Manoeuvre,
    Situation,
    at_risk,
    choose,
    margin,
    passed,
    room_of,
    situation,
    wrap,
)
from swarm.core.smooth_steps import RAMP_S, Course, cruise_s
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics

DECIDE_EVERY_S = 1.0
SWITCH_GAIN_M = 0.5  # a manoeuvre that no longer clears gives way to another only if it gains this [m]
RETURN_S = 15.0  # back to the planned track at (distance off it) / RETURN_S ...
RETURN_MPS = 0.2  # ... and at most this [m/s]
MARGIN_M = 1.0  # kept from a contact beyond the minimum separation [m] (beyond half its length)
FLEET_SPEED_SHARE = 0.7  # the fleet goes no faster than this share of its slowest boat's top speed
ON_TRACK_M = 0.5  # the fleet is back on its planned track this near it [m]


@dataclass(frozen=True, slots=True)
class Shift:
    """The virtual leaders' rigid motion from their plan: the course alteration [rad] (+ to
    starboard) and the speed factor as jets (`formation_config.instant.Coeffs`), the pivot's
    displacement from the plan's [m] now, and where the pivot is (the hulls' centre in the steady
    formation, so that the turn swings the nearest and the farthest hull alike)."""

    turn: Coeffs = (0.0, 0.0, 0.0, 0.0, 0.0)
    speed: Coeffs = (1.0, 0.0, 0.0, 0.0, 0.0)
    x: float = 0.0
    y: float = 0.0
    pivot: tuple[float, float] = (0.0, 0.0)  # from the leaders' mean: ahead, to starboard of the first's heading [m]

    @property
    def zero(self) -> bool:
        return self == NO_SHIFT


NO_SHIFT = Shift()


def shifted_references(refs: Mapping[str, Reference], shift: Shift) -> dict[str, Reference]:
    """The virtual leaders' references moved by the shift (the module docstring; the `moved` of
    `formation_config.references.formation_references`)."""
    n = float(len(refs))
    k = len(shift.turn)
    zero: Coeffs = (0.0,) * k
    px, py = zero, zero
    for ref in refs.values():
        px, py = add(px, ref.cg_x), add(py, ref.cg_y)
    px, py = scale(px, 1.0 / n), scale(py, 1.0 / n)
    sn, cs = sin_cos(next(iter(refs.values())).heading)
    ahead, right = shift.pivot
    px, py = add(px, sub(scale(cs, ahead), scale(sn, right))), add(py, add(scale(sn, ahead), scale(cs, right)))
    vx, vy = derivative(px), derivative(py)
    sn, cs = sin_cos(shift.turn[:-1])
    f = shift.speed[:-1]
    moved_vx = mul(f, sub(mul(cs, vx), mul(sn, vy)))
    moved_vy = mul(f, add(mul(sn, vx), mul(cs, vy)))
    ox, oy = integral(sub(moved_vx, vx), shift.x), integral(sub(moved_vy, vy), shift.y)
    sn, cs = sin_cos(shift.turn)
    out = {}
    for key, ref in refs.items():
        rx, ry = sub(ref.cg_x, px), sub(ref.cg_y, py)
        out[key] = Reference(add(add(px, ox), sub(mul(cs, rx), mul(sn, ry))),
                             add(add(py, oy), add(mul(sn, rx), mul(cs, ry))), add(ref.heading, shift.turn))
    return out


def body_of(k: PointKinematics) -> tuple[HullState, BodyAcceleration]:
    """A CG's body state and accelerations from its kinematics in the earth frame (the inverse of
    `vessel.model.geometry.leader_kinematics`)."""
    c, s = math.cos(k.theta), math.sin(k.theta)
    u, v, r = c * k.x_dot + s * k.y_dot, -s * k.x_dot + c * k.y_dot, k.theta_dot
    return (HullState(k.x, k.y, k.theta, u, v, r),
            BodyAcceleration(c * k.x_ddot + s * k.y_ddot + v * r, -s * k.x_ddot + c * k.y_ddot - u * r, k.theta_ddot))


def pivot_of(formation: Formation) -> tuple[float, float]:
    """The hulls' centre (control points) in the steady formation, from the virtual leaders' mean
    point, ahead and to starboard of the first leader's heading [m] (at the plan's start)."""
    refs, slots = formation_references(formation, 0.0)
    leaders = [refs[x.id] for x in formation.leaders if x.id in refs]
    if not slots or not leaders:
        return (0.0, 0.0)
    mx = sum(r.cg_x[0] for r in leaders) / len(leaders)
    my = sum(r.cg_y[0] for r in leaders) / len(leaders)
    cx = sum(p[0] for p in slots.values()) / len(slots) - mx
    cy = sum(p[1] for p in slots.values()) / len(slots) - my
    h = leaders[0].heading[0]
    return (cx * math.cos(h) + cy * math.sin(h), -cx * math.sin(h) + cy * math.cos(h))


@dataclass
class Encounter:
    """One contact's encounter with the fleet, as the pilot judged it."""

    contact: str
    situation: Situation
    detected_t: float
    acted_t: float | None = None
    passed_t: float | None = None
    last_moment: bool = False
    least_margin_m: float = math.inf  # the least margin a decision foresaw [m]

    def row(self) -> dict[str, object]:
        return {"contact": self.contact, "situation": self.situation.value,
                "role": "give-way" if self.situation.gives_way else "stand-on",
                "detected_s": self.detected_t, "acted_s": self.acted_t, "passed_s": self.passed_t,
                "last_moment": self.last_moment,
                "least_margin_m": None if math.isinf(self.least_margin_m) else self.least_margin_m}


@dataclass
class FleetPilot:
    """The fleet's give-way decisions and the shift they give (the module docstring)."""

    formation: Formation
    margin_m: float = MARGIN_M
    encounters: list[Encounter] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.dt = 1.0 / self.formation.rate_hz
        self.every = max(1, round(DECIDE_EVERY_S * self.formation.rate_hz))
        speeds = [v.settings.max_speed_mps for v in self.formation.vessels]
        self.top_speed_mps = min(speeds) if speeds else 1.0
        self.max_speed_mps = FLEET_SPEED_SHARE * self.top_speed_mps
        self.separation_m = self.formation.checks.min_separation_m
        self._open: dict[str, Encounter] = {}
        self._chosen: Manoeuvre | None = None  # what the fleet keeps to while giving way
        self._starboard_only = True  # ... and whether it may turn only to starboard (rule 17(c))
        self._target: Manoeuvre = (0.0, 1.0)
        self._turn, self._speed = Course(0.0), Course(1.0)  # on the run's clock
        self._x = self._y = 0.0
        self._ticks = 0
        self._t = 0.0
        self._moved = False
        self._returning: tuple[float, float, float] | None = None  # towards the track: direction, speed [m/s]
        self.events: list[tuple[float, str, str, str]] = []  # (t, level, code, text): what a crew is told
        self.pivot = pivot_of(self.formation)

    def step(self, t: float, points: Sequence[tuple[float, float]], d_m: Sequence[float],
             plan_velocity: tuple[float, float], contacts: Sequence[Contact]) -> Shift:
        """The shift for the tick at t, the fleet's hulls' control points at `points` [m] (each hull's
        CG `d_m` behind its point) and the plan moving at `plan_velocity`; then the shift moves on
        to the next tick."""
        self._t = t
        if self._ticks % self.every == 0:
            n = max(1, len(points))
            centre = (sum(p[0] for p in points) / n, sum(p[1] for p in points) / n)
            fleet = FleetMotion(tuple(points), tuple(d_m), centre, plan_velocity,
                                self._turn.from_now(t), self._speed.from_now(t), self.top_speed_mps)
            self._decide(t, fleet, contacts)
        self._ticks += 1
        return self._advance(t, plan_velocity)

    def _decide(self, t: float, fleet: FleetMotion, contacts: Sequence[Contact]) -> None:
        rooms = [(c, room_of(c, self.separation_m, self.margin_m)) for c in contacts]
        for c, room in rooms:
            enc = self._open.get(c.id)
            if enc is None:
                if at_risk(fleet, c, room):
                    enc = Encounter(c.id, situation(fleet.centre, fleet.plan_velocity, c), t)
                    self._open[c.id] = enc
                    self.encounters.append(enc)
                    role = "the fleet gives way" if enc.situation.gives_way else "the fleet stands on"
                    self.events.append((t, "warning", "colregs.encounter", f"{c.id}: {enc.situation.value}, {role}"))
            elif passed(fleet, c, room) or (enc.acted_t is None and not at_risk(fleet, c, room)):
                enc.passed_t = t
                del self._open[c.id]
                self.events.append((t, "info", "colregs.clear", f"{c.id} is past: back to the planned track"))
        known = {c.id for c in contacts}
        for cid in [cid for cid in self._open if cid not in known]:  # aged out or cleared
            self._open.pop(cid).passed_t = t
        risky = [(c, room) for c, room in rooms if c.id in self._open]
        if not risky:
            self._resume(fleet, rooms)
            return
        waiting = [self._open[c.id] for c, _ in risky if self._open[c.id].acted_t is None]
        if any(e.situation.gives_way for e in waiting) or self._chosen is not None:
            if self._chosen is None:
                self._act(fleet, risky, must_turn=True, starboard_only=True)
            else:
                kept = min(margin(fleet, None, 0.0, c, r)[0] for c, r in risky)
                if kept < 0.0:  # what it keeps to no longer clears: another, if one does better by enough
                    self._act(fleet, risky, must_turn=False, starboard_only=self._starboard_only, better_than=kept)
            for e in waiting:
                e.acted_t = t
            return
        # Stand-on: course and speed kept until acting later would not clear (rule 17).
        port_side = all(wrap(math.atan2(c.y - fleet.centre[1], c.x - fleet.centre[0]) - fleet.course) < 0.0
                        for c, _ in risky)
        later = choose(fleet, risky, LAST_MOMENT_DELAY_S, False, port_side, self.max_speed_mps)[1]
        if later < CLEAR_BUFFER_M:
            self._act(fleet, risky, must_turn=False, starboard_only=port_side)
            for e in waiting:
                e.acted_t, e.last_moment = t, True

    def _act(self, fleet: FleetMotion, risky: list[tuple[Contact, float]], must_turn: bool,
             starboard_only: bool, better_than: float | None = None) -> None:
        chosen, least = choose(fleet, risky, 0.0, must_turn, starboard_only, self.max_speed_mps)
        if better_than is not None and least < better_than + SWITCH_GAIN_M:
            return
        self._chosen = chosen
        self._returning = None
        self._starboard_only = starboard_only
        side = "starboard" if chosen[0] >= 0.0 else "port"
        self.events.append((self._t, "warning", "colregs.manoeuvre",
                            f"course {abs(math.degrees(chosen[0])):.0f} deg to {side} of the plan's, speed "
                            f"x{chosen[1]:.2f} (least room foreseen {least:.1f} m beyond the separation)"))
        self._steer(fleet, chosen)
        for c, _ in risky:
            enc = self._open[c.id]
            enc.least_margin_m = min(enc.least_margin_m, least)

    def _resume(self, fleet: FleetMotion, rooms: list[tuple[Contact, float]]) -> None:
        """Back to the planned track once every contact is past (where that keeps them all clear):
        one manoeuvre towards the track at `RETURN_MPS` off the plan's velocity, then, as the fleet
        comes to it, the plan's own course and speed again."""
        off = math.hypot(self._x, self._y)
        if self._returning is None:
            if off < ON_TRACK_M and self._target == (0.0, 1.0):
                self._chosen = None
                return
            ux, uy = -self._x / max(off, 1e-9), -self._y / max(off, 1e-9)
            back_mps = min(RETURN_MPS, off / RETURN_S)
            vx, vy = fleet.plan_velocity[0] + ux * back_mps, fleet.plan_velocity[1] + uy * back_mps
            speed = max(math.hypot(*fleet.plan_velocity), 1e-9)
            back = (wrap(math.atan2(vy, vx) - fleet.course), math.hypot(vx, vy) / speed)
            if all(margin(fleet, back, 0.0, c, r)[0] >= 0.0 for c, r in rooms):
                self._chosen = None
                self._steer(fleet, back)
                self._returning = (ux, uy, back_mps)
            return
        ux, uy, back_mps = self._returning
        left = -(self._x * ux + self._y * uy)  # still to go towards the track [m]
        # the last turn takes `duration`; over it the fleet closes half its return speed's worth
        duration = cruise_s(self._target[0], fleet.turn_rate_rad_s(1.0)) + RAMP_S
        if left <= 0.5 * back_mps * duration:
            self._steer(fleet, (0.0, 1.0))
            self._returning = None

    def _steer(self, fleet: FleetMotion, manoeuvre: Manoeuvre) -> None:
        """Come to the manoeuvre's course and speed as smoothly as the formation can turn."""
        now = self._t
        turn, speed = fleet.steered(manoeuvre, 0.0)
        self._turn = Course(turn.base, tuple((start + now, size, d) for start, size, d in turn.steps))
        self._speed = Course(speed.base, tuple((start + now, size, d) for start, size, d in speed.steps))
        self._target = manoeuvre

    def _advance(self, t: float, plan_velocity: tuple[float, float]) -> Shift:
        """The shift at t, then the pivot's displacement moved on by one tick."""
        if not self._moved and self._target == (0.0, 1.0):
            return NO_SHIFT  # never moved: the plan itself, to the bit
        self._moved = True
        self._turn, self._speed = self._turn.settled(t), self._speed.settled(t)
        turn, speed = self._turn.jet(t), self._speed.jet(t)
        now = Shift(turn, speed, self._x, self._y, self.pivot)
        c, s, f = math.cos(turn[0]), math.sin(turn[0]), speed[0]
        vx, vy = plan_velocity
        self._x += (f * (c * vx - s * vy) - vx) * self.dt
        self._y += (f * (s * vx + c * vy) - vy) * self.dt
        return now
