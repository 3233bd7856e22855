"""Other craft as contacts: from AIS (NMEA AIVDM/AIVDO sentences, decoded with pyais), in the
formation's local frame.

A contact is a craft that is not in the formation file: a kayak, a ferry, the crew's launch. Each
has an identity (`ais-MMSI`), a position in local metres (North, East about the formation's
origin, WGS84 through pymap3d), course and speed over ground, and where it is known its size (the
antenna's distances to bow, stern, port and starboard: a length and a beam) and name.

AIS position reports: message types 1-3 (class A) and 18 and 19 (class B); static and voyage data:
5 (class A: name, size) and 24 (class B, parts A and B: name; size); 19 carries both. Sentences of
several parts are assembled (pyais's queue) before they are decoded. A sentence that cannot be read
(a bad checksum, a part missing, a type without a position, a field out of range) is counted, its
reason kept, and never stops the reader.

Contacts age out with their class's reporting interval in mind (ITU-R M.1371): a class A vessel
under way reports every 2-10 s, at anchor or moored every 3 minutes, a class B one every 30 s, or 3
minutes below 2 knots. A contact is dropped `MISSED_REPORTS` intervals after its last report, so a
moored ferry is not forgotten between its reports and a kayak that left is not kept for long.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import pymap3d
from pyais.messages import NMEAMessage
from pyais.queue import NMEAQueue

KNOT_MPS = 1852.0 / 3600.0
MISSED_REPORTS = 3.0  # a contact is kept this many reporting intervals after its last report
CLASS_A_UNDERWAY_S = 10.0  # the longest class A interval under way (2-10 s by speed and turning)
MOORED_S = 180.0  # class A at anchor or moored, and class B below 2 knots
CLASS_B_S = 30.0  # class B at 2 knots and more
AT_REST = {1, 5}  # navigational status: at anchor, moored
POSITION_TYPES = {1: "A", 2: "A", 3: "A", 18: "B", 19: "B"}
STATIC_TYPES = {5, 19, 24}
WGS84 = pymap3d.Ellipsoid.from_name("wgs84")


@dataclass(frozen=True, slots=True)
class Contact:
    """A craft outside the formation, as last reported at `t` (the receiver's wall clock [s])."""

    id: str
    t: float
    x: float  # North [m] about the origin
    y: float  # East [m]
    course_rad: float  # over ground, clockwise from North
    speed_mps: float
    lat_deg: float
    lon_deg: float
    source: str = "ais-A"  # "ais-A", "ais-B"; "scripted" (a scenario's), "operator" (`swarm contact add`)
    length_m: float | None = None
    beam_m: float | None = None
    name: str = ""
    at_rest: bool = False  # at anchor or moored (class A status)

    def interval_s(self) -> float:
        """How often a craft of its class and state reports."""
        if self.source == "ais-A":
            return MOORED_S if self.at_rest else CLASS_A_UNDERWAY_S
        return CLASS_B_S if self.speed_mps >= 2.0 * KNOT_MPS else MOORED_S

    def stale(self, now: float) -> bool:
        return now - self.t > MISSED_REPORTS * self.interval_s()

    def carried(self, now: float) -> Contact:
        """The contact carried on from its report at its course and speed to `now`."""
        age = now - self.t
        if age == 0.0:
            return self
        return replace(self, t=now, x=self.x + self.speed_mps * math.cos(self.course_rad) * age,
                       y=self.y + self.speed_mps * math.sin(self.course_rad) * age)


class AisContacts:
    """AIS sentences in, contacts out (see the module docstring), about `origin` (lat, lon, alt)."""

    def __init__(self, origin: tuple[float, float, float]) -> None:
        self.origin = origin
        self.contacts: dict[str, Contact] = {}
        self._static: dict[int, dict[str, Any]] = {}  # MMSI -> name and size, as last told
        self._queue = NMEAQueue()
        self.received = 0
        self.malformed = 0
        self.last_problem = ""

    def feed(self, data: bytes, now: float) -> list[Contact]:
        """Every sentence of `data` (one datagram or line, several lines allowed); the contacts they
        moved or told more of."""
        changed: list[Contact] = []
        for line in data.splitlines():
            line = line.strip()
            if not line:
                continue
            self.received += 1
            try:
                if not line.startswith((b"!", b"$")):
                    raise ValueError("not an NMEA sentence")
                if not NMEAMessage.from_string(line.decode("ascii")).is_valid:
                    raise ValueError("its checksum is wrong")
                self._queue.put_line(line)
            except Exception as exc:  # pyais raises its own and ValueError alike: the line is unreadable
                self._bad(f"{line[:40]!r}: {exc}")
                continue
            while not self._queue.empty():
                try:
                    got = self._take(self._queue.get_nowait().decode().asdict(), now)
                except Exception as exc:
                    self._bad(f"{line[:40]!r}: {exc}")
                    continue
                if got is not None:
                    changed.append(got)
        return changed

    def fresh(self, now: float) -> list[Contact]:
        """The contacts not aged out at `now` (those aged out are forgotten)."""
        self.contacts = {k: c for k, c in self.contacts.items() if not c.stale(now)}
        return list(self.contacts.values())

    def _bad(self, why: str) -> None:
        self.malformed += 1
        self.last_problem = why

    def _take(self, m: dict[str, Any], now: float) -> Contact | None:
        kind, mmsi = int(m["msg_type"]), int(m["mmsi"])
        if kind in STATIC_TYPES:
            self._static.setdefault(mmsi, {}).update(_static_of(m))
        if kind not in POSITION_TYPES:
            if kind not in STATIC_TYPES:
                raise ValueError(f"message type {kind} carries no position or size")
            known = self.contacts.get(f"ais-{mmsi}")
            if known is None:
                return None
            self.contacts[known.id] = replace(known, **_sizes(self._static[mmsi]))
            return self.contacts[known.id]
        lat, lon = float(m["lat"]), float(m["lon"])
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise ValueError(f"no position (lat {lat:g}, lon {lon:g}: AIS's 'not available')")
        speed = float(m["speed"]) if m.get("speed") is not None and float(m["speed"]) < 102.3 else 0.0
        course = float(m["course"]) if m.get("course") is not None and float(m["course"]) < 360.0 else 0.0
        north, east, _ = pymap3d.geodetic2ned(lat, lon, self.origin[2], *self.origin, ell=WGS84)
        kind_class = POSITION_TYPES[kind]
        at_rest = kind_class == "A" and int(m.get("status") or 0) in AT_REST  # class B reports no status
        contact = Contact(f"ais-{mmsi}", now, float(north), float(east), math.radians(course), speed * KNOT_MPS,
                          lat, lon, f"ais-{kind_class}", at_rest=at_rest, **_sizes(self._static.get(mmsi, {})))
        self.contacts[contact.id] = contact
        return contact


def _static_of(m: dict[str, Any]) -> dict[str, Any]:
    """The name and the antenna's distances to the hull's ends a static message tells."""
    out: dict[str, Any] = {}
    if m.get("shipname"):
        out["name"] = str(m["shipname"]).strip()
    dims = [m.get(k) for k in ("to_bow", "to_stern", "to_port", "to_starboard")]
    if all(isinstance(d, int) for d in dims) and any(dims):
        out["dims"] = dims
    return out


def _sizes(static: dict[str, Any]) -> dict[str, Any]:
    dims = static.get("dims")
    out: dict[str, Any] = {"name": static.get("name", "")}
    if dims is not None:
        out["length_m"], out["beam_m"] = float(dims[0] + dims[1]), float(dims[2] + dims[3])
    return out
