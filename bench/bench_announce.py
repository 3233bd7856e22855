"""A huge announcement to a small fleet: does any boat miss its ticks, or grow?

A router, the virtual leader L1, three vessels F1-F3 in a column and a supervisor, each a `swarm`
process as on boats. Once the column flies, this bench
1. puts one announcement of a formation file of `--vessels` vessels (570 by default, about 56 KB)
   on the formation key, as any peer could without a site, and
2. asks the supervisor to apply the same file, as a client that skips the local check would
   (`swarm.roles.versions.ask_apply`),
and watches, over the span after each: every vessel's largest gap between two of its states (the
node puts one each tick: a gap of more than two periods is a late tick), its resident memory
(largest growth over the span), what it said of the version, and when the supervisor answered.

    python bench/bench_announce.py [--vessels N] [--watch S] [--json OUT]

Figures, never verdicts: they depend on the machine and what else runs on it.
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SMALL = """fleet = "ann"
rate_hz = 20.0
[[leaders]]
id = "L1"
trajectory = "line"
speed_mps = 0.5
start = { x_m = 0.0, y_m = 0.0, heading_deg = 0.0 }
"""


def column(count: int) -> str:
    """The fleet's file with `count` vessels, each 3 m behind the one before."""
    text = SMALL
    for k in range(1, count + 1):
        leader = "L1" if k == 1 else f"F{k - 1}"
        text += (f'[[vessels]]\nid = "F{k}"\n'
                 f'follow = {{ scheme = "l-psi", leader = "{leader}", l_m = 3.0, psi_deg = 180.0 }}\n')
    return text


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def run(vessels: int, watch_s: float) -> dict[str, Any]:
    import zenoh

    from swarm.roles.versions import ask_apply
    from swarm.runtime.processes import free_port
    from swarm.runtime.session import SessionOptions
    from swarm.wire import codec, keys

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    tmp = Path(tempfile.mkdtemp(prefix="announce-"))
    small, big = tmp / "ann.toml", tmp / "big.toml"
    small.write_text(column(3), encoding="utf-8")
    big_text = column(vessels)
    big.write_text(big_text, encoding="utf-8")
    swarm = [sys.executable, "-m", "swarm"]
    link = ["--connect", endpoint]
    quiet = {"cwd": ROOT, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = {"router": subprocess.Popen([*swarm, "router", "--listen", endpoint], **quiet)}  # type: ignore[call-overload]
    time.sleep(0.5)  # a bench, not a test: the router listening before the others connect
    procs["supervisor"] = subprocess.Popen([*swarm, "supervisor", "--formation", str(small), *link], **quiet)
    procs["L1"] = subprocess.Popen([*swarm, "leader", "run", "--formation", str(small), "--id", "L1", *link], **quiet)
    for k in (1, 2, 3):
        procs[f"F{k}"] = subprocess.Popen([*swarm, "vessel", "run", "--formation", str(small), "--id", f"F{k}",
                                           "--auto-start", *link], **quiet)
    session = SessionOptions(listen=(), connect=(endpoint,)).open()
    arrivals: dict[str, list[float]] = {f"F{k}": [] for k in (1, 2, 3)}
    modes: dict[str, str] = {}
    said: list[tuple[float, str, str]] = []

    def on_state(sample: zenoh.Sample) -> None:
        vid = keys.id_from_key(str(sample.key_expr))
        if vid in arrivals:
            arrivals[vid].append(time.monotonic())
            modes[vid] = codec.decode(sample.payload.to_bytes(), "S").mode  # type: ignore[union-attr]

    def on_alert(sample: zenoh.Sample) -> None:
        a = codec.decode(sample.payload.to_bytes(), "A")
        if a.code.startswith("formation"):  # type: ignore[union-attr]
            said.append((time.monotonic(), a.id, a.text))  # type: ignore[union-attr]

    subs = [session.declare_subscriber(keys.all_states("ann"), on_state),
            session.declare_subscriber(keys.all_alerts("ann"), on_alert)]
    pause = threading.Event()
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and not (len(modes) == 3 and set(modes.values()) == {"formation"}):
            pause.wait(0.1)
        pause.wait(3.0)

        def watch(start: float) -> dict[str, Any]:
            base = {v: rss_kb(procs[v].pid) for v in arrivals}
            peak = dict(base)
            while time.monotonic() < start + watch_s:
                for v in arrivals:
                    peak[v] = max(peak[v], rss_kb(procs[v].pid))
                pause.wait(0.1)
            out = {}
            for v, times in arrivals.items():
                span = [t for t in times if start - 1.0 <= t <= start + watch_s]
                gaps = [b - a for a, b in itertools.pairwise(span)]
                out[v] = {"largest_state_gap_s": round(max(gaps, default=float("nan")), 4),
                          "rss_growth_mb": round((peak[v] - base[v]) / 1024.0, 1), "mode": modes.get(v)}
            return out

        start = time.monotonic()
        session.put(keys.formation("ann"), codec.encode(codec.FormationMessage("ann", big_text, 1, time.time() + 10.0,
                                                                               ())))
        announced = watch(start)
        heard = [(round(t - start, 2), who, text[:160]) for t, who, text in said if t >= start]
        said.clear()
        start = time.monotonic()
        asked: dict[str, Any] = {}

        def ask() -> None:
            answer = ask_apply(session, "ann", big_text, 10.0)
            asked.update(answer=answer, after_s=round(time.monotonic() - start, 2))

        asker = threading.Thread(target=ask)
        asker.start()
        applied = watch(start)
        asker.join(timeout=120.0)
        answer = asked.get("answer") or {}
        return {"bench": "announce", "vessels_in_file": vessels, "file_bytes": len(big_text.encode()),
                "period_s": 0.05, "announced": announced, "said_of_the_announcement": heard,
                "applied": applied, "supervisor_answered_after_s": asked.get("after_s"),
                "supervisor_accepted": answer.get("accepted"),
                "supervisor_findings": [str(x)[:160] for x in answer.get("findings", [])]}
    finally:
        for sub in subs:
            sub.undeclare()
        session.close()
        for p in reversed(list(procs.values())):
            p.terminate()
            try:
                p.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                p.kill()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vessels", type=int, default=570,
                        help="vessels in the file (default 570: about 56 KB, under the limit of an announcement)")
    parser.add_argument("--watch", type=float, default=20.0, help="seconds watched after each (default 20)")
    parser.add_argument("--json", metavar="OUT")
    args = parser.parse_args()
    text = json.dumps(run(args.vessels, args.watch), indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
