"""A flood between processes: a flooder process puts as fast as it can on L1's state key (copies
of L1's states, a forged stream 3 m aside under another epoch, garbage) while F1 follows L1 on
zenoh. What holds on any machine: F1 tells of the flood (`input.flood`, naming the key), never
takes the forged stream, and flies its slot once the flood is over. How close it flew during the
flood is a figure of `bench/bench_flood.py` (docs/performance.md), not a verdict.
"""

from __future__ import annotations

import subprocess
import sys
import threading

import pytest

from formation_config.fileformat import formation_from_mapping
from swarm.roles.leader import LeaderNode
from swarm.wire import codec, keys
from tests.test_swarm_nodes import CHAIN, Running, node
from tests.zenoh_helpers import ROOT, hub, wait_until
from vessel.control.modes import Mode


@pytest.mark.slow
def test_a_flood_on_a_leaders_key_from_another_process_is_told_and_the_forged_stream_never_taken():
    formation = formation_from_mapping({**CHAIN, "vessels": CHAIN["vessels"][:1]}, "one.toml")
    with hub() as h:
        run = Running()
        flood_told = threading.Event()
        watcher = h.open()
        sub = watcher.declare_subscriber(keys.alert("chain", "F1"), lambda s: flood_told.set() if (
            (a := codec.decode(s.payload.to_bytes(), "A")).code == "input.flood"  # type: ignore[union-attr]
            and keys.state("chain", "L1") in a.text) else None)  # type: ignore[union-attr]
        flooder = None
        try:
            leader = LeaderNode(h.open(), formation, "L1")
            run.add(leader)
            f1 = node(h.open(), formation, "F1")
            run.add(f1)
            assert wait_until(lambda: f1.last is not None and f1.last.mode is Mode.FORMATION, 60.0)
            flooder = subprocess.Popen([sys.executable, str(ROOT / "bench" / "bench_flood.py"), "--flood",
                                        h.endpoint, keys.state("chain", "L1"), "3"], cwd=ROOT,
                                       stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            assert flood_told.wait(60.0), "no input.flood from F1"
            out, err = flooder.communicate(timeout=120.0)
            assert flooder.returncode == 0 and int(out) > 0, err.decode()[-500:]
            slot = f1.slots["L1"]
            assert slot.gate.anchor is not None
            assert slot.gate.anchor.epoch == leader.session_epoch  # never the forged one
            assert slot.gate.foreign > 0  # it was there, and refused
            assert wait_until(lambda: f1.last is not None and f1.last.mode is Mode.FORMATION
                              and f1.last.tracking is not None
                              and abs(f1.last.tracking.y[1] - f1.last.tracking.y_d[1]) < 0.1, 60.0)
            assert not run.errors
        finally:
            if flooder is not None and flooder.poll() is None:
                flooder.kill()
                flooder.wait(timeout=10)
            sub.undeclare()
            run.close()
