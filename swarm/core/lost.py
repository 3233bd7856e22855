"""Lost boats as obstacles: a hull whose computer or link is gone is still on the water.

A lost vessel's last sampled state is carried on as a hull left to itself goes. With no thrust,
each body axis of the paper's linear model obeys m u' = F - d u: the speed relaxes from where it
was to the steady drift F / d with the time constant m / d (m11/d11 = 0.38 s in surge, m22/d22 in
sway for the paper's boat), where F is the disturbance on the hull. The vessel's own disturbance
estimate (its observer's w_hat, surge and sway, the last one heard before it was lost) is that F:
under 3 N the paper's boat drifts at 0.145 m/s, and the prediction follows it; the heading is taken
to stay as it was (the yaw rate decays too).

Around the prediction every boat keeps a room that grows with the time since the hull was last
heard, for what the prediction does not know (`doubt_rate_of`): the hull may turn to the wind, so
its drift lies between F / d_high and F / d_low over the damping's uncertainty, and the estimate has
its error (a tenth of the drift) and the water its current (`CURRENT_MPS`). Without an estimate (a
vessel with the observer off) the hull is taken to stop, and the room grows at the drift of the
largest disturbance the vessel's gains are built for (`max_disturbance_n`). A formation file may
set the rate itself (`checks.lost_drift_mps`). The room has no cap: it is the honest extent of
where the hull may be, until the boat is heard again.

The supervisor (from telemetry), the in-process engine (from each stack's observer) and the
lockstep world (from each act) keep the same lost hulls, so lockstep equals in-process.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

from formation_config.model import Formation
from vessel.model.dynamics import HullState

CURRENT_MPS = 0.02  # the water's drift no estimate of the wind on the hull knows of [m/s]


@dataclass(frozen=True, slots=True)
class LostHull:
    """A lost boat's hull: its last state heard at `t`; its surge and sway time constants [s]
    (m11/d11, m22/d22); the steady drift (surge, sway) [m/s] the disturbance on it drives it to; and
    how fast the room to keep from it grows [m/s]."""

    id: str
    t: float
    state: HullState
    decay_s: tuple[float, float]
    drift_mps: tuple[float, float]
    doubt_mps: float

    def at(self, now: float) -> HullState:
        """The hull's predicted CG state at `now` (see the module docstring)."""
        age = max(0.0, now - self.t)
        s = self.state
        body = []
        for start, steady, tau in zip((s.u, s.v), self.drift_mps, self.decay_s, strict=True):
            left = math.exp(-age / tau)
            body.append((steady + (start - steady) * left, steady * age + (start - steady) * tau * (1.0 - left)))
        (u, du), (v, dv) = body
        c, n = math.cos(s.theta), math.sin(s.theta)
        return HullState(s.x + c * du - n * dv, s.y + n * du + c * dv, s.theta, u, v, 0.0)

    def doubt(self, now: float) -> float:
        """How far the hull may be from `at(now)` [m]: what every boat keeps beyond the separation."""
        return self.doubt_mps * max(0.0, now - self.t)


def doubt_rate_of(formation: Formation, vessel_id: str, force_n: tuple[float, float] | None) -> float:
    """How fast the room kept from a vessel's lost hull grows [m/s], with the disturbance
    estimate `force_n` (surge, sway) or without one (None): see the module docstring."""
    given = formation.checks.lost_drift_mps
    if given is not None:
        return given
    settings = formation.vessel(vessel_id).settings
    p, du = settings.params, settings.params.uncertainty
    low = min(p.d11 * (1.0 - du.d11), p.d22 * (1.0 - du.d22))
    high = max(p.d11 * (1.0 + du.d11), p.d22 * (1.0 + du.d22))
    if force_n is None:
        return math.hypot(settings.max_disturbance_n[0], settings.max_disturbance_n[1]) / low + CURRENT_MPS
    force = math.hypot(*force_n)
    return force * (1.0 / low - 1.0 / high) + 0.1 * force / low + CURRENT_MPS


class LostHulls:
    """The lost boats of a formation, from the states the traffic rule samples: a vessel's newest
    sampled state (with its disturbance estimate, where it has one) is kept, and while the vessel is
    lost (`lost`: its computer dead, its liveliness gone) that state is a `LostHull`, until the
    vessel is heard again, or cleared by the operator (`clear`)."""

    def __init__(self, formation: Formation) -> None:
        self.formation = formation
        self._last: dict[str, tuple[float, HullState, tuple[float, float] | None]] = {}
        self._lost: set[str] = set()  # the hulls of the last update
        self._cleared: set[str] = set()  # ... that the operator cleared, until the vessel is heard again
        self._lock = threading.Lock()  # `clear` comes from the transport's thread

    def clear(self, vessel_id: str) -> str:
        """The operator says a lost boat's hull is out of the way (taken in, ashore): it is no
        obstacle from now on, until the boat is heard again. The answer's words."""
        if vessel_id in self._cleared:
            return f"{vessel_id}'s hull was cleared already"
        if vessel_id not in self._lost:
            return f"{vessel_id} is no lost hull here"
        self._cleared.add(vessel_id)
        self._lost.discard(vessel_id)
        return f"{vessel_id}'s hull cleared: no obstacle until it is heard again"

    def update(self, heard: dict[str, tuple[float, HullState]], lost: set[str] | frozenset[str],
               forces: dict[str, tuple[float, float]] | None = None) -> dict[str, LostHull]:
        """Keep the vessels' newest `heard` states with their `forces` (surge, sway [N]; a vessel
        left out, or with a non-finite one, has none); the hulls of the `lost` ones, by id."""
        with self._lock:
            return self._update(heard, lost, forces or {})

    def _update(self, heard: dict[str, tuple[float, HullState]], lost: set[str] | frozenset[str],
                forces: dict[str, tuple[float, float]]) -> dict[str, LostHull]:
        vessels = {v.id: v for v in self.formation.vessels}
        for vid, (t, state) in heard.items():
            if vid in vessels and vid not in lost:
                self._cleared.discard(vid)  # heard again: a boat (and a lost hull if it goes again)
                force = forces.get(vid)
                self._last[vid] = (t, state, force if force is not None and all(map(math.isfinite, force)) else None)
        out = {}
        for vid in sorted(lost):
            if vid not in self._last or vid in heard or vid not in vessels or vid in self._cleared:
                continue
            t, state, force = self._last[vid]
            p = vessels[vid].settings.params
            drift = (0.0, 0.0) if force is None else (force[0] / p.d11, force[1] / p.d22)
            out[vid] = LostHull(vid, t, state, (p.m11 / p.d11, p.m22 / p.d22), drift,
                                doubt_rate_of(self.formation, vid, force))
        self._lost = set(out)
        return out
