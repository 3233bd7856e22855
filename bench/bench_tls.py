"""Benchmark of a site's links: leader state latency over mutual TLS with access control against
plain TCP, in one run; prints JSON.

A site is made for a two-node formation (L1 leads F1) in a temporary folder. This process opens two
sessions that listen: F1 with its site config (mutual TLS, the site's rules, deny by default) and a
plain peer on TCP. A publisher process opens the matching two: L1 with its site config, connected
straight to F1's TLS endpoint, and a plain peer connected to the TCP one. It sends, interleaved at
`--rate` Hz, the VesselState a virtual leader puts (its hull, accelerations and smooth reference
along its path, wire version 6) stamped with the wall time, on each. Latency = receive wall time -
sender time, after decoding (one clock, one machine). The two meshes share no link.
Run: python bench/bench_tls.py [--count N] [--rate HZ]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_zenoh import FLEET, FORMATION, pct  # noqa: E402  (the same leader and follower)

from formation_config.instant import body_state  # noqa: E402
from formation_config.references import leader_reference, to_numbers  # noqa: E402
from swarm import site as sites  # noqa: E402
from swarm.runtime.processes import free_port  # noqa: E402
from swarm.runtime.session import SessionOptions, direct  # noqa: E402
from swarm.wire import codec, keys  # noqa: E402


def state_payload(seq: int) -> bytes:
    """L1's state at tick `seq`, as `swarm.roles.leader.LeaderNode` encodes it, stamped with the wall time."""
    leader = FORMATION.leaders[0]
    t = seq / FORMATION.rate_hz
    hull, accel = body_state(leader.trajectory, t)
    return codec.encode(codec.VesselState("L1", seq, time.time(), hull, accel, "formation", codec.FLAG_VIRTUAL,
                                          to_numbers(leader_reference(leader, t)), 1))


def publisher(tcp: str, tls: str, l1_config: str, count: int, rate: float) -> None:
    plain = SessionOptions(listen=(), connect=(tcp,)).open()
    secured = SessionOptions(config_file=l1_config, listen=(), connect=(tls,)).open()
    try:
        pubs = {"tcp": plain.declare_publisher(keys.state(FLEET, "L1")),
                "tls": secured.declare_publisher(keys.state(FLEET, "L1"))}
        deadline = time.monotonic() + 10.0
        while not all(p.matching_status.matching for p in pubs.values()):
            if time.monotonic() > deadline:
                raise SystemExit("no subscriber matched")
            time.sleep(0.01)
        period = 1.0 / rate
        next_t = time.monotonic()
        for seq in range(1, count + 1):
            order = ["tcp", "tls"] if seq % 2 else ["tls", "tcp"]  # neither always goes first
            for name in order:
                pubs[name].put(state_payload(seq))
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        time.sleep(0.5)
        for p in pubs.values():
            p.undeclare()
    finally:
        secured.close()
        plain.close()


def latency(count: int, rate: float) -> dict[str, object]:
    with tempfile.TemporaryDirectory() as tmp:
        draft = sites.plan(FORMATION)
        endpoints = {n.id: f"tls/127.0.0.1:{free_port()}" for n in draft.nodes.values() if n.endpoint}
        site = sites.write(sites.plan(FORMATION, endpoints), FORMATION, Path(tmp) / "site")
        tcp = f"tcp/127.0.0.1:{free_port()}"
        tls = str(site.nodes["F1"].endpoint)
        got: dict[str, list[float]] = {"tcp": [], "tls": []}
        done = threading.Event()
        plain = SessionOptions(listen=(tcp,), connect=()).open()
        secured = SessionOptions(config_file=str(site.config("F1")), connect=()).open()
        try:
            def on_state(name: str):  # type: ignore[no-untyped-def]
                def handle(sample) -> None:  # type: ignore[no-untyped-def]
                    try:
                        msg = codec.decode(sample.payload.to_bytes(), "S", "L1")
                    except codec.WireError:
                        return
                    got[name].append((time.time() - msg.t) * 1e3)
                    if min(len(v) for v in got.values()) >= count:
                        done.set()
                return handle

            subs = [plain.declare_subscriber(keys.state(FLEET, "L1"), direct(on_state("tcp"))),
                    secured.declare_subscriber(keys.state(FLEET, "L1"), direct(on_state("tls")))]
            proc = subprocess.Popen([sys.executable, __file__, "--publisher", tcp, tls, str(site.config("L1")),
                                     "--count", str(count), "--rate", str(rate)], cwd=ROOT)
            done.wait(timeout=count / rate + 30.0)
            proc.wait(timeout=30)
            for s in subs:
                s.undeclare()
        finally:
            secured.close()
            plain.close()
    warm = 50  # the first samples include connection set-up
    t, s = got["tcp"][warm:], got["tls"][warm:]
    return {
        "samples": {"tcp": len(t), "tls": len(s)}, "rate_hz": rate, "payload_bytes": len(state_payload(1)),
        "tcp_ms": {"p50": pct(t, 0.5), "p99": pct(t, 0.99)},
        "mtls_acl_ms": {"p50": pct(s, 0.5), "p99": pct(s, 0.99)},
        "ratio_p50": pct(s, 0.5) / pct(t, 0.5), "ratio_p99": pct(s, 0.99) / pct(t, 0.99),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=1500)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--publisher", nargs=3, metavar=("TCP", "TLS", "L1_CONFIG"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publisher:
        publisher(*args.publisher, args.count, args.rate)
        return
    report = {
        "benchmark": "swarm-tls",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "processor": platform.machine(),
                    "cpus": os.cpu_count(), "system": platform.system()},
        "latency": latency(args.count, args.rate),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
