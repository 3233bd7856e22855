"""Benchmark of the many-process simulation; prints JSON.

Targets (issue 6): lockstep real-time factor, paper-straight >= 50x and the 7-vessel wedge >= 10x;
real time at 20 Hz, the largest fleet of vessel processes with <= 1 % missed ticks and p99 leader-
state age <= 100 ms (target >= 30 vessels); resident memory per vessel process <= 80 MB.
Baseline in the same run: the in-process engine on the same scenario.
The real-time factor is taken over the world's tick loop (start-up excluded) and over the whole
launch. Run: python bench/bench_processes.py [--sizes 5,10,20]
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

from formation_config.editor import new_document, save_document  # noqa: E402
from sim_harness.engine import RunSettings, run  # noqa: E402
from sim_harness.launcher import run_processes  # noqa: E402
from sim_harness.scenarios import load_scenario  # noqa: E402


def lockstep(scenario: str, duration: float, tmp: Path) -> dict[str, float]:
    start = time.perf_counter()
    world = run_processes(scenario, tmp / f"ls-{Path(scenario).stem}", "lockstep", ["--duration", str(duration)],
                          quiet=True)
    wall = time.perf_counter() - start
    loaded = load_scenario(scenario)
    t0 = time.perf_counter()
    run(loaded.formation, RunSettings(duration_s=duration, environment=loaded.environment))
    inproc = time.perf_counter() - t0
    return {"duration_s": duration, "launch_wall_s": wall, "loop_wall_s": world["loop_wall_s"],
            "rtf_loop": duration / world["loop_wall_s"], "rtf_launch": duration / wall,
            "inprocess_rtf": duration / inproc}


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def realtime(size: int, duration: float, tmp: Path) -> dict[str, object]:
    path = tmp / f"grid-{size}.toml"
    save_document(new_document(f"grid-{size}", shape="grid", count=size, spacing=3.0), path)
    memory: list[float] = []
    stop = threading.Event()

    def sample_memory() -> None:
        me = os.getpid()
        while not stop.wait(2.0):
            out = subprocess.run(["ps", "-ww", "-o", "pid=,args=", "--ppid", str(me)], capture_output=True,
                                 text=True).stdout
            for line in out.splitlines():
                pid, args = line.split(None, 1)
                if "vessel run" in args:
                    memory.append(rss_mb(int(pid)))

    sampler = threading.Thread(target=sample_memory, daemon=True)
    sampler.start()
    try:
        world = run_processes(str(path), tmp / f"rt-{size}", "realtime", ["--duration", str(duration)], quiet=True)
    finally:
        stop.set()
        sampler.join(timeout=5)
    ticks = int(world["ticks"])
    return {"vessels": size, "ticks": ticks, "missed_ticks": world["missed_ticks"],
            "missed_fraction": world["missed_ticks"] / max(1, ticks),
            "leader_age_p99_ms": None if world["leader_age_p99_s"] is None else 1e3 * world["leader_age_p99_s"],
            "vessel_rss_mb_max": max(memory) if memory else None,
            "vessel_rss_mb_median": sorted(memory)[len(memory) // 2] if memory else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="5,10,20")
    parser.add_argument("--realtime-s", type=float, default=30.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        wedge = str(ROOT / "formation_config" / "examples" / "wedge-7.toml")
        report: dict[str, object] = {
            "benchmark": "many-process-simulation",
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "machine": {"python": platform.python_version(), "processor": platform.machine(),
                        "cpus": os.cpu_count(), "system": platform.system()},
            "targets": {"lockstep_paper_straight_rtf": 50, "lockstep_wedge_7_rtf": 10, "realtime_vessels": 30,
                        "missed_fraction": 0.01, "leader_age_p99_ms": 100, "vessel_rss_mb": 80},
            "lockstep": {"paper_straight": lockstep("paper-straight", 120.0, tmp),
                         "wedge_7": lockstep(wedge, 60.0, tmp)},
            "realtime": [realtime(int(n), args.realtime_s, tmp) for n in args.sizes.split(",")],
        }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
