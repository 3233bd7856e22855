"""The servo switch card over pyserial: (n, alpha) -> eq 1-2 pulse widths -> frames on the line.

`pulses` and `command_frames` are pure. `ServoCard` owns the port:
- neutral (motor stopped: eq 1 at n = 0; rudder centred: eq 2 at alpha = 0) is written on open, on
  stop, after a fault and as the first frame after every reconnect;
- the current frames are resent at `keepalive_hz`, so a card with a serial timeout set holds only as
  long as the computer is alive; a command not repeated within `command_timeout_s` decays to neutral
  (the node's thread, not only this one, must be alive for the boat to move);
- a serial error closes the port, reports a fault and reconnects with a doubling back-off
  (reconnect_min_s up to reconnect_max_s); the node holds failsafe meanwhile (`connected` is False);
- where the card reports the manual / computer switch (a Maestro input channel) it is read on every
  keep-alive; two equal readings in a row are needed to change it, so a stray byte cannot flip it;
  five requests in a row without an answer are a fault.
"""

from __future__ import annotations

import contextlib
import math
import termios
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import serial

from vessel.hw.config import CardConfig
from vessel.hw.frames import (
    maestro_get_position,
    maestro_set_target,
    minissc_frame,
    minissc_position,
    parse_position_reply,
)
from vessel.model.pulse import esc_pulse_us, servo_pulse_us

EventSink = Callable[[str, str, str], None]  # level, code, text
SILENT_REPLIES = 5  # Get Position requests in a row without an answer that count as a fault
# What a port can raise once its device is gone: pyserial's own errors, OSError, termios.error (from
# a flush on a hung-up tty), ValueError and TypeError (a port closed under the call).
PORT_ERRORS: tuple[type[BaseException], ...] = (serial.SerialException, OSError, ValueError, TypeError,
                                                termios.error)


@dataclass(frozen=True, slots=True)
class Pulses:
    motor_us: float
    rudder_us: float
    clamped: bool  # a request outside the speed, angle or pulse range


def pulses(card: CardConfig, n_rps: float, alpha_rad: float, max_rps: float, limit_rad: float) -> Pulses:
    """Eq 1 and eq 2 with the card's calibration, then the channels' pulse limits."""
    if not (math.isfinite(n_rps) and math.isfinite(alpha_rad)):
        n_rps, alpha_rad = 0.0, 0.0  # nothing undefined reaches the boat
    motor = esc_pulse_us(n_rps, max_rps, card.calibration)
    rudder = servo_pulse_us(alpha_rad, limit_rad, card.calibration)
    m = min(max(motor.value, card.motor_min_us), card.motor_max_us)
    r = min(max(rudder.value, card.rudder_min_us), card.rudder_max_us)
    return Pulses(m, r, motor.clamped or rudder.clamped or m != motor.value or r != rudder.value)


def neutral_pulses(card: CardConfig, max_rps: float, limit_rad: float) -> Pulses:
    return pulses(card, 0.0, 0.0, max_rps, limit_rad)


def command_frames(card: CardConfig, p: Pulses) -> bytes:
    """The bytes that set both channels to `p` in the card's protocol."""
    if card.protocol == "maestro":
        return (maestro_set_target(card.motor_channel, p.motor_us)
                + maestro_set_target(card.rudder_channel, p.rudder_us))
    n, rng = card.minissc_neutral_us, card.minissc_range_us
    return (minissc_frame(card.motor_channel, minissc_position(p.motor_us, n, rng))
            + minissc_frame(card.rudder_channel, minissc_position(p.rudder_us, n, rng)))


def open_port(card: CardConfig) -> Any:
    """A pyserial port (device path or pyserial URL), raw, with read and write timeouts."""
    return serial.serial_for_url(card.port, baudrate=card.baud, timeout=min(0.05, 0.5 / card.keepalive_hz),
                                 write_timeout=card.write_timeout_s)


