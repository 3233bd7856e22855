"""An ArduPilot autopilot over MAVLink 2 (pymavlink frames, checks and defines the messages).

`MavlinkPort` is the seam: messages out (`send`), messages in (`recv`, bounded). `UdpPort` and
`SerialPort` are the real ones (`open_port` picks by the endpoint); a test hands `Autopilot` a double.
`Autopilot` keeps what the boat's computer needs of its autopilot:
- the newest HEARTBEAT of the autopilot's system: its mode and whether it is armed; the computer has
  the boat only in MANUAL and armed (`in_control`). The link counts as lost (`connected` False) after
  `heartbeat_timeout_s` (1 s) of silence: nothing at all from the autopilot, whose navigation streams
  at several hertz; or after `HEARTBEAT_STALE_S` without a HEARTBEAT, whose mode would be stale
  (ArduPilot sends one a second, so a 1 s bound on the heartbeat alone would trip on its jitter);
- navigation from GLOBAL_POSITION_INT, ATTITUDE and LOCAL_POSITION_NED (`vessel.hw.mavstate`);
- (n, alpha) through eq 1-2 and the card's pulse limits (`vessel.hw.ssc.pulses`) as RC_CHANNELS_OVERRIDE
  of the throttle and steering channels, resent at `override_hz`; a command not repeated within
  `command_timeout_s` decays to neutral; when the computer does not have the boat the channels are
  released to the radio, once a second;
- its own HEARTBEAT once a second (an onboard controller), which ArduPilot's GCS failsafe watches.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vessel.hw.config import HardwareConfig
from vessel.hw.mavlink_config import MavlinkConfig, parse_udp_endpoint
from vessel.hw.mavstate import MavNavAssembler, in_control, override_channels, release_channels
from vessel.hw.ssc import Pulses, neutral_pulses, pulses
from vessel.model.dynamics import BodyAcceleration, HullState

Solution = tuple[HullState, BodyAcceleration]
HEARTBEAT_STALE_S = 3.0  # three missed heartbeats: the mode the node goes by is no longer known
MODE_NAMES = {0: "MANUAL", 1: "ACRO", 3: "STEERING", 4: "HOLD", 5: "LOITER", 6: "FOLLOW", 7: "SIMPLE", 8: "DOCK",
              9: "CIRCLE", 10: "AUTO", 11: "RTL", 12: "SMART_RTL", 15: "GUIDED", 16: "INITIALISING"}


class MavlinkPort(Protocol):
    def send(self, msg: Any) -> None:
        """Pack one pymavlink message and put it on the link."""

    def recv(self, timeout_s: float) -> list[Any]:
        """The messages that arrived within `timeout_s` (maybe none)."""

    def close(self) -> None: ...


class _Framed:
    """pymavlink's MAVLink 2 framing with robust parsing: bytes that are not a frame are counted."""

    def __init__(self, system_id: int, component_id: int) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.bad = 0
        self._pack_lock = threading.Lock()  # the sequence number is the framing's own

    def pack(self, msg: Any) -> bytes:
        with self._pack_lock:
            return bytes(msg.pack(self.mav))

    def parse(self, data: bytes) -> list[Any]:
        out = []
        for msg in self.mav.parse_buffer(data) or ():
            if msg.get_type() == "BAD_DATA":
                self.bad += 1
            else:
                out.append(msg)
        return out


