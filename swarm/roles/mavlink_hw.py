"""A boat with an ArduPilot autopilot as the node's hardware (`swarm vessel run --io mavlink`).

The same seam as `swarm.roles.field.FieldHardware`: `read` gives the autopilot's navigation (None
when there is none, which the mode machine turns into failsafe), `command` sends (n, alpha) through
eq 1-2 as RC override, `health` says what the card's would:
- no HEARTBEAT for `heartbeat_timeout_s` (1 s): the actuators do not answer, as a card that is not
  there: failsafe, with the formation file's action where thrust can still be trusted;
- the autopilot not in MANUAL, or disarmed: the pilot has the boat, as the card's manual switch:
  the node goes to manual on its next tick and commands nothing (the channels are released).
"""

from __future__ import annotations

from swarm.core.boat import HardwareHealth, NavigationFix
from vessel.hw.config import HardwareConfig
from vessel.hw.mavlink import Autopilot, MavlinkPort
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand


class MavlinkHardware:
    def __init__(self, hw: HardwareConfig, params: VesselParams, origin: tuple[float, float, float],
                 port: MavlinkPort | None = None, autopilot: Autopilot | None = None) -> None:
        self.hw = hw
        self.autopilot = autopilot or Autopilot(hw, params.max_rps, params.rudder_limit_rad, origin, port)

    def start(self) -> None:
        self.autopilot.start()

    def read(self) -> NavigationFix | None:
        solution = self.autopilot.solution()
        return None if solution is None else NavigationFix(*solution, accel_measured=False)

    def command(self, command: ActuatorCommand) -> None:
        if self.autopilot.in_control:  # the pilot's boat is not commanded (its channels are released)
            self.autopilot.command(command.n_rps, command.alpha_rad)

    def advance(self, dt: float) -> None:
        pass

    def health(self) -> HardwareHealth:
        ap = self.autopilot
        if not ap.connected:
            return HardwareHealth(False, False, ap.link_problem())
        if not ap.in_control:
            return HardwareHealth(True, True, ap.mode_problem())
        return HardwareHealth(True, False, ap.nav_problem)

    def close(self) -> None:
        self.autopilot.stop()  # neutral, the channels back to the radio, the link closed
