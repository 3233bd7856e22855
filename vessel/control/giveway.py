"""Giving way to the boats a follower can see, its leaders, while it steers by course and speed.

Course keeping (init) and rejoin steer toward a heading at a speed. Before they do, the velocity
they are about to ask for is checked against every leader: the closest point of approach (CPA) of
the two CGs within `horizon_s`, both at constant velocity. Where one would come nearer than
`clear_m`, a velocity is chosen from a fan of candidates (headings every `heading_step_rad` round the
compass, each at the wanted speed and at steerage speed, never faster: a give-way boat passes
astern rather than racing ahead of a boat whose next move it cannot know): the one nearest the
wanted velocity whose CPA with every leader is at least `clear_m`, or, where none is, the one that
keeps the most room. This is the velocity-obstacle idea in its simplest form; it uses the leaders'
states only, so it runs on every node without any other boat's help. A boat with no reverse cannot
stop short, so the fan has no speed below steerage.

Formation mode needs no such rule: its planned distances move monotonically from where they were to
the slot's (`vessel.control.planner`). Boats that are not a vessel's leaders are out of its sight;
the supervisor, which sees them all, reports any pair that comes too close.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from vessel.model.dynamics import HullState
from vessel.model.geometry import PointKinematics


@dataclass(frozen=True, slots=True)
class GiveWaySettings:
    clear_margin_m: float = 1.0  # kept beyond the formation's minimum separation [m]
    horizon_s: float = 8.0  # how far ahead a closest approach counts [s]
    heading_step_rad: float = math.radians(15.0)
    steerage_mps: float = 0.25  # the least speed at which the rudder still turns the boat
    max_speed_mps: float = 0.9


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


def give_way(own: HullState, heading_rad: float, speed_mps: float, leaders: Sequence[PointKinematics],
             min_separation_m: float | None, settings: GiveWaySettings = GiveWaySettings()) -> tuple[float, float]:
    """The heading [rad] and speed [m/s] to steer instead of (`heading_rad`, `speed_mps`) so as to
    keep clear of every leader (see the module docstring); the wanted ones where they already do,
    or where there is no separation to keep (None)."""
    if min_separation_m is None or not leaders:
        return heading_rad, speed_mps
    clear = min_separation_m + settings.clear_margin_m

    def room(heading: float, speed: float) -> float:
        vx, vy = speed * math.cos(heading), speed * math.sin(heading)
        return min(closest_approach(own.x, own.y, vx, vy, q, settings.horizon_s) for q in leaders)

    if room(heading_rad, speed_mps) >= clear:
        return heading_rad, speed_mps
    want_x, want_y = speed_mps * math.cos(heading_rad), speed_mps * math.sin(heading_rad)
    steps = max(1, round(2.0 * math.pi / settings.heading_step_rad))
    best: tuple[float, float, float, float] | None = None  # (-clear or room, cost, heading, speed)
    for k in range(steps):
        heading = heading_rad + k * 2.0 * math.pi / steps
        for speed in (min(speed_mps, settings.steerage_mps), speed_mps, settings.max_speed_mps):
            r = room(heading, speed)
            cost = math.hypot(speed * math.cos(heading) - want_x, speed * math.sin(heading) - want_y)
            key = (-min(r, clear), cost)
            if best is None or key < best[:2]:
                best = (key[0], key[1], heading, speed)
    assert best is not None
    heading = math.atan2(math.sin(best[2]), math.cos(best[2]))
    return heading, best[3]
