"""An ArduPilot Rover autopilot over MAVLink 2 on loopback UDP, so that a simulated boat runs
through the same MAVLink code as a real one (`swarm sim run ... --hil F1 --hil-io mavlink`).

Towards the node it is what a boat's autopilot is: HEARTBEAT once a second (a surface boat,
ArduPilot, MANUAL and armed unless told otherwise: `custom_mode`, `armed`), and for every navigation
sample of the world ATTITUDE, LOCAL_POSITION_NED and GLOBAL_POSITION_INT (position last: an epoch
is complete when it arrives), latitude and longitude about the origin with pymap3d. It obeys
RC_CHANNELS_OVERRIDE of the throttle and steering channels as ArduPilot does in MANUAL: a channel
released (or never overridden) is the radio's, here neutral; an override older than
`override_timeout_s` (RC_OVERRIDE_TIME, 3 s by default) is dropped, so the boat goes neutral. The
pulse widths become (n, alpha) by the inverse of eq 1-2 and are handed to `on_act`.
`silent` stops every message towards the node (a cut telemetry link, for tests).
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import threading
import time
from collections.abc import Callable

import pymap3d
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vessel.hw.config import CardConfig
from vessel.hw.mavlink_config import MavlinkConfig
from vessel.hw.mavstate import ARMED_FLAG, MANUAL_MODE, channel_pulse
from vessel.hw.nmea import WGS84
from vessel.model.dynamics import HullState
from vessel.model.pulse import esc_speed_rps, servo_angle_rad

RC_OVERRIDE_TIME_S = 3.0  # ArduPilot's default
ActSink = Callable[[float, float], None]  # n [rev/s], alpha [rad]


class AutopilotEmulator:
    """The autopilot of one boat: sends to the node at `node` (its udpin endpoint), answers from a
    port of its own on 127.0.0.1."""

    def __init__(self, node: tuple[str, int], card: CardConfig, mav: MavlinkConfig, max_rps: float,
                 limit_rad: float, origin: tuple[float, float, float], on_act: ActSink | None = None,
                 override_timeout_s: float = RC_OVERRIDE_TIME_S, clock: Callable[[], float] = time.monotonic) -> None:
        self.node, self.card, self.config = node, card, mav
        self.max_rps, self.limit_rad = max_rps, limit_rad
        self.origin = origin
        self.on_act = on_act or (lambda n, alpha: None)
        self.override_timeout_s = override_timeout_s
        self.clock = clock
        self.mav = mavlink2.MAVLink(None, srcSystem=mav.system_id, srcComponent=mav.component_id)
        self.mav.robust_parsing = True
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.custom_mode = MANUAL_MODE
        self.armed = True
        self.silent = False
        self.pulses: dict[int, float] = {}
        self.override_at: float | None = None
        self.overrides = 0
        self.releases = 0
        self.heartbeats = 0
        self.nav_sent = 0
        self.timeouts = 0
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.commanded = threading.Event()  # set by the first override that moves a channel

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="autopilot-emulator", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.sock.close()

    # -- towards the node ------------------------------------------------------------------------

    def _send(self, *messages: object) -> None:
        if self.silent:
            return
        with self._send_lock:
            data = b"".join(bytes(m.pack(self.mav)) for m in messages)  # type: ignore[attr-defined]
        with contextlib.suppress(OSError):
            self.sock.sendto(data, self.node)

    def heartbeat(self) -> None:
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        base |= ARMED_FLAG if self.armed else 0
        self._send(mavlink2.MAVLink_heartbeat_message(
            mavlink2.MAV_TYPE_SURFACE_BOAT, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, base, self.custom_mode,
            mavlink2.MAV_STATE_ACTIVE, 3))
        self.heartbeats += 1

    def send_nav(self, t_s: float, st: HullState) -> None:
        """The world's sample at simulated time `t_s` as the autopilot's EKF would give it."""
        lat, lon, alt = pymap3d.ned2geodetic(st.x, st.y, 0.0, *self.origin, ell=WGS84)
        c, s = math.cos(st.theta), math.sin(st.theta)
        vn, ve = st.u * c - st.v * s, st.u * s + st.v * c
        boot_ms = round(t_s * 1000.0) % (1 << 32)
        heading_cdeg = round(math.degrees(st.theta) % 360.0 * 100.0) % 36000
        self._send(mavlink2.MAVLink_attitude_message(boot_ms, 0.0, 0.0, st.theta, 0.0, 0.0, st.r),
                   mavlink2.MAVLink_local_position_ned_message(boot_ms, st.x, st.y, 0.0, vn, ve, 0.0),
                   mavlink2.MAVLink_global_position_int_message(
                       boot_ms, round(float(lat) * 1e7), round(float(lon) * 1e7),
                       round(float(alt) * 1000.0), 0, round(vn * 100.0), round(ve * 100.0), 0,
                       heading_cdeg))
        self.nav_sent += 1

    # -- from the node ---------------------------------------------------------------------------

    def command(self) -> tuple[float, float]:
        """(n [rev/s], alpha [rad]) the autopilot drives: the override's pulses while in force, in
        MANUAL and armed; else neutral (the radio's sticks at rest)."""
        fresh = self.override_at is not None and self.clock() - self.override_at <= self.override_timeout_s
        motor = self.pulses.get(self.config.throttle_channel) if fresh else None
        rudder = self.pulses.get(self.config.steering_channel) if fresh else None
        if not (self.armed and self.custom_mode == MANUAL_MODE):
            motor = rudder = None
        n = 0.0 if motor is None else esc_speed_rps(motor, self.max_rps, self.card.calibration).value
        alpha = 0.0 if rudder is None else servo_angle_rad(rudder, self.limit_rad, self.card.calibration).value
        return n, alpha

    def take(self, msg: object) -> None:
        if getattr(msg, "get_type", lambda: "")() != "RC_CHANNELS_OVERRIDE":
            return
        raw = [getattr(msg, f"chan{i}_raw") for i in range(1, 19)]
        if msg.target_system != self.config.system_id:  # type: ignore[attr-defined]
            return
        moved = False
        for ch in (self.config.throttle_channel, self.config.steering_channel):
            value, width = raw[ch - 1], channel_pulse(raw, ch)
            if width is not None:
                self.pulses[ch], moved = width, True
            elif value != 65535:  # released to the radio
                self.pulses.pop(ch, None)
        if moved:
            self.override_at = self.clock()
            self.overrides += 1
            self.commanded.set()
        else:
            self.releases += 1
        self.on_act(*self.command())

    def _run(self) -> None:
        next_heartbeat = 0.0
        timed_out = False
        while not self._stop.is_set():
            now = self.clock()
            if now >= next_heartbeat:
                next_heartbeat = now + 1.0
                self.heartbeat()
            expired = self.override_at is not None and now - self.override_at > self.override_timeout_s
            if expired and not timed_out:  # RC_OVERRIDE_TIME passed without an override: neutral
                self.timeouts += 1
                self.on_act(*self.command())
            timed_out = expired
            try:
                ready, _, _ = select.select([self.sock], [], [], 0.05)
                if not ready:
                    continue
                data = self.sock.recv(65535)
            except (OSError, ValueError):
                if self._stop.is_set():
                    break
                continue
            for msg in self.mav.parse_buffer(data) or ():
                self.take(msg)
