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
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from swarm.core.contacts import Contact
from vessel.userfile import TomlReader

DEFAULT_LENGTH_M = 4.0  # a sailing dinghy or a two-seat kayak [m]
DEFAULT_BEAM_M = 1.5
KEY_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")  # as `swarm.wire.keys.check_chunk` has it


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


CONTACT_KEYS = ("id", "x_m", "y_m", "course_deg", "speed_mps", "length_m", "beam_m", "manoeuvres")


def read_tracks(reader: TomlReader, data: Mapping[str, Any], taken: frozenset[str] = frozenset()
                ) -> tuple[ScriptedContact, ...]:
    """[[contacts]] of a scenario file: each `id`, where it is at t = 0 (`x_m` North, `y_m` East),
    its `course_deg` and `speed_mps`, its `length_m` and `beam_m` if not a dinghy's, and
    `manoeuvres = [{at_s, course_deg, speed_mps}, ...]`. An id may not be one of `taken` (the
    formation's own)."""
    out: dict[str, ScriptedContact] = {}
    for k, table in enumerate(reader.tables(data, "contacts")):
        with reader.gather():  # each on its own: every bad one is named
            where = f"contacts[{k}]."
            reader.only(table, CONTACT_KEYS, where)
            cid = reader.string(table, "id", where)
            if not KEY_CHUNK.fullmatch(cid):
                raise reader.fail(f"{where}id", f"is {cid!r}: a contact's id is part of its key, so use letters, "
                                                f"digits, '_', '-', '.'.")
            if cid in taken or cid in out:
                raise reader.fail(f"{where}id", f"names {cid!r}, which is "
                                                f"{'a node of the formation' if cid in taken else 'taken already'}.")
            moves = []
            for j, move in enumerate(reader.tables(table, "manoeuvres", where)):
                at = f"{where}manoeuvres[{j}]."
                reader.only(move, ("at_s", "course_deg", "speed_mps"), at)
                course = reader.number(move, "course_deg", at, at_least=-360.0, below=720.0) \
                    if "course_deg" in move else None
                speed = reader.number(move, "speed_mps", at, at_least=0.0, below=50.0) if "speed_mps" in move else None
                moves.append(Manoeuvre(reader.number(move, "at_s", at, at_least=0.0, below=1e6), course, speed))
            out[cid] = ScriptedContact(
                cid, reader.number(table, "x_m", where, at_least=-1e6, below=1e6),
                reader.number(table, "y_m", where, at_least=-1e6, below=1e6),
                reader.number(table, "course_deg", where, at_least=-360.0, below=720.0),
                reader.number(table, "speed_mps", where, at_least=0.0, below=50.0), tuple(moves),
                reader.number(table, "length_m", where, DEFAULT_LENGTH_M, at_least=0.1, below=500.0),
                reader.number(table, "beam_m", where, DEFAULT_BEAM_M, at_least=0.1, below=100.0))
    return tuple(out.values())
