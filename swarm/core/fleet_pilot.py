"""The formation gives way as one: its virtual leaders' plan is turned and slowed, and every slot follows.

A `FleetPilot` watches the contacts against the fleet (`swarm.core.rules_of_road`: which encounter,
who gives way, when the stand-on fleet must act) and answers with a `Shift`: a rigid motion of
the virtual leaders away from their plan, the same for all of them. The leaders' mean point (the
pivot) goes on at the plan's velocity turned by the course alteration and scaled by the speed
factor; each leader keeps its place about the pivot turned by the alteration, and its heading is
the plan's plus the alteration. The formation is defined about its leaders' headings (l-psi from a
leader's heading, l-l from two leaders), so the whole graph turns with them: the shape is the
file's own, on the new course, which is how the alteration to starboard is seen from the contact.

The alteration and the speed factor each come to their target at a bounded rate (the course as
fast as the formation's outer hulls can turn within their speeds, the speed at `MAX_ACCEL_MPS2`)
with a first-order lag of `TIME_CONSTANT_S` on the rate, so that the followers' feed-forward,
taken from their leaders' references, stays continuous; `swarm.core.rules_of_road` foresees the
fleet's track with the same response. When every contact is past, the fleet steers back to its
planned track (at the velocity that takes it back over `RETURN_S`, at most `RETURN_MPS` off the
plan's) unless that would bring a contact into its room again. Decisions are taken every
`DECIDE_EVERY_S` of the run on the states of that tick alone, so that the in-process engine and
every process that has the same contacts shift the same.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from formation_config.instant import Coeffs, Reference, add, derivative, integral, mul, scale, sin_cos, sub
from formation_config.model import Formation
from swarm.core.contacts import Contact
from swarm.core.rules_of_road import (
    CLEAR_BUFFER_M,
    LAST_MOMENT_DELAY_S,
    MAX_ACCEL_MPS2,
    TIME_CONSTANT_S,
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
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics

DECIDE_EVERY_S = 1.0
SWITCH_GAIN_M = 0.5  # a manoeuvre that no longer clears gives way to another only if it gains this [m]
RETURN_S = 15.0  # back to the planned track at (distance off it) / RETURN_S ...
RETURN_MPS = 0.2  # ... and at most this [m/s]
MARGIN_M = 1.0  # kept from a contact beyond the minimum separation [m] (beyond half its length)
FLEET_SPEED_SHARE = 0.7  # the fleet goes no faster than this share of its slowest boat's top speed
APPROACH_S = 2.0  # the rate asked for is the distance to the target over this [s]


@dataclass(frozen=True, slots=True)
class Shift:
    """The virtual leaders' rigid motion from their plan: the course alteration [rad] (+ to
    starboard) and the speed factor as jets (`formation_config.instant.Coeffs`), and the pivot's
    displacement from the plan's [m] now."""

    turn: Coeffs = (0.0, 0.0, 0.0, 0.0, 0.0)
    speed: Coeffs = (1.0, 0.0, 0.0, 0.0, 0.0)
    x: float = 0.0
    y: float = 0.0

    @property
    def zero(self) -> bool:
        return self == NO_SHIFT


NO_SHIFT = Shift()


def shifted_references(refs: Mapping[str, Reference], shift: Shift) -> tuple[dict[str, Reference], Coeffs, Coeffs]:
    """The virtual leaders' references moved by the shift (the module docstring), and the pivot's
    displacement as jets (x, y)."""
    n = float(len(refs))
    k = len(shift.turn)
    zero: Coeffs = (0.0,) * k
    px, py = zero, zero
    for ref in refs.values():
        px, py = add(px, ref.cg_x), add(py, ref.cg_y)
    px, py = scale(px, 1.0 / n), scale(py, 1.0 / n)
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
    return out, ox, oy


def moved_by(refs: dict[str, Reference], shift: Shift) -> dict[str, Reference]:
    """The virtual leaders' references moved by the shift (`formation_references`'s `moved`)."""
    return shifted_references(refs, shift)[0]


def body_of(k: PointKinematics) -> tuple[HullState, BodyAcceleration]:
    """A CG's body state and accelerations from its kinematics in the earth frame (the inverse of
    `vessel.model.geometry.leader_kinematics`)."""
    c, s = math.cos(k.theta), math.sin(k.theta)
    u, v, r = c * k.x_dot + s * k.y_dot, -s * k.x_dot + c * k.y_dot, k.theta_dot
    return (HullState(k.x, k.y, k.theta, u, v, r),
            BodyAcceleration(c * k.x_ddot + s * k.y_ddot + v * r, -s * k.x_ddot + c * k.y_ddot - u * r, k.theta_ddot))


