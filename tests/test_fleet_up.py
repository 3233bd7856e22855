"""`swarm fleet up` on the paper's straight line, in real time: F1 reaches formation, its telemetry
flows, every telemetry sample in formation has its leaders fresh by their own send times, and
Ctrl-C (SIGINT) leaves no process behind. How well F1 holds the line in real time depends on the CPU
the machine has left: `bench/bench_realtime_quality.py` measures it (fleet_up); the control itself
is held to the in-process engine by the lockstep tests."""

from __future__ import annotations

import math
import signal
import subprocess
import sys

import pytest

from swarm.runtime.processes import free_port
from swarm.runtime.session import SessionOptions
from swarm.wire import codec, keys
from tests.zenoh_helpers import ROOT, wait_until

EXAMPLE = ROOT / "formation_config" / "examples" / "paper-straight.toml"
STALE_AFTER_S = 3 * 0.05  # the default bound: three periods at 20 Hz, no link latency in the file
AGE_SLACK_S = 0.01  # the node decides on staleness just before it measures the ages of its tick


def _children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    return [int(x) for x in out.stdout.split()]


@pytest.mark.slow
def test_fleet_up_reaches_formation_with_fresh_leaders_and_tears_down():
    port = free_port()
    launcher = subprocess.Popen([sys.executable, "-m", "swarm", "fleet", "up", str(EXAMPLE), "--port",
                                 str(port), "--side-force-n", "2.0", "--duration", "300"],
                                cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
    samples: list[codec.Telemetry] = []
    children: list[int] = []
    try:
        with SessionOptions(connect=(f"tcp/127.0.0.1:{port}",)).open() as session:
            def on_telemetry(sample) -> None:
                samples.append(codec.decode(sample.payload.to_bytes(), "T", "F1"))

            sub = session.declare_subscriber(keys.telemetry("paper-straight", "F1"), on_telemetry)
            assert wait_until(lambda: any(s.mode == "formation" for s in samples), 120.0, 0.2), \
                sorted({(s.mode, s.reason) for s in samples})
            children = _children_of(launcher.pid)
            entry = next(s.t for s in samples if s.mode == "formation")
            assert wait_until(lambda: samples[-1].t > entry + 5.0, 120.0, 0.2)  # 5 s of telemetry past the entry
            sub.undeclare()
        flying = [s for s in samples if s.mode == "formation"]
        assert len(flying) >= 10  # telemetry flows at its 5 Hz through the router
        assert all(math.isfinite(s.error_m) and math.isfinite(s.n_rps) for s in flying)
        for s in flying:  # formation is flown only on fresh leaders: their ages by the senders' clocks
            assert sorted(s.leader_ages_s) == ["L1", "L2"], s.leader_ages_s
            assert all(0.0 <= age <= STALE_AFTER_S + AGE_SLACK_S for age in s.leader_ages_s.values()), s
        assert [s.seq for s in samples] == sorted({s.seq for s in samples})  # in order, none twice
    finally:
        launcher.send_signal(signal.SIGINT)
        launcher.wait(timeout=60)
    assert launcher.returncode == 0, launcher.stderr.read().decode()
    assert len(children) == 5  # router, supervisor, L1, L2, F1
    for pid in children:
        assert subprocess.run(["ps", "-p", str(pid)], capture_output=True).returncode != 0, pid
