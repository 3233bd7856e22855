"""Benchmark of the swarm over Zenoh; prints JSON.

Targets (issue 17, issue 5 asked 1.2x): leader publish -> follower's decoded state, one way, across
processes on loopback, p50 and p99, within 1.1x of bare zenoh pub/sub with the same payload size in
the same run; one node tick (decode, control, encode) <= 200 us median.

A publisher process sends, interleaved at `--rate` Hz (each first in turn), a bare payload (send time
packed in raw bytes, padded to the VesselState size) on one key with zenoh's default publisher, the
same on a second key with an express publisher, and an encoded VesselState on a third, declared as a
node declares its state publisher (`swarm.runtime.session.state_publisher`, express); this process receives
all three, the bare ones with a plain callback, the state through the vessel node's own decode,
validate and store callback. Latency = receive wall time - send wall time (one clock, one machine).
`ratio_*` compare the state with the default bare publisher (the target), `ratio_to_express_*` with
the express one (the node's own work alone).
Run: python bench/bench_zenoh.py [--count N] [--rate HZ]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from formation_config.fileformat import formation_from_mapping  # noqa: E402
from formation_config.steady import start_pose  # noqa: E402
from swarm.core.boat import LocalHull  # noqa: E402
from swarm.roles.node import VesselNode  # noqa: E402
from swarm.runtime.processes import free_port  # noqa: E402
from swarm.runtime.session import SessionOptions, direct, state_publisher  # noqa: E402
from swarm.wire import codec, keys  # noqa: E402
from vessel.model.dynamics import BodyAcceleration, HullState  # noqa: E402

FLEET = "bench"
FORMATION = formation_from_mapping({
    "fleet": FLEET, "rate_hz": 20.0,
    "leaders": [{"id": "L1", "trajectory": "line", "speed_mps": 0.5, "start": {"x_m": 0.0, "y_m": 0.0}}],
    "vessels": [{"id": "F1", "follow": {"scheme": "l-psi", "leader": "L1", "l_m": 3.0, "psi_deg": 180.0}}],
}, "bench")


def state_payload(seq: int) -> bytes:
    """The leader of FORMATION at tick `seq` (0.5 m/s North from x = 0), stamped with the wall time."""
    return codec.encode(codec.VesselState("L1", seq, time.time(), HullState(seq * 0.025, 0.0, 0.0, 0.5, 0.0, 0.0),
                                          BodyAcceleration(0.0, 0.0, 0.0), "formation", codec.FLAG_VIRTUAL))


def publisher(endpoint: str, count: int, rate: float) -> None:
    size = len(state_payload(1))
    with SessionOptions(connect=(endpoint,)).open() as session:
        bare = session.declare_publisher(f"{FLEET}/bare")
        bare_express = session.declare_publisher(f"{FLEET}/bare-express", express=True)
        ours = state_publisher(session, keys.state(FLEET, "L1"))  # as a node declares it
        deadline = time.monotonic() + 10.0
        while not all(p.matching_status.matching for p in (bare, bare_express, ours)):
            if time.monotonic() > deadline:
                raise SystemExit("no subscriber matched")
            time.sleep(0.01)
        period = 1.0 / rate
        next_t = time.monotonic()
        for seq in range(1, count + 1):
            sends = [lambda: bare.put(struct.pack("<d", time.time()).ljust(size, b"\0")),
                     lambda: bare_express.put(struct.pack("<d", time.time()).ljust(size, b"\0")),
                     lambda seq=seq: ours.put(state_payload(seq))]
            first = seq % 3  # none always goes first
            for send in sends[first:] + sends[:first]:
                send()
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        time.sleep(0.5)
        for p in (bare, bare_express, ours):
            p.undeclare()


def pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def latency(count: int, rate: float) -> dict[str, object]:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    bare_ms: list[float] = []
    express_ms: list[float] = []
    ours_ms: list[float] = []
    done = threading.Event()
    with SessionOptions(listen=(endpoint,), connect=()).open() as session:
        node = VesselNode(session, FORMATION, "F1", LocalHull(FORMATION.vessel("F1").settings.params,
                                                              start_pose(FORMATION, "F1")))
        decode_and_store = node.zenoh_bus._on_state_for(node, "L1")  # the node's own subscriber callback
        slot = node.slots["L1"]

        def on_bare(sample) -> None:
            sent = struct.unpack_from("<d", sample.payload.to_bytes())[0]
            bare_ms.append((time.time() - sent) * 1e3)

        def on_express(sample) -> None:
            sent = struct.unpack_from("<d", sample.payload.to_bytes())[0]
            express_ms.append((time.time() - sent) * 1e3)

        def on_ours(sample) -> None:
            decode_and_store(sample)
            if slot.state is not None:
                ours_ms.append((time.time() - slot.state.t) * 1e3)
            if len(ours_ms) >= count:
                done.set()

        # Both on zenoh's own thread, as the node declares its leader subscriptions (swarm.runtime.session.direct).
        subs = [session.declare_subscriber(f"{FLEET}/bare", direct(on_bare)),
                session.declare_subscriber(f"{FLEET}/bare-express", direct(on_express)),
                session.declare_subscriber(keys.state(FLEET, "L1"), direct(on_ours))]
        proc = subprocess.Popen([sys.executable, __file__, "--publisher", endpoint, "--count", str(count),
                                 "--rate", str(rate)], cwd=ROOT)
        done.wait(timeout=count / rate + 30.0)
        proc.wait(timeout=30)
        for s in subs:
            s.undeclare()
    warm = 50  # the first samples include connection set-up
    b, e, o = bare_ms[warm:], express_ms[warm:], ours_ms[warm:]
    return {
        "samples": len(o), "rate_hz": rate, "payload_bytes": len(state_payload(1)),
        "bare_ms": {"p50": pct(b, 0.5), "p99": pct(b, 0.99)},
        "bare_express_ms": {"p50": pct(e, 0.5), "p99": pct(e, 0.99)},
        "ours_ms": {"p50": pct(o, 0.5), "p99": pct(o, 0.99)},
        "ratio_p50": pct(o, 0.5) / pct(b, 0.5), "ratio_p99": pct(o, 0.99) / pct(b, 0.99),
        # the node's own cost alone: against bare samples sent as its states are (express)
        "ratio_to_express_p50": pct(o, 0.5) / pct(e, 0.5), "ratio_to_express_p99": pct(o, 0.99) / pct(e, 0.99),
    }


def node_tick(repeat: int) -> dict[str, float]:
    port = free_port()
    with SessionOptions(listen=(f"tcp/127.0.0.1:{port}",), connect=()).open() as session:
        ticks = [0]
        node = VesselNode(session, FORMATION, "F1", LocalHull(FORMATION.vessel("F1").settings.params,
                                                              start_pose(FORMATION, "F1")), auto_start=True,
                          clock=lambda: ticks[0] * 0.05)  # simulated time: a tick per 50 ms
        node.start()
        on_state = node.zenoh_bus._on_state_for(node, "L1")

        class Sample:
            def __init__(self, data: bytes) -> None:
                self.payload = self
                self._data = data

            def to_bytes(self) -> bytes:
                return self._data

        times = []
        for k in range(repeat):
            sample = Sample(state_payload(k + 1))
            start = time.perf_counter()
            on_state(sample)  # decode and validate the leader's state
            node.tick()  # modes, control, encode, publish state and telemetry
            times.append((time.perf_counter() - start) * 1e6)
            node.hardware.advance(node.period)
            ticks[0] += 1
        modes = node.last.mode.value if node.last else None
        node.shutdown()
    steady = times[len(times) // 2:]
    return {"median_us": statistics.median(steady), "p99_us": pct(steady, 0.99), "final_mode": modes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=1500)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--publisher", metavar="ENDPOINT", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publisher:
        publisher(args.publisher, args.count, args.rate)
        return
    lat = latency(args.count, args.rate)
    tick = node_tick(2000)
    report = {
        "benchmark": "swarm-zenoh",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "processor": platform.machine(),
                    "cpus": os.cpu_count(), "system": platform.system()},
        "targets": {"ratio_p50": 1.1, "ratio_p99": 1.1, "node_tick_median_us": 200.0},
        "latency": lat, "node_tick": tick,
        "met": {"p50": lat["ratio_p50"] <= 1.1, "p99": lat["ratio_p99"] <= 1.1,  # type: ignore[operator]
                "tick": tick["median_us"] <= 200.0},  # type: ignore[operator]
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