class _Rated:
    """A value coming to its target at a bounded rate, the rate lagging by `TIME_CONSTANT_S`."""

    def __init__(self, value: float) -> None:
        self.value, self.rate, self.accel = value, 0.0, 0.0

    def jet(self) -> Coeffs:
        return (self.value, self.rate, 0.5 * self.accel, 0.0, 0.0)

    def advance(self, target: float, max_rate: float, dt: float) -> None:
        wanted = max(-max_rate, min(max_rate, (target - self.value) / APPROACH_S))
        accel = (wanted - self.rate) / TIME_CONSTANT_S
        self.value += self.rate * dt + 0.5 * self.accel * dt * dt
        self.rate += 0.5 * (self.accel + accel) * dt
        self.accel = accel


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
                "last_moment": self.last_moment}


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
        self._turn, self._speed = _Rated(0.0), _Rated(1.0)
        self._x = self._y = 0.0
        self._turn_rate = 0.0  # how fast the course may change now [rad/s]
        self._ticks = 0
        self._moved = False

    @property
    def giving_way(self) -> bool:
        return self._chosen is not None

    def step(self, t: float, points: Sequence[tuple[float, float]], d_m: Sequence[float],
             pivot: tuple[float, float], plan_velocity: tuple[float, float], contacts: Sequence[Contact]) -> Shift:
        """The shift for the tick at t, the fleet's hulls' control points at `points` [m] (each hull's
        CG `d_m` behind its point), its virtual leaders' mean point (on the plan) at `pivot` and the
        plan moving at `plan_velocity`; then the shift moves on to the next tick."""
        if self._ticks % self.every == 0:
            fleet = FleetMotion(tuple(points), tuple(d_m), (pivot[0] + self._x, pivot[1] + self._y), plan_velocity,
                                self._turn.value, self._speed.value, self.top_speed_mps)
            self._turn_rate = fleet.turn_rate_rad_s(min(self._speed.value, self._target[1]))
            self._decide(t, fleet, contacts)
        self._ticks += 1
        return self._advance(plan_velocity)

    def _decide(self, t: float, fleet: FleetMotion, contacts: Sequence[Contact]) -> None:
        rooms = [(c, room_of(c, self.separation_m, self.margin_m)) for c in contacts]
        for c, room in rooms:
            enc = self._open.get(c.id)
            if enc is None:
                if at_risk(fleet, c, room):
                    enc = Encounter(c.id, situation(fleet.centre, fleet.plan_velocity, c), t)
                    self._open[c.id] = enc
                    self.encounters.append(enc)
            elif passed(fleet, c, room) or (enc.acted_t is None and not at_risk(fleet, c, room)):
                enc.passed_t = t
                del self._open[c.id]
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
                kept = min(margin(fleet, *self._chosen, 0.0, c, r)[0] for c, r in risky)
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
        self._starboard_only = starboard_only
        self._target = self._chosen
        for c, _ in risky:
            enc = self._open[c.id]
            enc.least_margin_m = min(enc.least_margin_m, least)

    def _resume(self, fleet: FleetMotion, rooms: list[tuple[Contact, float]]) -> None:
        """Back to the planned track, where that keeps every contact clear."""
        off = math.hypot(self._x, self._y)
        k = 0.0 if off < 1e-9 else min(RETURN_MPS, off / RETURN_S) / off
        vx, vy = fleet.plan_velocity[0] - self._x * k, fleet.plan_velocity[1] - self._y * k
        speed = max(math.hypot(*fleet.plan_velocity), 1e-9)
        back = (wrap(math.atan2(vy, vx) - fleet.course), math.hypot(vx, vy) / speed)
        if all(margin(fleet, *back, 0.0, c, r)[0] >= 0.0 for c, r in rooms):
            self._chosen = None
            self._target = back

    def _advance(self, plan_velocity: tuple[float, float]) -> Shift:
        """The shift now, then the alteration and the speed moved on by one tick."""
        if not self._moved and self._target == (0.0, 1.0):
            return NO_SHIFT  # never moved: the plan itself, to the bit
        self._moved = True
        now = Shift(self._turn.jet(), self._speed.jet(), self._x, self._y)
        c, s, f = math.cos(self._turn.value), math.sin(self._turn.value), self._speed.value
        vx, vy = plan_velocity
        self._x += (f * (c * vx - s * vy) - vx) * self.dt
        self._y += (f * (s * vx + c * vy) - vy) * self.dt
        speed = max(math.hypot(vx, vy), 1e-9)
        self._turn.advance(self._target[0], self._turn_rate, self.dt)
        self._speed.advance(self._target[1], MAX_ACCEL_MPS2 / speed, self.dt)
        return now
