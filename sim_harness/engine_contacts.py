"""Other craft in the in-process engine: the scenario's scripted contacts, and the fleet giving way.

Each tick `FleetWatch.shift` gives the contacts at t (`swarm.core.contact_tracks`) and the fleet's
shift from its plan (`swarm.core.fleet_pilot`, judged on the hulls' control points in the steady formation
of the tick before, which `saw` keeps); the engine moves every virtual leader by it. With no
contacts, or with the rule off (`RunSettings.colregs`), the shift is none and the run is the one
it was without them, to the bit.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from formation_config.instant import Sample
from formation_config.model import Formation
from swarm.core.contact_tracks import ScriptedContact, contacts_at
from swarm.core.contacts import Contact
from swarm.core.fleet_pilot import NO_SHIFT, FleetPilot, Shift


def plan_velocity(samples: Mapping[str, Sample]) -> tuple[float, float]:
    """The plan's velocity [m/s] (North, East): its virtual leaders' mean."""
    n = max(1, len(samples))
    return sum(s.x_dot for s in samples.values()) / n, sum(s.y_dot for s in samples.values()) / n


class FleetWatch:
    def __init__(self, formation: Formation, tracks: tuple[ScriptedContact, ...], colregs: bool) -> None:
        self.tracks = tracks
        self.pilot = FleetPilot(formation) if tracks and colregs else None
        self.rows: dict[str, list[tuple[float, float, float]]] = {c.id: [] for c in tracks}
        self.points: tuple[tuple[float, float], ...] = ()
        self.d_m: tuple[float, ...] = ()

    def shift(self, t: float, samples: Mapping[str, Sample]) -> tuple[Shift, tuple[Contact, ...]]:
        contacts = contacts_at(self.tracks, t)
        for c in contacts:
            self.rows[c.id].append((t, c.x, c.y))
        if self.pilot is None:
            return NO_SHIFT, contacts
        return self.pilot.step(t, self.points, self.d_m, plan_velocity(samples), contacts), contacts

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
