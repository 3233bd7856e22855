"""paper-straight with F1 through the ArduPilot autopilot emulator and MAVLink beside the same run
with `--io world`; prints JSON.

Both runs go in one invocation, side by side on the same machine (so they see the same load), in
real time: a node on `--io mavlink` ticks on its own clock from the autopilot's stream, as on the
water, and RC override carries no tick, so the world cannot pair an act with its tick: no lockstep.
Figures: F1's rms error in each run, their difference, and the rms gap between F1's two
control-point tracks after 11 s (issue 30's acceptance: 0.05 m).

Run: python bench/bench_mavlink_hil.py [--seconds 45] [--seed 1]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim_harness.launcher import run_processes  # noqa: E402
from sim_harness.ticks import load_run  # noqa: E402

TARGET_M = 0.05
AFTER_S = 11.0  # paper-straight has converged by then


def measure(seconds: float, seed: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        args = ["--duration", f"{seconds:g}", "--seed", str(seed)]
        with ThreadPoolExecutor(max_workers=1) as pool:
            beside = pool.submit(run_processes, "paper-straight", folder / "world", "realtime", args, quiet=True)
            mav = run_processes("paper-straight", folder / "mavlink", "realtime", args, quiet=True, hil=("F1",),
                                hil_io="mavlink")
            world = beside.result(timeout=600)
        a, b = load_run(folder / "mavlink").result.series["F1"], load_run(folder / "world").result.series["F1"]
    n = min(len(a["t"]), len(b["t"]))
    after = a["t"][:n] >= AFTER_S
    gap = np.hypot(a["px"][:n] - b["px"][:n], a["py"][:n] - b["py"][:n])[after]
    w, h = world["followers"]["F1"], mav["followers"]["F1"]
    track_gap = float(np.sqrt(np.mean(gap**2)))
    return {"duration_s": seconds, "seed": seed, "mavlink_rms_error_m": h["rms_error_m"],
            "world_rms_error_m": w["rms_error_m"], "rms_difference_m": abs(h["rms_error_m"] - w["rms_error_m"]),
            "track_gap_rms_m": track_gap, "track_gap_after_s": AFTER_S, "target_m": TARGET_M,
            "within_target": track_gap <= TARGET_M, "mavlink_formation_entry_s": h["formation_entry_s"],
            "world_formation_entry_s": w["formation_entry_s"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=45.0, help="each run's duration [s]")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    report: dict[str, Any] = {"benchmark": "mavlink-hil",
                              "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                              "machine": platform.platform(), "cpus": os.cpu_count(), "load": os.getloadavg(),
                              "command": f"python bench/bench_mavlink_hil.py --seconds {args.seconds:g} "
                                         f"--seed {args.seed}"}
    report["hil"] = measure(args.seconds, args.seed)
    print(json.dumps(report, indent=1, default=float))


if __name__ == "__main__":
    main()
