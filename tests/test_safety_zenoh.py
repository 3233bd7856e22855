"""Safe whatever the transport, on Zenoh (loopback, scouting off, spawned processes): a 100 MiB put
on a leader's state key, and a late joiner offered a formation by an impostor.

The huge put is dropped by zenoh as it arrives (the session's largest message), so it neither
swells the follower nor reaches its decoder, and the follower flies on. Reading 300 MiB off a
socket still takes CPU time, which on a busy machine can hold the follower's leader state back
past its staleness bound for a moment: how long the follower spends out of formation is measured
by `bench/bench_realtime_quality.py` (huge_put), not asserted here."""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import pytest
import zenoh

from swarm.commands.nodes import fetch_formation
from swarm.roles.supervisor import Supervisor
from swarm.runtime.processes import free_port, wait_for_port
from swarm.wire import codec, keys
from tests.test_swarm_nodes import Running
from tests.zenoh_helpers import hub, spawn_swarm, stop_process, wait_until
from vessel.errors import InputError

ONE = ('fleet = "chain"\nrate_hz = 20.0\n[[leaders]]\nid = "L1"\ntrajectory = "line"\nspeed_mps = 0.5\n'
       'start = { x_m = 0.0, y_m = 0.0 }\n[[vessels]]\nid = "F1"\n'
       'follow = { scheme = "l-psi", leader = "L1", l_m = 3.0, psi_deg = 180.0 }\n')
# The same fleet with F1's control point 0.3 m ahead of its CG: inside the band where the paper's
# input-output model is singular (`swarm formation check`: singular.d-band).
SINGULAR = ONE.replace('id = "F1"\n', 'id = "F1"\nd_m = 0.3\n')
RSS_LIMIT_B = 100e6  # the acceptance bound on the follower's resident memory [bytes]
HUGE_B = 100 * 2**20  # 100 MiB


def rss_bytes(pid: int) -> int:
    """The resident set of process `pid` [bytes], from /proc (independent of the process itself)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise AssertionError(f"no VmRSS for {pid}")


@pytest.mark.slow
def test_a_100_mib_put_neither_swells_the_follower_nor_stops_it_flying(tmp_path):
    path = tmp_path / "one.toml"
    path.write_text(ONE)
    f1_port = free_port()
    with hub() as h:
        leader = spawn_swarm("leader", "run", "--formation", str(path), "--id", "L1", "--connect", h.endpoint)
        f1 = spawn_swarm("vessel", "run", "--formation", str(path), "--id", "F1", "--auto-start",
                         "--connect", h.endpoint, "--listen", f"tcp/127.0.0.1:{f1_port}")
        telemetry: list[codec.Telemetry] = []
        watcher = h.open()
        sub = watcher.declare_subscriber(keys.telemetry("chain", "F1"), lambda s: telemetry.append(
            codec.decode(s.payload.to_bytes(), "T", "F1")))
        try:
            assert wait_for_port(f1_port, 20.0)
            assert wait_until(lambda: telemetry and telemetry[-1].mode == "formation", 60.0, 0.1), \
                [t.mode for t in telemetry[-3:]]
            before = rss_bytes(f1.pid)
            # The intruder: a plain zenoh peer with zenoh's own defaults, straight onto F1's port.
            conf = zenoh.Config()
            for key, value in (("mode", "peer"), ("scouting/multicast/enabled", False),
                               ("listen/endpoints", []), ("connect/endpoints", [f"tcp/127.0.0.1:{f1_port}"])):
                conf.insert_json5(key, json.dumps(value))
            peak = [before]
            stop = threading.Event()

            def sample_rss() -> None:
                while not stop.is_set():
                    peak[0] = max(peak[0], rss_bytes(f1.pid))
                    stop.wait(0.005)

            sampler = threading.Thread(target=sample_rss, daemon=True)
            sampler.start()
            with zenoh.open(conf) as intruder:
                publisher = intruder.declare_publisher(keys.state("chain", "L1"),
                                                       congestion_control=zenoh.CongestionControl.BLOCK)
                assert wait_until(lambda: publisher.matching_status.matching, 10.0)
                marks = len(telemetry)
                for _ in range(3):
                    publisher.put(b"\x93" * HUGE_B)
                # Past the puts: F1 flies in formation again on L1's own states, while RSS is sampled.
                assert wait_until(lambda: len(telemetry) >= marks + 5 and telemetry[-1].mode == "formation"
                                  and telemetry[-1].leader_ages_s.get("L1", math.inf) <= 0.15, 60.0), \
                    sorted({(t.mode, t.reason) for t in telemetry[marks:]})
                publisher.undeclare()
            stop.set()
            sampler.join(timeout=5)
            after = telemetry[marks:]
            assert f1.poll() is None
            assert peak[0] < RSS_LIMIT_B, (before, peak[0])
            # Nothing of the puts reached F1's decoder: its count of refused messages did not move.
            was = telemetry[marks - 1].rejected
            assert after[-1].rejected == was, (was, after[-1].rejected)
            print(f"F1 resident memory: {before / 1e6:.1f} MB before, {peak[0] / 1e6:.1f} MB peak "
                  f"during 3 x 100 MiB puts")
        finally:
            sub.undeclare()
            stop_process(f1)
            stop_process(leader)


def test_a_late_joiner_refuses_a_singular_formation_from_an_impostor():
    from formation_config.fileformat import parse_formation

    with hub() as h:
        impostor = h.open()
        payload = codec.encode(codec.FormationMessage("chain", SINGULAR))
        queryable = impostor.declare_queryable(keys.formation("chain"),
                                               lambda q: q.reply(keys.formation("chain"), payload))
        try:
            with pytest.raises(InputError, match=r"singular\.d-band"):
                fetch_formation(h.open(), "chain", timeout_s=10.0)
            # With the real supervisor answering too, the two answers differ: neither is used.
            run = Running()
            try:
                run.add(Supervisor(h.open(), parse_formation(ONE, "one.toml"), ONE))
                late = h.open()
                def answers() -> int:
                    return len(list(late.get(keys.formation("chain"), timeout=1.0,
                                             consolidation=zenoh.ConsolidationMode.NONE)))

                assert wait_until(lambda: answers() == 2, 10.0)
                with pytest.raises(InputError, match="2 different formations"):
                    fetch_formation(late, "chain", timeout_s=5.0)
            finally:
                run.close()
        finally:
            queryable.undeclare()
