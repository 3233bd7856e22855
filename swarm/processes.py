"""Process plumbing shared by the fleet's programs and their launchers.

- `serve`: one node in this process, with its Zenoh session, until SIGINT/SIGTERM;
- `Child` and `terminate`: processes started by a launcher (`swarm fleet up`, `swarm sim run
  --engine processes`), always spawned as new programs (never forked after Zenoh is open), each in
  its own session, and ended by pid only: SIGTERM, then SIGKILL after a grace period;
- `free_port`, `free_udp_port`, `wait_for_port`: loopback ports for a router and for NMEA.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol

import zenoh

from swarm.session import SessionOptions


class Runner(Protocol):
    def start(self) -> None: ...

    def run(self, stop: threading.Event) -> None: ...


def serve(options: SessionOptions, make: Callable[[zenoh.Session], Runner],
          stop: threading.Event | None = None) -> int:
    """Open a session, start the runner, run it until SIGINT/SIGTERM, always close the session."""
    stop = stop or threading.Event()

    def handle(signum: int, frame: Any) -> None:
        stop.set()

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, handle)
    session = options.open()
    try:
        runner = make(session)
        runner.start()
        runner.run(stop)
    finally:
        session.close()
        for sig, old in previous.items():
            signal.signal(sig, old)
    return 0


@dataclass
class Child:
    """One process of a launcher: its name, its command line and, once started, the process.

    Started without a log folder it shares the launcher's stdout and stderr; with one, both go to
    `<log_dir>/<name>.log`."""

    name: str
    argv: list[str]
    process: subprocess.Popen[bytes] | None = None
    log: IO[bytes] | None = None

    def start(self, log_dir: Path | None = None) -> None:
        if log_dir is not None:
            self.log = (log_dir / f"{self.name}.log").open("wb")
        self.process = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=self.log,
                                        stderr=None if self.log is None else subprocess.STDOUT,
                                        start_new_session=True)

    def exit_code(self) -> int | None:
        """The exit code once the process has ended; None before it starts and while it runs."""
        return None if self.process is None else self.process.poll()

    def tail(self, lines: int = 5) -> str:
        """The last lines of the log, joined by ' | ' ('' without a log)."""
        if self.log is None:
            return ""
        self.log.flush()
        text = Path(self.log.name).read_text(errors="replace").strip().splitlines()
        return " | ".join(text[-lines:])


def terminate(children: Sequence[Child], grace_s: float = 3.0) -> list[str]:
    """SIGTERM the given processes in reverse order of start, wait up to `grace_s` in all, then
    SIGKILL any still running, then close their logs; returns the names of those killed. Only these
    pids are touched."""
    for child in reversed(children):
        if child.process is not None and child.process.poll() is None:
            child.process.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    killed = []
    for child in reversed(children):
        if child.process is None:
            continue
        try:
            child.process.wait(timeout=max(0.05, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            child.process.kill()
            child.process.wait(timeout=5)
            killed.append(child.name)
    for child in children:
        if child.log is not None:
            child.log.close()
    return killed


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nobody is bound to now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def wait_for_port(port: int, timeout_s: float, host: str = "127.0.0.1") -> bool:
    """Whether something listens on `host`:`port` (default 127.0.0.1) within `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as s:
            s.settimeout(0.2)
            if s.connect_ex((host, port)) == 0:
                return True
        time.sleep(0.05)
    return False
