"""Process plumbing shared by the fleet's programs and their launchers.

- `serve`: one node in this process, with its Zenoh session, until SIGINT, SIGTERM or SIGHUP, or
  until the launcher that started it is gone (`Lifeline`);
- `Child` and `terminate`: processes started by a launcher (`swarm fleet up`, `swarm sim run
  --engine processes`), always spawned as new programs (never forked after Zenoh is open), each in
  its own session, and ended by pid only: SIGTERM, then SIGKILL after a grace period;
- `STOP_SIGNALS`: the signals on which a launcher or a node stops cleanly;
- `free_port`, `free_udp_port`, `wait_for_port`, `port_is_free`: loopback ports for a router and
  for NMEA. Where several programs hand out ports at once (the test suite's parallel workers),
  `PORT_SHARE_ENV` gives each its own share of them (`_free`).

A launcher that is killed outright (SIGKILL, a crash, the OOM killer) cannot stop its children,
so each child watches its launcher itself. How, and why so, is told in `Lifeline`.
"""

from __future__ import annotations

import contextlib
import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Protocol

import zenoh

from swarm.runtime.session import SessionOptions

# SIGHUP too: a launcher or node run from a terminal or an ssh session that goes away gets it.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
LIFELINE_ENV = "SWARM_LIFELINE_FD"
# A child whose launcher is gone stops cleanly at once; if that has not ended it after this many
# seconds (a close that hangs on a dead link, say), it exits hard, so that none outlives the
# launcher by more than about this.
ORPHAN_EXIT_S = 4.0


class Lifeline:
    """The read end of a pipe whose write end only the launcher holds: each child inherits the read
    end and a thread of the child blocks reading it. The launcher never writes, so the read returns
    only at end of file, which the kernel delivers the moment the last write end closes: when the
    launcher exits in any way, SIGKILL included. The child then stops as on SIGTERM.

    Why a pipe rather than the alternatives:
    - prctl(PR_SET_PDEATHSIG) is Linux only, must be set in the child between fork and exec (a
      `preexec_fn`, which is unsafe in a process with threads, as every launcher here is once zenoh
      runs), and fires when the *thread* that started the child ends, not the process: a launcher
      that starts children from a worker thread would kill them early;
    - polling os.getppid() wakes every child up all the time, notices only at the next poll, and
      misses a launcher that died before the child first looked;
    - the pipe costs one blocked thread, notices at once, works on every POSIX system and with any
      way of starting a program (subprocess, or multiprocessing's spawn, which itself tells a child
      of its parent's death through a pipe the same way), and cannot miss an early death: end of file
      stays readable.
    It holds only if no other process holds the write end. `os.pipe` makes both ends
    non-inheritable, and `Child.start` passes only the read end to the child (`pass_fds`, with every
    other descriptor closed), so neither the other children nor their children get the write end.
    """

    def __init__(self) -> None:
        self.read_fd, self._write_fd = os.pipe()

    def close(self) -> None:
        """The launcher is done with its children (all stopped): release both ends."""
        for fd in (self.read_fd, self._write_fd):
            with contextlib.suppress(OSError):
                os.close(fd)
        self.read_fd = self._write_fd = -1


def watch_lifeline(stop: threading.Event) -> bool:
    """In a child of a launcher (`$SWARM_LIFELINE_FD` set): set `stop` when the launcher is gone,
    and exit hard if the process is still there `ORPHAN_EXIT_S` later. Returns whether there is a
    lifeline to watch. The variable is taken out of the environment, so that programs this one
    starts do not read a descriptor number that means nothing to them."""
    text = os.environ.pop(LIFELINE_ENV, "")
    if not text.isdigit():
        return False
    fd = int(text)

    def wait() -> None:
        try:
            while os.read(fd, 64):
                pass  # nobody writes; only end of file (or an error) ends the read
        except OSError:
            pass
        print(f"swarm: the launcher of process {os.getpid()} is gone: stopping", file=sys.stderr, flush=True)
        stop.set()
        time.sleep(ORPHAN_EXIT_S)
        os._exit(3)

    threading.Thread(target=wait, name="lifeline", daemon=True).start()
    return True


class Runner(Protocol):
    def start(self) -> None: ...

    def run(self, stop: threading.Event) -> None: ...


def serve(options: SessionOptions, make: Callable[[zenoh.Session], Runner],
          stop: threading.Event | None = None) -> int:
    """Open a session, start the runner, run it until a stop signal (or the launcher's end, see
    `Lifeline`), always close the session."""
    stop = stop or threading.Event()

    def handle(signum: int, frame: Any) -> None:
        stop.set()

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in STOP_SIGNALS:
            previous[sig] = signal.signal(sig, handle)
        watch_lifeline(stop)
    session = options.open()
    closed = False
    try:
        runner = make(session)
        runner.start()
        runner.run(stop)
    finally:
        closed = close_session(session)
        for sig, old in previous.items():
            signal.signal(sig, old)
    if not closed:  # the half-closed session would hang the interpreter's exit: the work is done, so go
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)
    return 0


