"""The vessel node's one seam to the boat: navigation in, actuator command out.

Implementations: `LocalHull` (a hull integrated inside the process, for quick runs and tests); the
simulation world and the field adapters (servo card and navigation) plug in the same way.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import zenoh

from swarm import codec, keys
from swarm.session import direct
from vessel.model.dynamics import BodyAcceleration, BodyForces, HullState, body_acceleration, rk4_step
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand, forces_from_inputs, limit_inputs


@dataclass(frozen=True, slots=True)
class NavigationFix:
    """A navigation sample: state (global NED, body rates) and body accelerations."""

    state: HullState
    accel: BodyAcceleration


@dataclass(frozen=True, slots=True)
class HardwareHealth:
    """What the adapter knows about itself: the actuators answer, the card is switched to the
    radio, and in one sentence what is wrong ("" when nothing is)."""

    actuators_ok: bool = True
    manual: bool = False
    problem: str = ""


HEALTHY = HardwareHealth()


class Hardware(Protocol):
    def read(self) -> NavigationFix | None:
        """The latest navigation, or None when there is none (no fix, no data)."""

    def command(self, command: ActuatorCommand) -> None:
        """Send (n, alpha) to the actuators (already limited)."""

    def advance(self, dt: float) -> None:
        """Let `dt` seconds pass (a local hull integrates; real hardware does nothing)."""

    def close(self) -> None:
        """Neutral (motor stopped, rudder centred) and release."""

    def health(self) -> HardwareHealth:
        """Actuators answering, manual switch, current problem."""


class LocalHull:
    """A hull integrated inside the vessel process with RK4, under an optional steady force from a
    direction (N, coming from `from_deg`, 270 = West)."""

    def __init__(self, params: VesselParams, start: HullState, side_force_n: float = 0.0,
                 from_deg: float = 270.0, step_s: float = 0.01) -> None:
        self.params = params
        self.state = start
        self.step_s = step_s
        self.applied = ActuatorCommand(0.0, 0.0)
        to = math.radians(from_deg + 180.0)
        self.force = (side_force_n * math.cos(to), side_force_n * math.sin(to))

    def _disturbance(self) -> BodyForces:
        c, s = math.cos(self.state.theta), math.sin(self.state.theta)
        gx, gy = self.force
        return BodyForces(gx * c + gy * s, -gx * s + gy * c, 0.0)

    def read(self) -> NavigationFix:
        tau = forces_from_inputs(self.applied.n_rps, self.applied.alpha_rad, self.params)
        return NavigationFix(self.state, body_acceleration(self.state, tau, self.params, self._disturbance()))

    def command(self, command: ActuatorCommand) -> None:
        self.applied = limit_inputs(command.n_rps, command.alpha_rad, self.params)

    def advance(self, dt: float) -> None:
        steps = max(1, round(dt / self.step_s))
        h = dt / steps
        tau = forces_from_inputs(self.applied.n_rps, self.applied.alpha_rad, self.params)
        for _ in range(steps):
            self.state = rk4_step(self.state, tau, self.params, h, self._disturbance())

    def close(self) -> None:
        self.applied = ActuatorCommand(0.0, 0.0)

    def health(self) -> HardwareHealth:
        return HEALTHY


class WorldLink:
    """The simulation world as the boat: navigation from `sim/<id>/nav`, commands to `sim/<id>/act`.

    In lockstep the node waits for the navigation of each tick (`wait_nav`); in real time `read`
    returns the newest."""

    def __init__(self, session: zenoh.Session, fleet: str, vessel_id: str,
                 on_nav: Callable[[codec.Nav], None] | None = None) -> None:
        self.vessel_id = vessel_id
        self.on_nav = on_nav  # called on zenoh's thread with each valid navigation sample
        self.latest: codec.Nav | None = None
        self.rejected = 0
        self.arrived = threading.Event()
        self._tick = 0
        self._sub = session.declare_subscriber(keys.sim_nav(fleet, vessel_id), direct(self._on_nav))
        self._pub = session.declare_publisher(keys.sim_act(fleet, vessel_id),
                                              congestion_control=zenoh.CongestionControl.BLOCK)

    def _on_nav(self, sample: Any) -> None:
        try:
            msg = codec.decode(sample.payload.to_bytes(), "N", self.vessel_id)
        except Exception:
            self.rejected += 1
            return
        assert isinstance(msg, codec.Nav)
        self.latest = msg
        self.arrived.set()
        if self.on_nav is not None:
            self.on_nav(msg)

    def fix_of(self, nav: codec.Nav) -> NavigationFix:
        return NavigationFix(*nav.hull())

    def read(self) -> NavigationFix | None:
        nav = self.latest
        if nav is None:
            return None
        self._tick = nav.tick
        return self.fix_of(nav)

    def command(self, command: ActuatorCommand, tick: int | None = None) -> None:
        k = self._tick if tick is None else tick
        self._pub.put(codec.encode(codec.Act(self.vessel_id, k, command.n_rps, command.alpha_rad)))

    def advance(self, dt: float) -> None:
        pass

    def health(self) -> HardwareHealth:
        return HEALTHY

    def close(self) -> None:
        for item in (self._sub, self._pub):
            with contextlib.suppress(Exception):
                item.undeclare()
