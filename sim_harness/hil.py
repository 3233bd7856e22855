"""Hardware in the loop: one simulated boat driven through the field adapters.

`swarm sim hil-bridge` stands between the world and a vessel node run with `--io field`:
- the world's navigation for the vessel (`sim/<id>/nav`) goes out as NMEA 0183 over UDP, the
  sentences a GPS and a gyro compass give (GGA position, VTG course and speed, HDT heading, ROT
  rate of turn), converted to latitude and longitude about the origin;
- the node's servo card is a `PtyCard`; each new pulse width becomes (n, alpha) by the inverse
  of eq 1-2 and goes to the world as the vessel's act.
The node thus runs the same serial, NMEA and navigation code as on the water. With `--io mavlink`
the bridge is an ArduPilot autopilot instead (`sim_harness.autopilot_emulator`): the world's
navigation as its MAVLink messages, its RC override back as the vessel's act, and the node runs
`--io mavlink`.
Like every node it runs under `swarm.runtime.processes.serve`: SIGINT, SIGTERM, SIGHUP or the end of its
launcher (its lifeline) stop it, and on the way out it sends the world a neutral act for the boat
and closes the card's pty (the link to it goes too).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import socket
import threading
from pathlib import Path
from typing import Any

import pymap3d
import zenoh

from formation_config.fileformat import load_formation
from sim_harness.autopilot_emulator import AutopilotEmulator
from sim_harness.card_emulator import PtyCard
from swarm.roles.field import field_origin
from swarm.roles.world_link import WorldLink
from swarm.runtime.session import options_from_args
from swarm.wire import codec, keys
from vessel.hw import nmea, nmea_write
from vessel.hw.config import HardwareConfig, load_hardware, parse_host_port
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand


def nmea_burst(nav: codec.Nav, origin: tuple[float, float, float]) -> bytes:
    """The sentences of one navigation sample, heading first and position last (a receiver's
    epoch is complete when the position arrives). Simulated time is the UTC time of day."""
    st = nav.state
    lat, lon, alt = pymap3d.ned2geodetic(st.x, st.y, 0.0, *origin)
    c, s = math.cos(st.theta), math.sin(st.theta)
    vn, ve = st.u * c - st.v * s, st.u * s + st.v * c
    cog = math.degrees(math.atan2(ve, vn)) % 360.0
    return "".join((nmea_write.hdt(math.degrees(st.theta) % 360.0),
                    nmea_write.rot(math.degrees(st.r) * 60.0),
                    nmea_write.vtg(cog, math.hypot(vn, ve)),
                    nmea_write.gga(nav.t % nmea.DAY_S, float(lat), float(lon), alt_m=float(alt)))).encode("ascii")


class _WorldSide:
    """What both bridges do on the world's side: the boat's acts to the world (at the newest tick
    heard), a liveliness token as `<id>-card`, and on the way out a neutral act and the links closed."""

    session: zenoh.Session
    fleet: str
    vessel_id: str
    world: WorldLink
    _token: Any = None

    @property
    def bridge_id(self) -> str:
        return f"{self.vessel_id}-card"

    def _declare_token(self) -> None:
        self._token = self.session.liveliness().declare_token(keys.alive(self.fleet, self.bridge_id))

    def _act(self, n: float, alpha: float) -> None:
        latest = self.world.latest
        with contextlib.suppress(zenoh.ZError):
            self.world.send(ActuatorCommand(n, alpha), latest.tick if latest is not None else 0)

    def _close(self) -> None:
        """The boat's own side, closed (its card, its autopilot)."""

    def run(self, stop: threading.Event) -> None:
        try:
            while not stop.wait(0.2):
                pass
        finally:
            with contextlib.suppress(Exception):
                self._act(0.0, 0.0)  # the boat's computer is gone: its card goes neutral
            if self._token is not None:
                with contextlib.suppress(Exception):
                    self._token.undeclare()
            self.world.close()
            self._close()


class Bridge(_WorldSide):
    """The world's side of one boat in the loop: its navigation out as NMEA, its card's pulses in as acts."""

    def __init__(self, session: zenoh.Session, fleet: str, vessel_id: str, hw: HardwareConfig,
                 params: VesselParams, link: Path, nmea_to: tuple[str, int],
                 origin: tuple[float, float, float]) -> None:
        self.session = session
        self.fleet = fleet
        self.vessel_id = vessel_id
        self.origin = origin
        self.nmea_to = nmea_to
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.card = PtyCard(link, hw.card, params.max_rps, params.rudder_limit_rad, on_pulse=self._send_act)
        self.world = WorldLink(session, fleet, vessel_id, on_nav=self._on_nav)  # sim/<id>/nav in, act out
        self.sent = 0

    def start(self) -> None:
        self.card.start()
        self._declare_token()

    def _on_nav(self, msg: codec.Nav) -> None:
        with contextlib.suppress(OSError):
            self.sock.sendto(nmea_burst(msg, self.origin), self.nmea_to)
            self.sent += 1

    def _send_act(self) -> None:
        self._act(*self.card.command())

    def _close(self) -> None:
        self.card.stop()
        self.sock.close()


class MavlinkBridge(_WorldSide):
    """The world's side of one boat in the loop through its autopilot: navigation out as MAVLink, the
    RC override in as acts."""

    def __init__(self, session: zenoh.Session, fleet: str, vessel_id: str, hw: HardwareConfig,
                 params: VesselParams, origin: tuple[float, float, float]) -> None:
        from vessel.hw.mavlink_config import parse_udp_endpoint

        self.session, self.fleet, self.vessel_id = session, fleet, vessel_id
        endpoint = parse_udp_endpoint(hw.mavlink.endpoint)
        if endpoint is None or endpoint[0] != "udpin":
            from vessel.errors import InputError

            raise InputError(f"the autopilot emulator needs mavlink.endpoint udpin:HOST:PORT in '{hw.source}'")
        host = "127.0.0.1" if endpoint[1] in ("0.0.0.0", "") else endpoint[1]
        self.autopilot = AutopilotEmulator((host, endpoint[2]), hw.card, hw.mavlink, params.max_rps,
                                           params.rudder_limit_rad, origin, on_act=self._act)
        self.world = WorldLink(session, fleet, vessel_id, on_nav=self._on_nav)

    def start(self) -> None:
        self.autopilot.start()
        self._declare_token()

    def _on_nav(self, msg: codec.Nav) -> None:
        self.autopilot.send_nav(msg.t, msg.state)

    def _close(self) -> None:
        self.autopilot.stop()


def run_bridge(args: argparse.Namespace) -> int:
    from swarm.runtime.processes import serve

    formation = load_formation(args.formation)
    if args.id not in [v.id for v in formation.vessels]:
        from vessel.errors import InputError

        raise InputError(f"'{args.id}' is not a vessel of fleet '{formation.fleet}'")
    hw = load_hardware(args.hw)
    params = formation.vessel(args.id).settings.params
    origin = field_origin(formation, hw)  # the node's own rule, so both ends use one frame
    if getattr(args, "io", "ssc") == "mavlink":
        return serve(options_from_args(args),
                     lambda s: MavlinkBridge(s, formation.fleet, args.id, hw, params, origin))
    if not args.nmea_to:
        from vessel.errors import InputError

        raise InputError("swarm sim hil-bridge --io ssc needs --nmea-to HOST:PORT")
    target = parse_host_port(args.nmea_to, "--nmea-to")
    link = Path(hw.card.port)
    return serve(options_from_args(args),
                 lambda s: Bridge(s, formation.fleet, args.id, hw, params, link, target, origin))
