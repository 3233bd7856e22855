"""The vessel node's one seam to the boat: navigation in, actuator command out.

Implementations: `LocalHull` here (a hull integrated inside the process, for quick runs and tests),
`swarm.roles.world_link.WorldLink` (the simulation world's nav and act keys) and
`swarm.roles.field.FieldHardware` (the servo card and the navigation adapter), `swarm.roles.mavlink_hw.MavlinkHardware`
(an ArduPilot autopilot over MAVLink). Commands arrive with the
actuator limits applied (the control stack applies them, once); an adapter only moves them on.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Protocol

from vessel.model.dynamics import BodyAcceleration, BodyForces, HullState, body_acceleration, rk4_step
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand, forces_from_inputs


def problem_cause(problem: str) -> str:
    """A hardware problem without its numbers ("position is 0.61 s old" and "... 0.66 s old" are one
    cause), so that an age growing each tick raises one alert, not one a tick."""
    return re.sub(r"[-+]?\d+(\.\d+)?", "#", problem) if problem else ""  # (no problem: every tick)


@dataclass(frozen=True, slots=True)
class NavigationFix:
    """A navigation sample: state (global NED, body rates) and body accelerations; `accel_measured`,
    whether the accelerations are measured on their own (an inertial unit, a simulated navigation)
    rather than differenced from the velocities (NMEA): only then does the control stack filter the
    rates with them (`vessel.control.smoothing`)."""

    state: HullState
    accel: BodyAcceleration
    accel_measured: bool = True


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
        self.applied = command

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