class UdpPort(_Framed):
    """`udpin`: listen on HOST:PORT and answer the last sender; `udpout`: send to HOST:PORT."""

    def __init__(self, endpoint: str, system_id: int, component_id: int) -> None:
        super().__init__(system_id, component_id)
        parsed = parse_udp_endpoint(endpoint)
        assert parsed is not None
        kind, host, port = parsed
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.peer: tuple[str, int] | None = None
        try:
            if kind == "udpin":
                self.sock.bind((host, port))
            else:
                self.peer = (host, port)
                self.sock.bind(("127.0.0.1" if host in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
        except OSError as exc:
            self.sock.close()
            raise OSError(f"MAVLink: cannot open {endpoint} ({exc})") from exc
        self.address: tuple[str, int] = self.sock.getsockname()

    def send(self, msg: Any) -> None:
        if self.peer is not None:
            with contextlib.suppress(OSError):
                self.sock.sendto(self.pack(msg), self.peer)

    def recv(self, timeout_s: float) -> list[Any]:
        ready, _, _ = select.select([self.sock], [], [], timeout_s)
        if not ready:
            return []
        try:
            data, sender = self.sock.recvfrom(65535)
        except OSError:
            return []
        if self.peer is None or self.peer != sender:
            self.peer = sender  # udpin: answer whoever speaks (one autopilot on the port)
        return self.parse(data)

    def close(self) -> None:
        self.sock.close()


class SerialPort(_Framed):
    """A telemetry radio or the autopilot's USB port (pyserial)."""

    def __init__(self, device: str, baud: int, system_id: int, component_id: int) -> None:
        import serial

        super().__init__(system_id, component_id)
        self.port = serial.serial_for_url(device, baudrate=baud, timeout=0.05, write_timeout=0.2)

    def send(self, msg: Any) -> None:
        with contextlib.suppress(Exception):
            self.port.write(self.pack(msg))

    def recv(self, timeout_s: float) -> list[Any]:
        self.port.timeout = timeout_s
        data = self.port.read(max(1, self.port.in_waiting))
        return self.parse(bytes(data)) if data else []

    def close(self) -> None:
        self.port.close()


def open_port(config: MavlinkConfig) -> MavlinkPort:
    if parse_udp_endpoint(config.endpoint) is not None:
        return UdpPort(config.endpoint, config.own_system_id, config.own_component_id)
    return SerialPort(config.endpoint, config.baud, config.own_system_id, config.own_component_id)


class Autopilot:
    """The autopilot at the other end of `port`; `poll` does one round (the thread calls it)."""

    def __init__(self, hw: HardwareConfig, max_rps: float, limit_rad: float, origin: tuple[float, float, float],
                 port: MavlinkPort | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        self.hw, self.config = hw, hw.mavlink
        self.max_rps, self.limit_rad = max_rps, limit_rad
        self.port = port
        self.clock = clock
        self.nav = MavNavAssembler(origin, max_age_s=hw.nav.max_age_s, accel_tau_s=hw.nav.accel_tau_s)
        self.neutral = neutral_pulses(hw.card, max_rps, limit_rad)
        self._lock = threading.Lock()
        self._target: Pulses = self.neutral
        self._last_command = -math.inf
        self._last_override = -math.inf
        self._last_heartbeat_out = -math.inf
        self._heartbeat_at: float | None = None
        self._heard_at: float | None = None  # the autopilot's newest message of any kind
        self.custom_mode = -1
        self.base_mode = 0
        self.overrides = 0
        self.releases = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- what the node asks ------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        beat, heard, now = self._heartbeat_at, self._heard_at, self.clock()
        return (beat is not None and heard is not None and now - beat <= HEARTBEAT_STALE_S
                and now - heard <= self.config.heartbeat_timeout_s)

    @property
    def in_control(self) -> bool:
        return self.connected and in_control(self.custom_mode, self.base_mode)

    def link_problem(self) -> str:
        where, now = f"autopilot {self.config.endpoint}", self.clock()
        if self._heartbeat_at is None or self._heard_at is None:
            return f"{where}: no HEARTBEAT from system {self.config.system_id} yet"
        if now - self._heard_at > self.config.heartbeat_timeout_s:
            return f"{where}: silent for {now - self._heard_at:.1f} s (limit {self.config.heartbeat_timeout_s:g} s)"
        return f"{where}: no HEARTBEAT for {now - self._heartbeat_at:.1f} s (limit {HEARTBEAT_STALE_S:g} s)"

    def mode_problem(self) -> str:
        name = MODE_NAMES.get(self.custom_mode, f"custom_mode {self.custom_mode}")
        if self.custom_mode != 0:
            return f"autopilot in {name}, not MANUAL: the pilot has the boat"
        return "autopilot in MANUAL but disarmed: the pilot has the boat"

    def solution(self) -> Solution | None:
        with self._lock:
            return self.nav.solution(self.clock())

    @property
    def nav_problem(self) -> str:
        with self._lock:
            self.nav.solution(self.clock())
            return self.nav.problem

    def command(self, n_rps: float, alpha_rad: float) -> Pulses:
        p = pulses(self.hw.card, n_rps, alpha_rad, self.max_rps, self.limit_rad)
        with self._lock:
            self._last_command = self.clock()
            self._target = p
        self._send_control(force=True)
        return p

    # -- the link ------------------------------------------------------------------------------

    def start(self) -> None:
        if self.port is None:
            self.port = open_port(self.config)
        self._thread = threading.Thread(target=self._run, name="mavlink", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Neutral, then the channels back to the radio, then close."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.port is not None:
            c = self.config
            if self.in_control:
                self._send_override(self.neutral)
            self.port.send(mavlink2.MAVLink_rc_channels_override_message(
                c.system_id, c.component_id, *release_channels(c.throttle_channel, c.steering_channel)))
            self.port.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.poll(0.02)

    def poll(self, timeout_s: float = 0.0) -> None:
        """Take in what arrived within `timeout_s`, then keep the override and the heartbeat alive."""
        assert self.port is not None
        for msg in self.port.recv(timeout_s):
            self.take(msg)
        self._send_control(force=False)
        now = self.clock()
        if now - self._last_heartbeat_out >= 1.0:
            self._last_heartbeat_out = now
            self.port.send(mavlink2.MAVLink_heartbeat_message(
                mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                mavlink2.MAV_STATE_ACTIVE, 3))

    def take(self, msg: Any) -> None:
        """One message from the link: only the autopilot's own system counts."""
        if msg.get_srcSystem() != self.config.system_id:
            return
        kind, now = msg.get_type(), self.clock()
        with self._lock:
            if msg.get_srcComponent() == self.config.component_id:
                self._heard_at = now
            if kind == "HEARTBEAT":
                if msg.get_srcComponent() != self.config.component_id or msg.type == mavlink2.MAV_TYPE_GCS:
                    return
                self._heartbeat_at, self.custom_mode, self.base_mode = now, int(msg.custom_mode), int(msg.base_mode)
            elif kind == "GLOBAL_POSITION_INT":
                self.nav.feed_position(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, msg.vx * 0.01, msg.vy * 0.01,
                                       msg.time_boot_ms * 1e-3, now)
            elif kind == "ATTITUDE":
                self.nav.feed_attitude(float(msg.yaw), float(msg.yawspeed), now)
            elif kind == "LOCAL_POSITION_NED":
                self.nav.feed_local_velocity(float(msg.vx), float(msg.vy), now)

    def _send_control(self, force: bool) -> None:
        now = self.clock()
        if not self.in_control:
            if now - self._last_override >= 1.0:  # the radio has the boat: release, once a second
                self._last_override = now
                c = self.config
                assert self.port is not None
                self.port.send(mavlink2.MAVLink_rc_channels_override_message(
                    c.system_id, c.component_id, *release_channels(c.throttle_channel, c.steering_channel)))
                self.releases += 1
            return
        with self._lock:
            if self._target != self.neutral and now - self._last_command > self.config.command_timeout_s:
                self._target = self.neutral  # the node stopped commanding: neutral
            target = self._target
        if force or now - self._last_override >= 0.9 / self.config.override_hz:
            self._last_override = now
            self._send_override(target)

    def _send_override(self, p: Pulses) -> None:
        c = self.config
        assert self.port is not None
        self.port.send(mavlink2.MAVLink_rc_channels_override_message(
            c.system_id, c.component_id, *override_channels(c.throttle_channel, c.steering_channel,
                                                            p.motor_us, p.rudder_us)))
        self.overrides += 1
