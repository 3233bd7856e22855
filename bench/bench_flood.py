"""A flood on a leader's state key, between processes: does the follower fly on?

The run: a router, the virtual leader L1 and its follower F1 (a vessel node on a simulated hull),
each a `swarm` process as on boats, and a flooder in a process of its own that puts as fast as it
can on L1's state key: copies of L1's own states (same epoch and
numbers: late ones to the sequence rule), a forged stream under another epoch that puts L1 3 m to
the side, and garbage, one third each. Measured from F1's telemetry over the flood, against the same span before it (the
baseline of the run) and after it: the flood's rate as put, F1's worst leader age, its modes, its
error and its count of dropped payloads.

With `--advice` the flooder puts forged traffic advisories on the fleet's traffic key instead, as
anyone can without a site: each message tells F1 to keep clear of L1 (a virtual leader, at its real
state 3 m ahead), of itself, and of a vessel the formation does not have.

    python bench/bench_flood.py [--seconds S] [--advice] [--json OUT]
    python bench/bench_flood.py --flood ENDPOINT KEY SECONDS [--advice]   (the flooder alone; prints its count)

The rates depend on the machine and what else runs on it: figures, never verdicts.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import zenoh  # noqa: E402

FORMATION_TEXT = """fleet = "flood"
rate_hz = 20.0
[[leaders]]
id = "L1"
trajectory = "line"
speed_mps = 0.5
start = { x_m = 0.0, y_m = 0.0, heading_deg = 0.0 }
[[vessels]]
id = "F1"
follow = { scheme = "l-psi", leader = "L1", l_m = 3.0, psi_deg = 180.0 }
"""


def flood(endpoint: str, key: str, seconds: float, advice: bool = False) -> int:
    """Put on `key` as fast as one Python thread can for `seconds`: a real state of it, copied;
    a forged stream of another epoch; garbage. With `advice`, forged advisories on the fleet's
    traffic key, each about the state on `key`. Returns how many were put."""
    from dataclasses import replace

    from swarm.runtime.session import SessionOptions
    from swarm.wire import codec

    session = SessionOptions(listen=(), connect=(endpoint,)).open()
    try:
        got = threading.Event()
        seen: list[bytes] = []

        def keep(sample: zenoh.Sample) -> None:
            if not seen:
                seen.append(sample.payload.to_bytes())
                got.set()

        sub = session.declare_subscriber(key, keep)
        if not got.wait(30.0):
            raise SystemExit(f"no state on {key} within 30 s")
        sub.undeclare()
        real = seen[0]
        msg = codec.decode(real, "S")
        assert isinstance(msg, codec.VesselState)
        pub = session.declare_publisher(key)
        aside = replace(msg.state, y=msg.state.y + 3.0)  # the forged stream: L1 3 m to the side
        if advice:
            return flood_advice(session, msg, seconds)
        start = time.monotonic()
        count, end, k = 0, start + seconds, 0
        while time.monotonic() < end:
            t = msg.t + time.monotonic() - start
            for _ in range(300):
                k += 1
                kind = k % 3
                pub.put(real if kind == 0 else codec.encode(replace(msg, seq=k, epoch=99, t=t, state=aside))
                        if kind == 1 else b"\x93\x01\x02")
            count += 300
        return count
    finally:
        session.close()


def flood_advice(session: zenoh.Session, msg: Any, seconds: float) -> int:
    """Forged advisories for F1 on the traffic key for `seconds`, about the leader state `msg`."""
    from swarm.wire import codec, keys
    from swarm.wire.messages import Advisory

    pub = session.declare_publisher(keys.traffic("flood"))
    start = time.monotonic()
    count, end, k = 0, start + seconds, 0
    while time.monotonic() < end:
        t = msg.t + time.monotonic() - start
        advisories = tuple(Advisory("F1", other, t, msg.state, 0.5, 1.0, msg.seq) for other in ("L1", "F1", "G7"))
        for _ in range(100):
            k += 1
            pub.put(codec.encode(codec.Traffic(k, t, advisories)))
        count += 100
    return count


def run(seconds: float, advice: bool = False) -> dict[str, Any]:
    """Router, L1 and F1 each a `swarm` process, as on boats; F1 watched through its telemetry."""
    import tempfile

    from swarm.runtime.processes import free_port
    from swarm.runtime.session import SessionOptions
    from swarm.wire import codec, keys

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    tmp = Path(tempfile.mkdtemp(prefix="flood-"))
    path = tmp / "flood.toml"
    path.write_text(FORMATION_TEXT, encoding="utf-8")
    swarm = [sys.executable, "-m", "swarm"]
    link = ["--connect", endpoint]
    procs = [subprocess.Popen([*swarm, "router", "--listen", endpoint], cwd=ROOT,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    time.sleep(0.5)  # a bench, not a test: the router listening before the others connect
    procs.append(subprocess.Popen([*swarm, "leader", "run", "--formation", str(path), "--id", "L1", *link],
                                  cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    procs.append(subprocess.Popen([*swarm, "vessel", "run", "--formation", str(path), "--id", "F1", "--auto-start",
                                   *link], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    session = SessionOptions(listen=(), connect=(endpoint,)).open()
    samples: list[codec.Telemetry] = []
    alerts: list[str] = []
    subs = [session.declare_subscriber(keys.telemetry("flood", "F1"), lambda s: samples.append(
                codec.decode(s.payload.to_bytes(), "T"))),  # type: ignore[arg-type]
            session.declare_subscriber(keys.alert("flood", "F1"), lambda s: alerts.append(
                codec.decode(s.payload.to_bytes(), "A").code))]  # type: ignore[union-attr]
    pause = threading.Event()
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and not (samples and samples[-1].mode == "formation"):
            pause.wait(0.05)
        entered = bool(samples) and samples[-1].mode == "formation"
        while time.monotonic() < deadline and not (math.isfinite(samples[-1].error_m) and samples[-1].error_m < 0.02):
            pause.wait(0.05)  # settled in formation

        def span(got: list[codec.Telemetry]) -> dict[str, Any]:
            ages = [a for x in got for a in x.leader_ages_s.values() if math.isfinite(a)]
            return {"telemetry": len(got), "worst_leader_age_s": max(ages, default=math.nan),
                    "modes": sorted({x.mode for x in got}), "reasons": sorted({x.reason for x in got if x.reason}),
                    "worst_error_m": max((x.error_m for x in got if math.isfinite(x.error_m)), default=math.nan),
                    "rejected": got[-1].rejected if got else None}

        mark = len(samples)
        pause.wait(seconds)
        before = span(samples[mark:])
        mark = len(samples)
        flooder = subprocess.Popen([sys.executable, __file__, "--flood", endpoint, keys.state("flood", "L1"),
                                    str(seconds), *(["--advice"] if advice else [])], cwd=ROOT,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        out, err = flooder.communicate(timeout=120.0)
        during = span(samples[mark:])
        put = int(out.decode().strip() or 0)
        mark = len(samples)
        pause.wait(seconds)
        after = span(samples[mark:])
        return {"bench": "flood", "advice": advice, "seconds": seconds, "entered_formation": entered,
                "flood_put_per_s": round(put / seconds), "before": before, "during": during, "after": after,
                "input_flood_alerts": alerts.count("input.flood"), "alerts": sorted(set(alerts)),
                "flooder_error": err.decode()[-300:] if flooder.returncode else ""}
    finally:
        for sub in subs:
            sub.undeclare()
        session.close()
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                p.kill()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--flood", nargs=3, metavar=("ENDPOINT", "KEY", "SECONDS"))
    parser.add_argument("--seconds", type=float, default=6.0)
    parser.add_argument("--advice", action="store_true", help="flood forged traffic advisories, not states")
    parser.add_argument("--json", metavar="OUT")
    args = parser.parse_args()
    if args.flood:
        print(flood(args.flood[0], args.flood[1], float(args.flood[2]), args.advice))
        return 0
    result = run(args.seconds, args.advice)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
