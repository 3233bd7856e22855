"""The fleet's watch for other craft, where the virtual leaders are computed: the contacts at t, and
the shift from the plan that giving way to them asks for.

Both engines and every virtual leader process use one `FleetWatch`. Each tick `shift` takes the
contacts (a scenario's scripted tracks at t, `swarm.core.contact_tracks`, and the reports heard
on the fleet's contact keys, `ContactBook`, carried on to now) and gives the fleet's shift
(`swarm.core.fleet_pilot`, judged on the hulls' control points in the steady formation of the tick
before, which `saw` keeps). `leader_state` is a virtual leader's state and reference under it.
With no contact ever, or with the rule off, the shift is none and everything is the plan's, to the
bit; in lockstep the scripted contacts are the only ones, so a leader process and the in-process
engine shift alike.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping, Sequence
from functools import partial

import numpy as np

from formation_config.instant import Reference, Sample, sample_at
from formation_config.model import Formation, Vessel
from formation_config.references import formation_references, kinematics, to_numbers
from swarm.core.contact_tracks import DEFAULT_LENGTH_M, ScriptedContact, contacts_at
from swarm.core.contacts import Contact
from swarm.core.fleet_pilot import NO_SHIFT, FleetPilot, Shift, body_of, shifted_references
from swarm.wire import codec
from swarm.wire.messages import ContactReport
from vessel.control.giveway import CLEAR_MARGIN_M, Keep, closest_approach
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics, control_point_velocity

OPERATOR_SOURCE = "operator"


def plan_velocity(samples: Mapping[str, Sample]) -> tuple[float, float]:
    """The plan's velocity [m/s] (North, East): its virtual leaders' mean."""
    n = max(1, len(samples))
    return sum(s.x_dot for s in samples.values()) / n, sum(s.y_dot for s in samples.values()) / n


def pivot_velocity(samples: Mapping[str, Sample], pivot: tuple[float, float]) -> tuple[float, float]:
    """The planned velocity [m/s] of the pivot (`fleet_pilot.Shift.pivot`: ahead and to starboard
    of the first leader's heading from the leaders' mean), which turns with the plan's heading."""
    vx, vy = plan_velocity(samples)
    first = next(iter(samples.values()), None)
    if first is None or first.r == 0.0:
        return vx, vy
    c, s = math.cos(first.theta), math.sin(first.theta)
    ox, oy = c * pivot[0] - s * pivot[1], s * pivot[0] + c * pivot[1]
    return vx - first.r * oy, vy + first.r * ox


def report_of(contact: Contact, t: float | None = None) -> ContactReport:
    """A contact as the wire carries it (at `t`, its own time where None)."""
    return ContactReport(contact.id, contact.t if t is None else t, contact.x, contact.y, contact.course_rad,
                         contact.speed_mps, math.nan if contact.length_m is None else contact.length_m,
                         math.nan if contact.beam_m is None else contact.beam_m, contact.source, contact.name[:64])


