"""In-process Zenoh sessions for the tests: loopback only, multicast scouting off, free ports."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import zenoh

from swarm.runtime.processes import free_port
from swarm.runtime.session import SessionOptions

ROOT = Path(__file__).resolve().parents[1]


class Hub:
    """One listening session on a free loopback port; every other session connects to it."""

    def __init__(self) -> None:
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.sessions: list[zenoh.Session] = []
        self.hub = self.open(listen=(self.endpoint,), connect=())

    def open(self, listen: tuple[str, ...] = ("tcp/127.0.0.1:0",),
             connect: tuple[str, ...] | None = None) -> zenoh.Session:
        opts = SessionOptions(listen=listen, connect=(self.endpoint,) if connect is None else connect)
        session = opts.open()
        self.sessions.append(session)
        return session

    def close(self) -> None:
        for s in reversed(self.sessions):
            with contextlib.suppress(Exception):
                s.close()


@contextlib.contextmanager
def hub() -> Iterator[Hub]:
    h = Hub()
    try:
        yield h
    finally:
        h.close()


def wait_until(predicate: Callable[[], bool], timeout_s: float, step_s: float = 0.02) -> bool:
    """Poll `predicate` until it holds or `timeout_s` passes (bounded; no fixed sleeps)."""
    deadline = time.monotonic() + timeout_s
    event = threading.Event()
    while time.monotonic() < deadline:
        if predicate():
            return True
        event.wait(step_s)
    return predicate()


def spawn_swarm(*args: str) -> subprocess.Popen[bytes]:
    """Start `python -m swarm ARGS` as a new process (spawned, never forked after zenoh opened)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "swarm", *args], cwd=ROOT, env=env,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def stop_process(p: subprocess.Popen[bytes], timeout_s: float = 5.0) -> None:
    if p.poll() is None:
        p.terminate()
        try:
            p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=5)


def assert_series_equal(npz: Path, reference: object) -> None:
    """Every channel of every vessel of a processes run's `series.npz` equals the in-process
    engine's `reference` (a RunResult) to the bit, NaNs where it has NaNs."""
    import numpy as np

    from sim_harness.engine import CHANNELS

    data = np.load(npz)
    series = reference.series  # type: ignore[attr-defined]
    for vid in series:
        for channel in CHANNELS:
            assert np.array_equal(data[f"{vid}/{channel}"], series[vid][channel], equal_nan=True), (vid, channel)
