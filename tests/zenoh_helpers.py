"""In-process Zenoh sessions for the tests (the test kit's, `swarm.testing`): loopback only,
multicast scouting off, free ports; and the project's spawned processes."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

from swarm.testing import ZenohHub
from swarm.testing import wait_until as wait_until  # the tests wait with the kit's bounded poll

ROOT = Path(__file__).resolve().parents[1]


class Hub(ZenohHub):
    """The kit's hub (`swarm.testing.ZenohHub`), with the port it listens on."""

    @property
    def port(self) -> int:
        return int(self.endpoint.rsplit(":", 1)[1])


@contextlib.contextmanager
def hub() -> Iterator[Hub]:
    h = Hub()
    try:
        yield h
    finally:
        h.close()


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
