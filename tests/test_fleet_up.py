"""`swarm fleet up` on the paper's straight line: the follower's error, read from its telemetry in
real time, settles under 0.15 m rms; Ctrl-C (SIGINT) leaves no process behind."""

from __future__ import annotations

import math
import signal
import subprocess
import sys

import pytest

from swarm import codec, keys
from swarm.processes import free_port
from swarm.session import SessionOptions
from tests.zenoh_helpers import ROOT, wait_until

EXAMPLE = ROOT / "formation_config" / "examples" / "paper-straight.toml"


def _children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    return [int(x) for x in out.stdout.split()]


@pytest.mark.slow
def test_fleet_up_holds_the_straight_line_and_tears_down():
    port = free_port()
    launcher = subprocess.Popen([sys.executable, "-m", "swarm", "fleet", "up", str(EXAMPLE), "--port",
                                 str(port), "--side-force-n", "2.0", "--duration", "120"],
                                cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
    samples: list[codec.Telemetry] = []
    children: list[int] = []
    try:
        with SessionOptions(connect=(f"tcp/127.0.0.1:{port}",)).open() as session:
            def on_telemetry(sample) -> None:
                samples.append(codec.decode(sample.payload.to_bytes(), "T", "F1"))

            sub = session.declare_subscriber(keys.telemetry("paper-straight", "F1"), on_telemetry)
            assert wait_until(lambda: any(s.mode == "formation" for s in samples), 60.0, 0.2)
            children = _children_of(launcher.pid)
            entry = next(s.t for s in samples if s.mode == "formation")
            assert wait_until(lambda: samples[-1].t > entry + 35.0, 60.0, 0.2)
            sub.undeclare()
        window = [s.error_m for s in samples if s.t > entry + 20.0 and math.isfinite(s.error_m)]
        assert len(window) > 50  # 15 s of telemetry at the default 5 Hz (75)
        rms = math.sqrt(sum(e * e for e in window) / len(window))
        assert rms <= 0.15, rms
        assert all(s.mode == "formation" for s in samples if s.t > entry + 20.0), \
            sorted({(s.mode, s.reason) for s in samples if s.t > entry + 20.0})  # what left formation, and why
    finally:
        launcher.send_signal(signal.SIGINT)
        launcher.wait(timeout=20)
    assert launcher.returncode == 0, launcher.stderr.read().decode()
    assert len(children) == 5  # router, supervisor, L1, L2, F1
    for pid in children:
        assert subprocess.run(["ps", "-p", str(pid)], capture_output=True).returncode != 0, pid
