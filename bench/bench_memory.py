"""Resident memory of a swarm process against the size of its mesh; prints JSON.

Target (issue 17): resident memory per vessel process <= 60 MB. A peer keeps one link to every other
peer, so a process's memory grows with the fleet. This starts one listening peer and N peers that
connect to it (they mesh by gossip), each publishing a 300-byte sample at 20 Hz and subscribing to
all of them, and reads VmRSS of the N peers near the end. Each run is made twice in the same session:
with zenoh's own link buffers (64 KiB batches and read buffers, shared memory on: the baseline) and
with `swarm.runtime.session`'s (LEAN_LINKS). Also the memory of a fresh interpreter that has imported what
`swarm vessel run` imports. Run: python bench/bench_memory.py [--peers 30] [--seconds 25]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

ZENOH_DEFAULTS = {"transport/link/tx/batch_size": 65535, "transport/link/rx/buffer_size": 65535,
                  "transport/shared_memory/enabled": True}


def status(pid: int | str) -> dict[str, float]:
    """VmRSS, RssAnon, RssFile [MB] and Threads of a process."""
    out: dict[str, float] = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "RssAnon", "RssFile"):
            out[key] = int(value.split()[0]) / 1024.0
        elif key == "Threads":
            out[key] = float(value)
    return out


def peer(port: int, extra: dict[str, object], seconds: float, listen: bool) -> None:
    from swarm.runtime.session import SessionOptions

    opts = SessionOptions(listen=(f"tcp/127.0.0.1:{port}",) if listen else None,
                          connect=() if listen else (f"tcp/127.0.0.1:{port}",), extra=extra)
    session = opts.open()
    try:
        session.declare_subscriber("bench/memory/**", lambda sample: None)
        pub = session.declare_publisher(f"bench/memory/{os.getpid()}")
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pub.put(b"x" * 300)
            time.sleep(0.05)
    finally:
        session.close()


def mesh(peers: int, extra: dict[str, object], seconds: float) -> dict[str, object]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "RUST_LOG": "off"}  # zenoh logs a start-up race of declarations at error level

    def spawn(listen: bool, secs: float) -> subprocess.Popen[bytes]:
        return subprocess.Popen([sys.executable, __file__, "--peer", str(port), "--extra", json.dumps(extra),
                                 "--seconds", str(secs), *(["--listen"] if listen else [])], env=env,
                                stdout=subprocess.DEVNULL)

    hub = spawn(True, seconds + 5)
    time.sleep(1.0)
    procs = [spawn(False, seconds) for _ in range(peers)]
    time.sleep(seconds - 4)
    seen = [status(p.pid) for p in procs if p.poll() is None]
    for p in [*procs, hub]:
        p.wait(timeout=60)
    rss = sorted(x["VmRSS"] for x in seen)
    anon = sorted(x["RssAnon"] for x in seen)
    return {"peers": peers, "measured": len(seen), "rss_mb_median": rss[len(rss) // 2], "rss_mb_max": rss[-1],
            "anon_mb_median": anon[len(anon) // 2]}


def import_rss() -> dict[str, float]:
    code = ("import swarm.cli, swarm.commands.nodes\n"
            "print(open('/proc/self/status').read())")
    text = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    out = {}
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "RssAnon", "RssFile"):
            out[key + "_mb"] = int(value.split()[0]) / 1024.0
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--peers", type=int, default=30)
    parser.add_argument("--seconds", type=float, default=25.0)
    parser.add_argument("--peer", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--extra", default="{}", help=argparse.SUPPRESS)
    parser.add_argument("--listen", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.peer is not None:
        peer(args.peer, json.loads(args.extra), args.seconds, args.listen)
        return
    if args.seconds < 8:
        raise SystemExit("--seconds must be at least 8 (the peers need a few seconds to mesh)")
    report = {"benchmark": "process-memory",
              "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
              "machine": {"python": platform.python_version(), "processor": platform.machine(),
                          "cpus": os.cpu_count()},
              "target_vessel_rss_mb": 60,
              "vessel_import": import_rss(),
              "mesh_zenoh_buffers": mesh(args.peers, ZENOH_DEFAULTS, args.seconds),
              "mesh_lean_links": mesh(args.peers, {}, args.seconds)}
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
