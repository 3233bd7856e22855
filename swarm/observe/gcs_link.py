"""The fleet as a ground station sees it: one MAVLink 2 system per boat (pymavlink frames the messages).

`GroundLink` holds one pymavlink encoder per boat (its system id: `first_system_id` + its place in
the formation file) and one UDP socket towards the ground station (QGroundControl and Mission
Planner listen on 14550). For each boat it sends HEARTBEAT once a second (MAV_TYPE_SURFACE_BOAT,
autopilot ArduPilot, the node's mode as a Rover custom mode: `MODES`), GLOBAL_POSITION_INT with
every new state (at most `position_hz`), and an alert as STATUSTEXT. A ground station's
COMMAND_LONG (MAV_CMD_DO_SET_MODE, MAV_CMD_NAV_RETURN_TO_LAUNCH) or SET_MODE for a boat is handed
to `on_command(boat, command)`, which forwards it as the operator's command and says whether the
boat took it; the answer goes back as COMMAND_ACK.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pymap3d
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

# The node's mode as an ArduPilot Rover custom mode, so that a ground station names it: the mode a
# Rover would be in to do what the boat does. Failsafe depends on the file's action.
MODES = {"manual": 0, "init": 3, "formation": 6, "degraded": 6, "rejoin": 15, "transition": 15, "idle": 4}
FAILSAFE_MODES = {"hold": 5, "return": 11, "drift": 4}  # LOITER, RTL, HOLD (a Rover in HOLD drifts)
GCS_COMMANDS = {4: "stop", 5: "hold", 6: "start", 10: "start", 15: "start", 11: "return", 12: "return"}
SEVERITY = {"error": mavlink2.MAV_SEVERITY_ERROR, "warning": mavlink2.MAV_SEVERITY_WARNING,
            "info": mavlink2.MAV_SEVERITY_INFO}
CommandSink = Callable[[str, str], tuple[bool, str]]  # boat, command -> (accepted, why)


@dataclass(frozen=True, slots=True)
class BoatMode:
    """What a HEARTBEAT says of a boat."""

    custom_mode: int
    base_mode: int
    system_status: int


def boat_mode(mode: str, failsafe_action: str = "hold") -> BoatMode:
    """The HEARTBEAT fields of a node in `mode` (docs/field.md, "The ground station")."""
    custom = FAILSAFE_MODES.get(failsafe_action, 4) if mode == "failsafe" else MODES.get(mode, 4)
    base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if mode != "idle":
        base |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    if mode == "manual":
        base |= mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    elif mode in ("init", "formation", "degraded", "rejoin", "transition"):
        base |= mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
    status = {"idle": mavlink2.MAV_STATE_STANDBY, "failsafe": mavlink2.MAV_STATE_CRITICAL}.get(
        mode, mavlink2.MAV_STATE_ACTIVE)
    return BoatMode(custom, base, status)


def gcs_command(msg: Any) -> str | None:
    """The operator's command a ground station's message asks for; None for one the fleet does not take."""
    kind = msg.get_type()
    if kind == "COMMAND_LONG" and msg.command == mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return "return"
    if kind == "COMMAND_LONG" and msg.command == mavlink2.MAV_CMD_DO_SET_MODE:
        return GCS_COMMANDS.get(int(msg.param2))
    if kind == "SET_MODE":
        return GCS_COMMANDS.get(int(msg.custom_mode))
    return None


class GroundLink:
    """Every boat of `boats` (in order) towards the ground station at `to` (host, port)."""

    def __init__(self, boats: list[str], to: tuple[str, int], origin: tuple[float, float],
                 failsafe: dict[str, str] | None = None, on_command: CommandSink | None = None,
                 first_system_id: int = 1, position_hz: float = 5.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.boats, self.to, self.origin = boats, to, origin
        self.failsafe = failsafe or {}
        self.on_command = on_command or (lambda boat, command: (False, "commands are not forwarded"))
        self.system_ids = {b: first_system_id + k for k, b in enumerate(boats)}
        self.by_system = {s: b for b, s in self.system_ids.items()}
        self.mav = {b: mavlink2.MAVLink(None, srcSystem=s, srcComponent=1) for b, s in self.system_ids.items()}
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True
        self.modes: dict[str, str] = {}
        self.position_period_s = 1.0 / position_hz
        self._position_at: dict[str, float] = {}
        self.clock = clock
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1" if to[0] in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
        self._lock = threading.Lock()
        self._next_heartbeat = 0.0
        self.sent = {"HEARTBEAT": 0, "GLOBAL_POSITION_INT": 0, "STATUSTEXT": 0, "COMMAND_ACK": 0}

    def _send(self, boat: str, msg: Any) -> None:
        with self._lock:
            data = bytes(msg.pack(self.mav[boat]))
        with contextlib.suppress(OSError):
            self.sock.sendto(data, self.to)
        self.sent[msg.get_type()] = self.sent.get(msg.get_type(), 0) + 1

    def state(self, boat: str, t_s: float, mode: str, x: float, y: float, theta: float, u: float,
              v: float) -> None:
        """A boat's new state (its mode and hull); its position goes out at most `position_hz`."""
        if boat not in self.system_ids:
            return
        self.modes[boat] = mode
        now = self.clock()
        if now - self._position_at.get(boat, -math.inf) < self.position_period_s:
            return
        self._position_at[boat] = now
        lat, lon, _ = pymap3d.ned2geodetic(x, y, 0.0, self.origin[0], self.origin[1], 0.0)
        c, s = math.cos(theta), math.sin(theta)
        vn, ve = u * c - v * s, u * s + v * c
        self._send(boat, mavlink2.MAVLink_global_position_int_message(
            int(t_s * 1000.0) % (1 << 32), round(float(lat) * 1e7), round(float(lon) * 1e7), 0, 0,
            max(-32768, min(32767, round(vn * 100.0))), max(-32768, min(32767, round(ve * 100.0))), 0,
            round(math.degrees(theta) % 360.0 * 100.0) % 36000))

    def alert(self, boat: str, level: str, text: str) -> None:
        if boat in self.system_ids:
            self._send(boat, mavlink2.MAVLink_statustext_message(
                SEVERITY.get(level, mavlink2.MAV_SEVERITY_NOTICE), text.encode("utf-8")[:50]))

    def heartbeats(self) -> None:
        """One HEARTBEAT per boat seen (a boat not heard from yet is not shown)."""
        for boat in self.boats:
            if boat in self.modes:
                m = boat_mode(self.modes[boat], self.failsafe.get(boat, "hold"))
                self._send(boat, mavlink2.MAVLink_heartbeat_message(
                    mavlink2.MAV_TYPE_SURFACE_BOAT, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, m.base_mode,
                    m.custom_mode, m.system_status, 3))

    def poll(self, timeout_s: float) -> None:
        """Heartbeats when due, then what the ground station sent within `timeout_s`."""
        now = self.clock()
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + 1.0
            self.heartbeats()
        ready, _, _ = select.select([self.sock], [], [], timeout_s)
        if not ready:
            return
        try:
            data = self.sock.recv(65535)
        except OSError:
            return
        for msg in self.parser.parse_buffer(data) or ():
            if msg.get_type() in ("COMMAND_LONG", "SET_MODE"):  # answered on a thread: heartbeats go on
                threading.Thread(target=self.take, args=(msg,), name="gcs-command", daemon=True).start()

    def take(self, msg: Any) -> None:
        boat = self.by_system.get(int(msg.target_system))
        if boat is None:
            return
        command = gcs_command(msg)
        accepted, why = (False, "not an operator command of the fleet") if command is None else \
            self.on_command(boat, command)
        if msg.get_type() == "COMMAND_LONG":
            result = mavlink2.MAV_RESULT_ACCEPTED if accepted else (
                mavlink2.MAV_RESULT_UNSUPPORTED if command is None else mavlink2.MAV_RESULT_DENIED)
            self._send(boat, mavlink2.MAVLink_command_ack_message(
                msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        if not accepted:
            self.alert(boat, "warning", f"{command or 'command'} refused: {why}")

    def close(self) -> None:
        self.sock.close()
