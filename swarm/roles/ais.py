"""AIS over UDP: a receiver's NMEA sentences (an AIS transponder or a shore feed that forwards
AIVDM, one or more sentences a datagram) read on a thread of their own into contacts
(`swarm.core.contacts`). A sentence that cannot be read is counted and told, at most once every
`TELL_EVERY_S` with the count since, through `alert`; nothing a datagram holds stops the reader."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable

from swarm.core.contacts import AisContacts, Contact

TELL_EVERY_S = 10.0
MAX_DATAGRAM = 65535


class AisReceiver:
    """Listen on `host`:`port` (UDP) for AIS sentences; `contacts()` the fresh ones."""

    def __init__(self, host: str, port: int, origin: tuple[float, float, float],
                 alert: Callable[[str, str, str], None] = lambda level, code, text: None,
                 clock: Callable[[], float] = time.time) -> None:
        self.book = AisContacts(origin)
        self.alert, self.clock = alert, clock
        self._lock = threading.Lock()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, port))
        self._sock.settimeout(0.2)
        self.port = self._sock.getsockname()[1]
        self._stop = threading.Event()
        self._told = (0, -float("inf"))  # malformed count and time of the last alert
        self.received = threading.Event()  # set whenever a datagram has been read (tests wait on it)
        self._thread = threading.Thread(target=self._run, name="ais-receiver", daemon=True)
        self._thread.start()

    def contacts(self) -> list[Contact]:
        with self._lock:
            return self.book.fresh(self.clock())

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, _ = self._sock.recvfrom(MAX_DATAGRAM)
            except TimeoutError:
                continue
            except OSError:
                return  # closed
            with self._lock:
                self.book.feed(data, self.clock())
                bad, why = self.book.malformed, self.book.last_problem
            count, at = self._told
            now = time.monotonic()
            if bad > count and now - at >= TELL_EVERY_S:
                self.alert("warning", "ais.malformed", f"{bad - count} AIS sentence(s) not read on UDP port "
                           f"{self.port} (the last: {why})")
                self._told = (bad, now)
            self.received.set()

    def close(self) -> None:
        self._stop.set()
        self._sock.close()
        self._thread.join(timeout=2.0)
