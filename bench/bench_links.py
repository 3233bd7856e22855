"""Formation flying over links that misbehave: paper-straight in real time, as processes, with the
follower (or one leader) behind the user-space link emulator (`sim_harness.linkemu`).

    .venv/bin/python bench/bench_links.py [--duration 120] [--only NAME] > links.json

Cases (each a whole `swarm sim run` in real time, so a run takes its duration in wall time):
- clean: no emulator (the reference, measured in the same run);
- lossy / lossy-uncompensated: the links of L1 and L2 (so every leader state to F1) through
  delay=100ms,jitter=50ms,loss=20% (zenoh over UDP: a fifth of the states are lost), aged from the
  sender time (the default) and from arrival;
- lossy-tcp: the same link carrying zenoh over TCP, where a loss is a 200 ms retransmission;
- delay300 / delay300-uncompensated: a constant 300 ms;
- jitter: 50-350 ms (delay=200ms,jitter=150ms), the issue's jitter case;
- held: 2 % of the leaders' TCP segments held 250 ms (loss=2%,rto=250ms,over=tcp);
- partition: L1's link cut for 5 s at 60 s; the follower's modes and alerts around the cut.
Prints one JSON object: per case F1's rms error, mode changes a minute, its `leader.stale` alerts,
mean true and reported error, what the emulators forwarded and dropped, the load average, and for
the partition the time from the heal back to formation.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim_harness.engine import MODES  # noqa: E402
from sim_harness.launcher import run_processes  # noqa: E402
from sim_harness.recording import read_recording  # noqa: E402
from vessel.control.modes import Mode  # noqa: E402

LOSSY = "delay=100ms,jitter=50ms,loss=20%"
CUT_AT_S, CUT_FOR_S = 60.0, 5.0
CASES: dict[str, tuple[list[str], list[str]]] = {
    "clean": ([], []),
    "lossy": ([LOSSY], []),
    "lossy-uncompensated": ([LOSSY], ["--age-from", "arrival"]),
    "lossy-tcp": ([LOSSY + ",over=tcp"], []),
    "delay300": (["delay=300ms"], []),
    "delay300-uncompensated": (["delay=300ms"], ["--age-from", "arrival"]),
    "jitter": (["delay=200ms,jitter=150ms"], []),
    "held": (["loss=2%,rto=250ms,over=tcp"], []),
    "partition": ([f"L1:cut={CUT_AT_S:g}s+{CUT_FOR_S:g}s"], []),
}


def back_in_formation_s(out: Path) -> float | None:
    """Seconds from the heal until F1 is in formation again (None if it never leaves or returns)."""
    series = np.load(out / "series.npz")
    t, mode = series["F1/t"], series["F1/mode"]
    formation = mode == float(MODES.index(Mode.FORMATION))
    during = (t >= CUT_AT_S) & (t <= CUT_AT_S + CUT_FOR_S)
    if formation[during].all():
        return None  # never left formation: the cut was not seen
    after = (t >= CUT_AT_S + CUT_FOR_S) & formation
    return float(t[np.argmax(after)] - (CUT_AT_S + CUT_FOR_S)) if after.any() else None


def stale_alerts(out: Path) -> int:
    """F1's `leader.stale` alerts in the run's recording up to the world's end (the leaders stop
    before F1 when the run is over, and F1 may see them go)."""
    alerts = read_recording(out / "run.mcap").alerts
    end = min((a["t"] for a in alerts.get("world", []) if a.get("code") == "sim.end"), default=float("inf"))
    return sum(a.get("code") == "leader.stale" and a["t"] <= end for a in alerts.get("F1", []))


def emulated(out: Path) -> dict[str, int]:
    """What the link emulators forwarded and dropped (their last log line), summed."""
    total = {"forwarded": 0, "dropped": 0}
    for log in (out / "logs").glob("*-link.log"):
        words = log.read_text().replace(",", "").split()
        for key in total:
            if key in words:
                total[key] += int(words[words.index(key) + 1])
    return total


def modes_during_cut(out: Path) -> list[str]:
    series = np.load(out / "series.npz")
    t, mode = series["F1/t"], series["F1/mode"]
    window = (t >= CUT_AT_S - 1.0) & (t <= CUT_AT_S + CUT_FOR_S + 3.0)
    names = [MODES[int(m)].value for m in mode[window]]
    return [m for k, m in enumerate(names) if k == 0 or names[k - 1] != m]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=120.0)
    parser.add_argument("--only", choices=sorted(CASES), action="append")
    args = parser.parse_args()
    results: dict[str, Any] = {"duration_s": args.duration, "scenario": "paper-straight",
                               "started_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime())}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.only or list(CASES):
            links, vessel_args = CASES[name]
            out = Path(tmp) / name
            run = ["--duration", repr(args.duration)]
            metrics = run_processes("paper-straight", out, "realtime", run, quiet=True, links=links,
                                    vessel_args=vessel_args)
            f1 = metrics["followers"]["F1"]
            row = {k: f1.get(k) for k in ("rms_error_m", "max_error_m", "mode_changes_per_min",
                                          "true_error_mean_m", "reported_error_mean_m")}
            row["link"] = links[0] if links else None
            row["leader_stale_alerts"] = stale_alerts(out)
            row["emulators"] = emulated(out)
            row["load_average"] = os.getloadavg()
            row["age_from"] = vessel_args[1] if vessel_args else "sender"
            if name == "partition":
                row["back_in_formation_after_heal_s"] = back_in_formation_s(out)
                row["modes_around_cut"] = modes_during_cut(out)
            results[name] = row
            print(f"{name}: {json.dumps(row)}", file=sys.stderr)
    print(json.dumps(results, indent=2, default=lambda x: None if isinstance(x, float) and math.isnan(x) else x))
    return 0


if __name__ == "__main__":
    sys.exit(main())
