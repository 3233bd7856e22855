"""The real boat as the node's hardware: the servo switch card and the navigation input.

`swarm vessel run --io field --hw boat.toml` builds one `FieldHardware`. The node sees the same
seam as in simulation: `read` gives the newest navigation (None when there is no usable fix, which
the mode machine turns into failsafe), `command` sends (n, alpha) through eq 1-2 to the card, and
`health` says whether the card answers, where its manual switch is and what is wrong.
"""

from __future__ import annotations

from formation_config.model import Formation
from swarm.core.boat import HardwareHealth, NavigationFix
from vessel.errors import InputError
from vessel.hw.config import HardwareConfig
from vessel.hw.nav import NavInput
from vessel.hw.ssc import ServoCard
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand


def field_origin(formation: Formation, hw: HardwareConfig) -> tuple[float, float, float]:
    if hw.nav.origin is not None:
        return hw.nav.origin
    if formation.origin is None:
        raise InputError(f"field navigation needs a geodetic origin: give the formation '{formation.fleet}' an "
                         f"[origin] table (lat, lon) or hardware file '{hw.source}' a nav.origin")
    lat, lon = formation.origin
    return (lat, lon, 0.0)


class FieldHardware:
    def __init__(self, hw: HardwareConfig, params: VesselParams, origin: tuple[float, float, float]) -> None:
        self.hw = hw
        self.params = params
        self.card = ServoCard(hw.card, params.max_rps, params.rudder_limit_rad)
        self.nav = NavInput(hw.nav, origin)
        self._faults_seen = 0

    def start(self) -> None:
        self.nav.start()
        self.card.start(wait_s=1.0)

    def read(self) -> NavigationFix | None:
        solution = self.nav.solution()
        # An INS measures its accelerations; NMEA's are differenced from the velocities.
        return None if solution is None else NavigationFix(*solution, accel_measured=self.hw.nav.source == "ins-udp")

    def command(self, command: ActuatorCommand) -> None:
        self.card.command(command.n_rps, command.alpha_rad)  # limited by the control stack

    def advance(self, dt: float) -> None:
        pass

    def health(self) -> HardwareHealth:
        faults = self.card.faults
        if faults != self._faults_seen:  # a fault since the last look, even one already over
            self._faults_seen = faults
            return HardwareHealth(False, self.card.manual, self.card.problem or self.card.last_fault)
        problem = self.card.problem if not self.card.connected else self.nav.problem
        return HardwareHealth(self.card.connected, self.card.manual, problem)

    def close(self) -> None:
        self.card.stop()  # neutral, then release
        self.nav.stop()