class ServoCard:
    """The card on `card.port`; `command` may be called from any thread."""

    def __init__(self, card: CardConfig, max_rps: float, limit_rad: float,
                 on_event: EventSink | None = None, opener: Callable[[CardConfig], Any] = open_port) -> None:
        self.card = card
        self.max_rps, self.limit_rad = max_rps, limit_rad
        self.neutral = neutral_pulses(card, max_rps, limit_rad)
        self._on_event = on_event or (lambda level, code, text: None)
        self._opener = opener
        self._lock = threading.Lock()
        self._port: Any = None
        self._target = self.neutral
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_write = -math.inf
        self._last_command = -math.inf  # when the caller last commanded (the watchdog's clock)
        self._silent_replies = 0
        self._switch_raw: list[bool] = []
        self.manual = card.switch.source == "fixed-manual"
        self.problem = "not opened"
        self.faults = 0
        self.last_fault = ""
        self.reconnects = 0
        self.frames_written = 0

    @property
    def connected(self) -> bool:
        return self._port is not None

    def start(self, wait_s: float = 0.0) -> bool:
        """Open the port (neutral first) and start the keep-alive; a port that is not there yet is
        retried in the background. Waits up to `wait_s` for the first open; returns `connected`."""
        self._try_open(first=True)
        self._thread = threading.Thread(target=self._run, name="ssc-keepalive", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + wait_s
        while not self.connected and time.monotonic() < deadline:
            self._stop.wait(0.01)
        return self.connected

    def command(self, n_rps: float, alpha_rad: float) -> Pulses:
        """Send (n, alpha) now and keep it alive. The caller must repeat it within
        `card.command_timeout_s`, or the keep-alive goes to neutral (a hung computer stops the boat)."""
        p = pulses(self.card, n_rps, alpha_rad, self.max_rps, self.limit_rad)
        with self._lock:
            self._last_command = time.monotonic()
            self._target = p
            if self._port is not None:
                self._write(command_frames(self.card, p))
        return p

    def stop(self) -> None:
        """Neutral, then close: the boat is left with the motor stopped and the rudder centred."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with self._lock:
            self._target = self.neutral
            if self._port is not None:
                self._write(command_frames(self.card, self.neutral))
            self._close()
        self.problem = "stopped"

    # -- inside the lock ---------------------------------------------------------------------

    def _write(self, data: bytes) -> bool:
        try:
            self._port.write(data)  # bounded by the port's write timeout (no flush: tcdrain has none)
        except PORT_ERRORS as exc:
            self._fault(f"write failed ({exc})")
            return False
        self._last_write = time.monotonic()
        self.frames_written += 1
        return True

    def _fault(self, why: str) -> None:
        self.faults += 1
        self._close()
        self._target = self.neutral
        self.problem = self.last_fault = f"servo card {self.card.port}: {why}"
        self._on_event("error", "ssc.fault", f"{self.problem}; failsafe, reconnecting")

    def _close(self) -> None:
        if self._port is not None:
            with contextlib.suppress(Exception):
                self._port.close()
        self._port = None

    def _try_open(self, first: bool = False) -> bool:
        try:
            port = self._opener(self.card)
        except PORT_ERRORS as exc:
            if first:
                self.problem = f"servo card {self.card.port} cannot be opened ({exc})"
                self._on_event("error", "ssc.open", f"{self.problem}; retrying")
            return False
        with self._lock:
            self._port = port
            self._target = self.neutral
            if not self._write(command_frames(self.card, self.neutral)):
                return False
            self.problem = ""
        if not first:
            self.reconnects += 1
            self._on_event("info", "ssc.reconnected", f"servo card {self.card.port} back; neutral sent")
        return True

    def _read_switch(self) -> None:
        sw = self.card.switch
        if sw.source != "maestro-input":
            return
        try:
            self._port.reset_input_buffer()  # stray bytes on the line are not an answer
            self._port.write(maestro_get_position(sw.channel))
            reply = self._port.read(2)
        except PORT_ERRORS as exc:
            self._fault(f"switch read failed ({exc})")
            return
        if len(reply) != 2:
            self._silent_replies += 1
            if self._silent_replies >= SILENT_REPLIES:
                self._fault(f"no answer to Get Position on channel {sw.channel} {SILENT_REPLIES} times in a row")
            return  # no answer this time: keep the last reading
        self._silent_replies = 0
        value = parse_position_reply(reply)
        if value > 1023:
            return  # an input channel reads 0-1023: this is not its answer
        high = value >= sw.threshold
        self._switch_raw = ([*self._switch_raw, high])[-2:]
        if len(self._switch_raw) == 2 and self._switch_raw[0] == self._switch_raw[1]:
            manual = high == (sw.manual_when == "high")
            if manual != self.manual:
                self.manual = manual
                self._on_event("warning" if manual else "info", "ssc.switch",
                               "card switched to manual (radio)" if manual else "card switched to computer")

    def _run(self) -> None:
        period = 1.0 / self.card.keepalive_hz
        backoff = self.card.reconnect_min_s
        while not self._stop.is_set():
            if self._port is None:
                if self._stop.wait(backoff):
                    break
                if self._try_open():
                    backoff = self.card.reconnect_min_s
                else:
                    backoff = min(2.0 * backoff, self.card.reconnect_max_s)
                continue
            with self._lock:
                now = time.monotonic()
                if self._target != self.neutral and now - self._last_command > self.card.command_timeout_s:
                    self._target = self.neutral
                    self._on_event("error", "ssc.watchdog", f"no command for {self.card.command_timeout_s:g} s: "
                                   "servo card set to neutral")
                if self._port is not None and now - self._last_write >= 0.9 * period:
                    self._write(command_frames(self.card, self._target))
                if self._port is not None:
                    if self.card.switch.source == "maestro-input":
                        self._read_switch()
                    else:
                        try:
                            self._port.reset_input_buffer()  # nothing to read: do not let bytes pile up
                        except PORT_ERRORS as exc:
                            self._fault(f"flush failed ({exc})")
            self._stop.wait(period)