def close_session(session: zenoh.Session) -> bool:
    """Close `session`; False (said in one line on stderr) where zenoh gives up. Zenoh's close waits
    about 10 s for its links to wind down and then raises, which on a loaded machine happened to a
    world process with 40 vessels still sending; the run's results were written by then."""
    try:
        session.close()
    except zenoh.ZError as exc:
        print(f"swarm: process {os.getpid()}: the zenoh session did not close cleanly ({exc}); "
              "its work is done, it exits anyway", file=sys.stderr, flush=True)
        return False
    return True


@dataclass
class Child:
    """One process of a launcher: its name, its command line and, once started, the process.

    Started without a log folder it shares the launcher's stdout and stderr; with one, both go to
    `<log_dir>/<name>.log`. Given the launcher's `Lifeline`, it stops by itself when the launcher
    is gone."""

    name: str
    argv: list[str]
    process: subprocess.Popen[bytes] | None = None
    log: IO[bytes] | None = None
    env: dict[str, str] = field(default_factory=dict)  # set in its environment (over the launcher's)

    def start(self, log_dir: Path | None = None, lifeline: Lifeline | None = None, append: bool = False) -> None:
        """Start the process (again, for a restart: `append` keeps the log of the first one)."""
        if log_dir is not None:
            if self.log is not None:
                self.log.close()
            self.log = (log_dir / f"{self.name}.log").open("ab" if append else "wb")
        env: dict[str, str] | None = {**os.environ, **self.env} if self.env else None
        keep: tuple[int, ...] = ()
        if lifeline is not None:
            env, keep = {**(env or os.environ), LIFELINE_ENV: str(lifeline.read_fd)}, (lifeline.read_fd,)
        # A session of its own: a Ctrl-C at the terminal reaches the launcher only, which stops the
        # children in order (the router last).
        self.process = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=self.log,
                                        stderr=None if self.log is None else subprocess.STDOUT,
                                        start_new_session=True, env=env, pass_fds=keep)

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


def free_port(avoid: Collection[int] = ()) -> int:
    """A TCP port on 127.0.0.1 that nobody listens on now, and not one of `avoid` (ports already given
    out and not yet listened on: the system can hand the same free port out twice in a row)."""
    return _free(socket.SOCK_STREAM, avoid)


# "K/N": this process and its children take their free ports from share K of N, the ports p of
# SHARED_PORTS with p % N == K. A port handed out is free only until its user listens on it, and
# the system may hand it out again meanwhile; `avoid` covers that within one launcher, a share
# covers launchers running side by side (each worker of `pytest -n`, given its own K by
# tests/conftest.py), which cannot see each other's. A share's ports are drawn here, not by the
# system: its port 0 comes with a parity of its own (Linux gives bind() one parity and connect()
# the other), and SHARED_PORTS lies below the system's range for outgoing connections.
PORT_SHARE_ENV = "USV_SWARM_PORT_SHARE"
SHARED_PORTS = range(20000, 32000)


def port_share(text: str | None = None) -> tuple[int, int]:
    """(K, N) of `PORT_SHARE_ENV` (or of `text`); (0, 1), every port, when unset or not of that form."""
    text = os.environ.get(PORT_SHARE_ENV, "") if text is None else text
    k, _, n = text.partition("/")
    if not (k.isdigit() and n.isdigit()) or not 0 <= int(k) < int(n):
        return 0, 1
    return int(k), int(n)


def _free(kind: int, avoid: Collection[int]) -> int:
    k, n = port_share()
    for _ in range(1000):
        if n == 1:
            offer = 0  # the system's choice
        else:
            first = SHARED_PORTS.start + (k - SHARED_PORTS.start) % n
            offer = random.randrange(first, SHARED_PORTS.stop, n)
            if offer in avoid:
                continue
        with socket.socket(socket.AF_INET, kind) as sock:
            try:
                sock.bind(("127.0.0.1", offer))
            except OSError:
                continue  # taken
            port = int(sock.getsockname()[1])
        if port not in avoid:
            return port
    raise OSError(f"no free port on 127.0.0.1 but the {len(avoid)} already given out")


def port_is_free(port: int) -> bool:
    """Whether a server could listen on 127.0.0.1:`port` now (nobody listens there; a port in
    TIME_WAIT counts as free, as it does for a listener that sets SO_REUSEADDR)."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


def free_udp_port(avoid: Collection[int] = ()) -> int:
    """A UDP port on 127.0.0.1 that nobody is bound to now, and not one of `avoid` (see `free_port`)."""
    return _free(socket.SOCK_DGRAM, avoid)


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


def children_of(pid: int) -> set[int]:
    """The direct children of `pid` (Linux: every thread's `children` list in /proc)."""
    out: set[int] = set()
    for path in Path(f"/proc/{pid}/task").glob("*/children"):
        try:
            out |= {int(x) for x in path.read_text().split()}
        except OSError:
            continue  # the thread ended
    return out


def running(pid: int) -> bool:
    """Whether `pid` is a live process (a zombie waiting for its reaper counts as gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"
