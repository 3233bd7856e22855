"""Scripted contacts: other craft on a track given in advance, for simulation and the encounter suite.

A scripted contact starts at (x0, y0) (North, East [m] at t = 0, in the formation's local frame)
on a course over ground [deg, clockwise from North] at a speed [m/s], and changes either at the
times of its manoeuvres (`[[contacts]]` in a scenario file, `sim_harness.scenarios`). A change is
taken at once: a kayak turns in a boat length, and a contact that turns is what the fleet's
prediction (constant course and speed from the last report, `swarm.core.rules_of_road`) does not
know. Its state at any t is a pure function of t, so every process of a simulation that knows the
scenario computes the same contacts to the bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from swarm.core.contacts import Contact

DEFAULT_LENGTH_M = 4.0  # a sailing dinghy or a two-seat kayak [m]
DEFAULT_BEAM_M = 1.5


@dataclass(frozen=True, slots=True)
class Manoeuvre:
    """From `at_s` on, the contact steers `course_deg` at `speed_mps` (None: as before)."""

    at_s: float
    course_deg: float | None = None
    speed_mps: float | None = None


@dataclass(frozen=True, slots=True)
class ScriptedContact:
    id: str
    x0_m: float
    y0_m: float
    course_deg: float
    speed_mps: float
    manoeuvres: tuple[Manoeuvre, ...] = ()
    length_m: float = DEFAULT_LENGTH_M
    beam_m: float = DEFAULT_BEAM_M

    def legs(self) -> list[tuple[float, float, float, float, float]]:
        """The track as legs (start time [s], x, y [m] there, course [rad], speed [m/s]), the
        first from t = 0."""
        t, x, y = 0.0, self.x0_m, self.y0_m
        course, speed = math.radians(self.course_deg), self.speed_mps
        out = [(t, x, y, course, speed)]
        for m in sorted(self.manoeuvres, key=lambda m: m.at_s):
            if m.at_s <= t:
                continue
            x, y = x + speed * math.cos(course) * (m.at_s - t), y + speed * math.sin(course) * (m.at_s - t)
            t = m.at_s
            course = course if m.course_deg is None else math.radians(m.course_deg)
            speed = speed if m.speed_mps is None else m.speed_mps
            out.append((t, x, y, course, speed))
        return out

    def at(self, t: float) -> Contact:
        """The contact at time t [s] of the run (before t = 0: on its first leg, backwards)."""
        legs = self.legs()
        start, x, y, course, speed = legs[0]
        for leg in legs:
            if leg[0] <= t:
                start, x, y, course, speed = leg
        dt = t - start
        return Contact(self.id, t, x + speed * math.cos(course) * dt, y + speed * math.sin(course) * dt,
                       course % (2.0 * math.pi), speed, math.nan, math.nan, "scripted", self.length_m, self.beam_m)


def contacts_at(tracks: Sequence[ScriptedContact], t: float) -> tuple[Contact, ...]:
    return tuple(track.at(t) for track in tracks)