class ContactBook:
    """The contacts heard on the fleet's contact keys, the newest report of each, until it ages out
    (`swarm.core.contacts.Contact.stale`; the operator's are kept until cleared) or is cleared."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._by_id: dict[str, Contact] = {}
        self.rejected = 0  # payloads on the contact keys that were not a report: counted, never fatal

    def __len__(self) -> int:
        return len(self._by_id)

    def offer_payload(self, payload: bytes) -> bool:
        """A payload from the contact keys, decoded and taken; False (and counted) if it is no report."""
        try:
            msg = codec.decode(payload, "O")
        except codec.WireError:
            self.rejected += 1
            return False
        assert isinstance(msg, ContactReport)
        self.offer(msg)
        return True

    def offer(self, report: ContactReport) -> None:
        with self._lock:
            if report.cleared:
                self._by_id.pop(report.id, None)
                return
            known = self._by_id.get(report.id)
            if known is not None and known.t > report.t:
                return  # an older report come late
            self._by_id[report.id] = Contact(
                report.id, report.t, report.x, report.y, report.course_rad, report.speed_mps, math.nan, math.nan,
                report.source, None if math.isnan(report.length_m) else report.length_m,
                None if math.isnan(report.beam_m) else report.beam_m, report.name)

    def fresh(self, now: float) -> list[Contact]:
        """Every contact not aged out at `now`, carried on at its course and speed to `now`."""
        with self._lock:
            self._by_id = {k: c for k, c in self._by_id.items() if c.source == OPERATOR_SOURCE or not c.stale(now)}
            return [c.carried(now) for c in self._by_id.values()]


class FleetWatch:
    def __init__(self, formation: Formation, tracks: tuple[ScriptedContact, ...] = (), colregs: bool = True,
                 heard: bool = False) -> None:
        """`tracks`: scripted contacts; `heard`: reports on the contact keys count too (a leader
        process). With neither, or with `colregs` off, no pilot: the plan itself."""
        self.formation = formation
        self.tracks = tracks
        self.book = ContactBook()
        self.pilot = FleetPilot(formation) if colregs and (tracks or heard) else None
        self.rows: dict[str, list[tuple[float, float, float]]] = {c.id: [] for c in tracks}
        self.points: tuple[tuple[float, float], ...] = ()
        self.d_m: tuple[float, ...] = ()
        self._engaged = bool(tracks)  # a leader process looks at the fleet only once it has heard of a contact

    def contacts(self, t: float, now_wall: float | None = None) -> tuple[Contact, ...]:
        """The contacts at t of the run: the scripted ones, and (`now_wall` given) those heard."""
        scripted = contacts_at(self.tracks, t)
        ids = {s.id for s in scripted}
        heard = () if now_wall is None or not self.book else tuple(c for c in self.book.fresh(now_wall)
                                                                    if c.id not in ids)
        for c in scripted:
            self.rows[c.id].append((t, c.x, c.y))
        return scripted + heard

    def shift(self, t: float, samples: Mapping[str, Sample], contacts: tuple[Contact, ...]) -> Shift:
        if self.pilot is None:
            return NO_SHIFT
        if not self._engaged:
            if not contacts:
                return NO_SHIFT
            self._engaged = True  # the fleet's places of the tick before, as the engine has them
            period = 1.0 / self.formation.rate_hz
            self.saw(self.formation, formation_references(self.formation, t - period)[1])
        return self.pilot.step(t, self.points, self.d_m, pivot_velocity(samples, self.pilot.pivot), contacts)

    def plan(self, formation: Formation, t: float, samples: Mapping[str, Sample], now_wall: float | None = None,
             order: Sequence[Vessel] | None = None
             ) -> tuple[dict[str, Reference], dict[str, tuple[float, float]], bool, tuple[Contact, ...]]:
        """The plan of a tick of `formation` (the version in force) under the fleet's shift: every
        node's reference and every vessel's slot at t (`formation_references`), whether a shift
        moved them, and the contacts the boats keep clear of themselves (none with the rule off).
        The engines and a leader take it here."""
        contacts = self.contacts(t, now_wall)
        shift = self.shift(t, samples, contacts)
        moved = None if shift.zero else partial(shifted_references, shift=shift)
        refs, slots = formation_references(formation, t, samples, order, moved)
        if self.pilot is not None:
            self.saw(formation, slots)
        return refs, slots, moved is not None, contacts if self.pilot is not None else ()

    def saw(self, formation: Formation, slots: Mapping[str, tuple[float, float]]) -> None:
        """The hulls' control points in the tick's steady formation: what the next decision judges."""
        here = [v for v in formation.vessels if v.id in slots]
        self.points = tuple(slots[v.id] for v in here)
        self.d_m = tuple(v.settings.d_m for v in here)

    def series(self) -> dict[str, dict[str, np.ndarray]]:
        out = {}
        for cid, rows in self.rows.items():
            table = np.asarray(rows, dtype=float).reshape(len(rows), 3)
            out[cid] = {"t": table[:, 0].copy(), "x": table[:, 1].copy(), "y": table[:, 2].copy()}
        return out

    def encounters(self) -> list[dict[str, object]]:
        return [] if self.pilot is None else [e.row() for e in self.pilot.encounters]


LOOK_AHEAD_S = 8.0  # a boat keeps clear of a craft itself when they would meet this soon [s]


def contact_keeps(contacts: tuple[Contact, ...], own: HullState, separation_m: float | None) -> tuple[Keep, ...]:
    """The craft a boat must keep clear of itself now, as conflicts of the traffic rule: those whose
    closest approach to its CG within `LOOK_AHEAD_S`, both at constant velocity, comes inside the
    separation plus the give-way margin and half the craft's length. The fleet's manoeuvre keeps a
    craft farther off than that; one that comes this near is inside the formation's extent or turned
    onto it too late for the formation to turn, and only that boat leaves formation to give way."""
    if separation_m is None or not contacts:
        return ()
    vx, vy = control_point_velocity(own, 0.0)
    out = []
    for c in contacts:
        cvx, cvy = c.speed_mps * math.cos(c.course_rad), c.speed_mps * math.sin(c.course_rad)
        extra = 0.5 * (c.length_m or DEFAULT_LENGTH_M)
        at = PointKinematics(c.x, c.y, cvx, cvy, 0.0, 0.0, c.course_rad, 0.0)
        if closest_approach(own.x, own.y, vx, vy, at, LOOK_AHEAD_S) < separation_m + CLEAR_MARGIN_M + extra:
            out.append(Keep(c.id, at, extra, True, "look-out"))
    return tuple(out)


class CraftLookout:
    """The craft a vessel node keeps clear of itself (`contact_keeps`): in lockstep a scenario's
    scripted ones at the tick's time, as the in-process engine has them; in real time those heard
    on the contact keys, carried on to now. None with the rule off (`colregs`)."""

    def __init__(self, rejected: Callable[[], None] = lambda: None) -> None:
        self.book = ContactBook()
        self.tracks: tuple[ScriptedContact, ...] = ()
        self.colregs = True
        self.rejected = rejected  # told of each report that cannot be read (counted, never fatal)

    def offer(self, payload: bytes) -> None:
        if not self.book.offer_payload(payload):
            self.rejected()

    def keeps(self, t: float, now_wall: float, lockstep: bool, own: HullState,
              separation_m: float | None) -> tuple[Keep, ...]:
        if not self.colregs or (lockstep and not self.tracks) or (not lockstep and not self.book):
            return ()
        craft = contacts_at(self.tracks, t) if lockstep else tuple(self.book.fresh(now_wall))
        return contact_keeps(craft, own, separation_m)


def leader_state(watch: FleetWatch, leader_id: str, t: float, now_wall: float | None
                 ) -> tuple[HullState, BodyAcceleration, tuple[float, ...]] | None:
    """A virtual leader's state, body accelerations and reference at t under the fleet's shift;
    None while there is none (the plan's own then)."""
    if watch.pilot is None or (not watch._engaged and not watch.book):
        return None  # no rule, or no craft ever heard of: the plan itself, nothing computed
    samples = {x.id: sample_at(x.trajectory, t) for x in watch.formation.leaders}
    refs, _, shifted, _ = watch.plan(watch.formation, t, samples, now_wall)
    if not shifted:
        return None
    ref = refs[leader_id]
    return (*body_of(kinematics(ref)), to_numbers(ref))
