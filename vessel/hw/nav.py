"""Navigation input: NMEA 0183 over UDP or serial, or the INS state packet over UDP, read on a
thread into the newest navigation solution (`vessel.hw.nmea` does the decoding).

Nothing that arrives can stop the reader: a datagram or line that does not decode is counted in
`rejected` and dropped; a serial error closes the port and reopens it with a back-off.
"""

from __future__ import annotations

import contextlib
import math
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import serial

from vessel.hw.config import NavConfig, parse_host_port
from vessel.hw.ins import ins_solution, unpack_ins
from vessel.hw.navstate import NavAssembler
from vessel.hw.nmea import LineSplitter, NmeaError, parse_sentence
from vessel.model.dynamics import BodyAcceleration, HullState

Solution = tuple[HullState, BodyAcceleration]


class NavInput:
    """The newest navigation from `config.source`, about `origin` = (lat, lon, alt)."""

    def __init__(self, config: NavConfig, origin: tuple[float, float, float],
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config
        self.origin = origin
        self.clock = clock
        self.assembler = NavAssembler(origin, max_age_s=config.max_age_s, min_quality=config.min_quality,
                                      accel_tau_s=config.accel_tau_s)
        self._lock = threading.Lock()
        self._ins: tuple[float, Any] | None = None  # reception time, packet
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._sock: socket.socket | None = None
        self.received = 0
        self.rejected = 0
        self.last_error = ""
        self._port_down = False
        self.address: tuple[str, int] | None = None

    def start(self) -> None:
        if self.config.source in ("nmea-udp", "ins-udp"):
            host, port = parse_host_port(self.config.udp, "nav.udp")
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # no SO_REUSEADDR: one listener per port
            try:
                sock.bind((host, port))
            except OSError as exc:
                sock.close()
                raise OSError(f"navigation: cannot listen on UDP {host}:{port} ({exc})") from exc
            sock.settimeout(0.1)
            self._sock = sock
            self.address = sock.getsockname()
            target = self._run_udp
        else:
            target = self._run_serial
        self._thread = threading.Thread(target=target, name="nav-input", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._sock is not None:
            self._sock.close()

    # -- decoding (also used directly by tests and the monitor) ------------------------------

    def feed_datagram(self, data: bytes) -> None:
        now = self.clock()
        if self.config.source == "ins-udp":
            try:
                packet = unpack_ins(data)
            except NmeaError as exc:
                self._reject(exc)
                return
            with self._lock:
                self._ins = (now, packet)
                self.received += 1
            return
        for line in data.splitlines():
            if line.strip():
                self.feed_line(line, now)

    def feed_line(self, line: bytes, now: float | None = None) -> None:
        try:
            sentence = parse_sentence(line)
        except NmeaError as exc:
            self._reject(exc)
            return
        with self._lock:
            self.assembler.feed(sentence, self.clock() if now is None else now)
            self.received += 1

    def _reject(self, exc: Exception) -> None:
        with self._lock:
            self.rejected += 1
            self.last_error = str(exc)

    def solution(self) -> Solution | None:
        now = self.clock()
        with self._lock:
            if self.config.source == "ins-udp":
                return self._ins_solution(now)
            return self.assembler.solution(now)

    def _ins_solution(self, now: float) -> Solution | None:
        if self._ins is None:
            return None
        at, packet = self._ins
        if now - at > self.config.max_age_s or not packet.fix_valid:
            return None
        return ins_solution(packet, self.origin)

    @property
    def problem(self) -> str:
        now = self.clock()
        if self._port_down:
            return self.last_error
        with self._lock:
            if self.config.source != "ins-udp":
                self.assembler.solution(now)
                return str(self.assembler.problem)
            if self._ins is None:
                return "navigation: no INS packet yet"
            at, packet = self._ins
            if not packet.fix_valid:
                return "navigation: the INS reports no valid fix"
            if now - at > self.config.max_age_s:
                return f"navigation: newest INS packet is {now - at:.2f} s old"
            return ""

    # -- readers -----------------------------------------------------------------------------

    def _run_udp(self) -> None:
        assert self._sock is not None
        while not self._stop.is_set():
            try:
                data = self._sock.recv(65535)
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    break
                continue
            try:
                self.feed_datagram(data)
            except Exception as exc:
                self._reject(exc)

    def _run_serial(self) -> None:
        splitter = LineSplitter()
        port: Any = None
        backoff = 0.05
        while not self._stop.is_set():
            if port is None:
                try:
                    port = serial.serial_for_url(self.config.port, baudrate=self.config.baud, timeout=0.1)
                    backoff = 0.05
                except (serial.SerialException, OSError, ValueError) as exc:
                    self.last_error = f"navigation port {self.config.port} cannot be opened ({exc})"
                    self._port_down = True
                    self._stop.wait(backoff)
                    backoff = min(2 * backoff, 1.0)
                    continue
            try:
                data = port.read(256)
            except Exception as exc:
                self.last_error = f"navigation port {self.config.port}: {exc}"
                self._port_down = True
                with contextlib.suppress(Exception):
                    port.close()
                port = None
                self._stop.wait(backoff)
                backoff = min(2 * backoff, 1.0)
                continue
            self._port_down = False
            now = self.clock()
            for line in splitter.feed(data):
                try:
                    self.feed_line(line, now)
                except Exception as exc:
                    self._reject(exc)
        if port is not None:
            with contextlib.suppress(Exception):
                port.close()


def describe(solution: Solution | None) -> str:
    """One line for a person watching the monitor."""
    if solution is None:
        return "no navigation"
    s, a = solution
    return (f"x {s.x:9.3f} m  y {s.y:9.3f} m  heading {math.degrees(s.theta):7.2f} deg  "
            f"u {s.u:6.3f}  v {s.v:6.3f} m/s  r {math.degrees(s.r):7.2f} deg/s  "
            f"u' {a.u_dot:6.3f}  v' {a.v_dot:6.3f}  r' {math.degrees(a.r_dot):7.2f}")
