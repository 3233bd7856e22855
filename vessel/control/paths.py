"""A straight path to a new slot: how long it takes and how progress along it ramps (pure).

A follower whose relation changes while it is in formation (`vessel.control.transition`) moves its
control point from where it is to its new slot along the straight segment between them, as seen
from the formation, with progress sigma(t) rising from 0 to 1 over a duration T.

The ramp. sigma' is a plateau with smoothstep shoulders of `ramp_s` at both ends, so that sigma,
sigma' and sigma'' are continuous (the sliding-mode law takes the planned outputs' first two
derivatives) and the peak rate is only T / (T - ramp) times the mean, against 15/8 for the quintic
of eq 27: for the same peak speed a long move takes little more than its distance over that speed.

The duration. The slot moves at V (the formation's velocity there); along the path the boat's
control point moves at V + r u, u the unit direction from the boat to the slot and r in [0, r_peak].
A boat with one-quadrant drive and no reverse has an envelope for that velocity: no faster than
`max_speed_mps`, no slower than `steerage_mps` (below it the thrust that also turns the boat is
gone) and no more than `max_course_offset_rad` off the slot's course (dropping back is slowing down
and stepping aside, never turning round). `peak_rate` is the largest r_peak for which every r up to
it keeps in the envelope; the move of D metres then needs T = D / r_peak + ramp. Dropping back is
the slow direction: at V = 0.5 m/s straight astern r_peak is V - steerage = 0.25 m/s, while
forward it is max - V = 0.4 m/s, and a sideways component helps both.

Every boat takes at least `min_duration_s`, so that the boats of a fleet whose moves fit in it (all
but the longest few) move together, each the same share of its way at every moment: the straight,
simultaneous paths that the supervisor's transition check (`formation_config.live`) looks at. A
duration announced for the whole fleet (`duration_s`) takes the place of that floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

LEAST_RATE_MPS = 0.05  # a move the envelope cannot fly at all still ends, at this peak rate [m/s]


@dataclass(frozen=True, slots=True)
class TransitionSettings:
    """The straight path to a new slot (see the module docstring). Speeds [m/s] at the control point;
    steerage and top speed as the rejoin manoeuvre's (`vessel.control.rejoin`)."""

    min_duration_s: float = 60.0
    duration_s: float | None = None  # one duration for the whole fleet, announced with the version
    ramp_s: float = 10.0
    steerage_mps: float = 0.25
    max_speed_mps: float = 0.9
    max_course_offset_rad: float = math.radians(60.0)


def peak_rate(direction: tuple[float, float], slot_velocity: tuple[float, float],
              settings: TransitionSettings) -> float:
    """The largest speed [m/s] relative to the slot along the unit `direction` at which the boat's
    velocity, slot_velocity + r direction, keeps in the envelope for every r up to it."""
    vx, vy = slot_velocity
    speed = math.hypot(vx, vy)
    top = settings.max_speed_mps
    if speed < 1e-6:
        return top
    ux, uy = direction
    along = (ux * vx + uy * vy) / speed
    across = abs(uy * vx - ux * vy) / speed
    limits = [top]
    # |V + r u| <= top: r^2 + 2 V along r + V^2 - top^2 <= 0
    fast = speed * speed * (along * along - 1.0) + top * top
    limits.append(-speed * along + math.sqrt(fast) if fast > 0.0 else 0.0)
    # |V + r u| >= steerage, where the slot itself is faster and the move slows the boat down
    slow = settings.steerage_mps
    if speed > slow and along < 0.0:
        disc = speed * speed * (along * along - 1.0) + slow * slow
        if disc >= 0.0:
            limits.append(-speed * along - math.sqrt(disc))
    # the course within the offset of the slot's: r across <= tan (V + r along)
    tan = math.tan(settings.max_course_offset_rad)
    k = across - along * tan
    if k > 1e-12:
        limits.append(speed * tan / k)
    return max(LEAST_RATE_MPS, min(limits))


def transition_time(point: tuple[float, float], slot: tuple[tuple[float, float], tuple[float, float]],
                    settings: TransitionSettings) -> tuple[float, float]:
    """(distance [m], duration [s]) of the straight path from the control point at `point` to `slot`
    (its position and velocity): the announced or least duration, longer where the move needs it."""
    (sx, sy), velocity = slot
    dx, dy = sx - point[0], sy - point[1]
    distance = math.hypot(dx, dy)
    floor = settings.duration_s if settings.duration_s is not None else settings.min_duration_s
    if distance < 1e-9:
        return 0.0, floor
    need = distance / peak_rate((dx / distance, dy / distance), velocity, settings) + settings.ramp_s
    return distance, max(floor, need, 2.0 * settings.ramp_s)


@dataclass(frozen=True, slots=True)
class Ramp:
    """Progress sigma from 0 at `t0` to 1 at `t0 + duration_s`, with smoothstep shoulders of
    `ramp_s` (at most half the duration) on a plateau of sigma'."""

    t0: float
    duration_s: float
    ramp_s: float

    @property
    def end_s(self) -> float:
        return self.t0 + self.duration_s

    def sample(self, t: float) -> tuple[float, float, float]:
        """(sigma, sigma' [1/s], sigma'' [1/s^2]) at t; 0 before the start, 1 after the end."""
        big_t = self.duration_s
        tau = t - self.t0
        if tau <= 0.0 or big_t <= 0.0:
            return (1.0 if big_t <= 0.0 else 0.0), 0.0, 0.0
        if tau >= big_t:
            return 1.0, 0.0, 0.0
        a = min(self.ramp_s, 0.5 * big_t)
        cruise = 1.0 / (big_t - a)  # sigma' on the plateau
        if a > 0.0 and tau < a:
            x = tau / a
            return (cruise * a * x**3 * (1.0 - 0.5 * x), cruise * x * x * (3.0 - 2.0 * x),
                    cruise * 6.0 * x * (1.0 - x) / a)
        if a > 0.0 and tau > big_t - a:
            x = (big_t - tau) / a
            return (1.0 - cruise * a * x**3 * (1.0 - 0.5 * x), cruise * x * x * (3.0 - 2.0 * x),
                    -cruise * 6.0 * x * (1.0 - x) / a)
        return cruise * (tau - 0.5 * a), cruise, 0.0
