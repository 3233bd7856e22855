"""A servo switch card on a pseudo-terminal, so that a simulated boat runs through the same serial
code as a real one: frames -> pulse widths -> (n, alpha) by the inverse of eq 1-2.

The card's device is a symbolic link (`link`) to the pty's slave, as a udev rule gives a real card a
stable name. `close()` takes the card away (the link goes, the master closes: the driver's next
write fails); `reopen()` brings a new pty under the same link. `inject()` puts bytes on the line
towards the driver (noise, a stray reply). A Get Position on the switch channel is answered with
`switch_value`.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from vessel.hw.config import CardConfig
from vessel.hw.frames import FrameDecoder, GetPosition, MiniSsc, SetTarget, maestro_position_reply, minissc_pulse_us
from vessel.model.pulse import esc_speed_rps, servo_angle_rad


@dataclass(frozen=True, slots=True)
class Received:
    at: float  # monotonic seconds
    channel: int
    pulse_us: float


class PtyCard:
    def __init__(self, link: Path, card: CardConfig, max_rps: float, limit_rad: float,
                 on_pulse: Callable[[], None] | None = None) -> None:
        self.link = Path(link)
        self.card = card
        self.max_rps, self.limit_rad = max_rps, limit_rad
        self.on_pulse = on_pulse
        self.switch_value = 0
        self.answer = True  # False: Get Position goes unanswered (a card that hangs)
        self.received: list[Received] = []
        self.pulses: dict[int, float] = {}
        self.skipped = 0
        self.queries = 0
        self.listener_errors = 0
        self._lock = threading.Lock()
        self._master = -1
        self._slave = -1
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._decoder = FrameDecoder()
        self.opened = threading.Event()
        self.closed_at: float | None = None
        self.reopened_at: float | None = None

    # -- the line ------------------------------------------------------------------------------

    def start(self) -> None:
        self._open_pty()
        self._thread = threading.Thread(target=self._run, name="card-emulator", daemon=True)
        self._thread.start()

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        try:
            tty.setraw(master)
            tty.setraw(slave)  # until the driver configures it: no echo, no line editing
            tmp = self.link.with_name(self.link.name + ".new")
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
            os.symlink(os.ttyname(slave), tmp)
            os.replace(tmp, self.link)
        except BaseException:
            os.close(master)
            os.close(slave)
            raise
        with self._lock:
            self._master, self._slave = master, slave
            self._decoder = FrameDecoder()
        self.opened.set()

    def close(self) -> None:
        """Unplug: the link disappears and the line is gone."""
        with contextlib.suppress(FileNotFoundError):
            self.link.unlink()
        with self._lock:
            for fd in (self._master, self._slave):
                if fd >= 0:
                    with contextlib.suppress(OSError):
                        os.close(fd)
            self._master = self._slave = -1
        self.opened.clear()
        self.closed_at = time.monotonic()

    def reopen(self) -> None:
        """Plug a new pty in under the same link (unplugging the old one first, if it is still in)."""
        if self._master >= 0:
            self.close()
        self._open_pty()
        self.reopened_at = time.monotonic()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.close()

    def inject(self, data: bytes) -> None:
        with self._lock:
            if self._master >= 0:
                with contextlib.suppress(OSError):
                    os.write(self._master, data)

    # -- what the boat does with it --------------------------------------------------------------

    def command(self) -> tuple[float, float]:
        """(n [rev/s], alpha [rad]) from the newest pulses; neutral where none came yet."""
        with self._lock:
            motor = self.pulses.get(self.card.motor_channel)
            rudder = self.pulses.get(self.card.rudder_channel)
        n = 0.0 if motor is None else esc_speed_rps(motor, self.max_rps, self.card.calibration).value
        alpha = 0.0 if rudder is None else servo_angle_rad(rudder, self.limit_rad, self.card.calibration).value
        return n, alpha

    def frames_since(self, start: int = 0) -> list[Received]:
        with self._lock:
            return list(self.received[start:])

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                master = self._master
            if master < 0:
                self._stop.wait(0.01)
                continue
            try:
                ready, _, _ = select.select([master], [], [], 0.05)
                if not ready:
                    continue
                with self._lock:
                    if master != self._master:  # closed (and the number perhaps reused) meanwhile
                        continue
                    data = os.read(master, 1024)
            except (OSError, ValueError):  # closed under us, or no slave open yet
                self._stop.wait(0.01)
                continue
            now = time.monotonic()
            replies = b""
            changed = False
            with self._lock:
                for frame in self._decoder.feed(data):
                    if isinstance(frame, SetTarget):
                        self._store(now, frame.channel, frame.pulse_us)
                        changed = True
                    elif isinstance(frame, MiniSsc):
                        self._store(now, frame.channel, minissc_pulse_us(
                            frame.position, self.card.minissc_neutral_us, self.card.minissc_range_us))
                        changed = True
                    elif isinstance(frame, GetPosition) and self.answer:
                        self.queries += 1
                        value = (self.switch_value if frame.channel == self.card.switch.channel
                                 else round(4 * self.pulses.get(frame.channel, 0.0)))
                        replies += maestro_position_reply(value)
                self.skipped = self._decoder.skipped
                if replies and self._master >= 0:
                    with contextlib.suppress(OSError):
                        os.write(self._master, replies)
            if changed and self.on_pulse is not None:
                try:
                    self.on_pulse()
                except Exception:
                    self.listener_errors += 1

    def _store(self, now: float, channel: int, pulse_us: float) -> None:
        self.received.append(Received(now, channel, pulse_us))
        if len(self.received) > 100_000:
            del self.received[:50_000]
        self.pulses[channel] = pulse_us
