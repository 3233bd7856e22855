"""Benchmark of `swarm sim sweep` on the local process pool; prints JSON.

The grid: the 7-vessel wedge of the shape generator, 4 directions x forces 3 and 6 N x 1 seed,
60 s runs (8 runs). Baseline in the same program: one grid point (`sim_harness.sweep.evaluate`: the
in-process engine and the metrics) run serially here, warm, best of two, so the figure that matters is the ratio of
the sweep's runs per second to the serial ones (pool start-up and pickling included): on a machine
of N free cores it tends to N.
Run: python bench/bench_sweep.py [--workers N] [--duration S]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from formation_config.fileformat import formation_from_mapping  # noqa: E402
from formation_config.shapes import generate  # noqa: E402
from sim_harness.environment import EnvironmentSpec  # noqa: E402
from sim_harness.scenarios import Scenario  # noqa: E402
from sim_harness.sweep import SweepSpec, evaluate, execute, plan  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--duration", type=float, default=60.0)
    args = parser.parse_args()
    formation = formation_from_mapping({"fleet": "wedge-7", "rate_hz": 20.0, **generate("wedge", 7, 3.0)}, "bench")
    scenario = Scenario("wedge-7", formation, EnvironmentSpec())
    jobs = plan(scenario, SweepSpec(4, (3.0, 6.0), 1, "worst", args.duration))

    evaluate(jobs[-1])  # warm: first-call imports and caches are not the engine's cost
    times = []
    for _ in range(2):
        start = time.perf_counter()
        single = evaluate(jobs[0])
        times.append(time.perf_counter() - start)
    serial_s = min(times)

    start = time.perf_counter()
    rows = execute(jobs, workers=args.workers)
    sweep_s = time.perf_counter() - start
    assert rows[0] == single, "a grid point must give the same row in the pool as here"

    serial_rate = 1.0 / serial_s
    sweep_rate = len(jobs) / sweep_s
    report = {
        "benchmark": "sim-sweep",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "processor": platform.machine(),
                    "cpus": os.cpu_count(), "load_1min": os.getloadavg()[0], "system": platform.system()},
        "grid": {"formation": "wedge-7 (shapes.generate)", "vessels": len(formation.vessels), "directions": 4,
                 "forces_n": [3.0, 6.0], "seeds": 1, "runs": len(jobs), "duration_s": args.duration},
        "workers": args.workers,
        "single_run_s": serial_s,
        "serial_runs_per_s": serial_rate,
        "sweep_wall_s": sweep_s,
        "sweep_runs_per_s": sweep_rate,
        "speed_up_over_serial": sweep_rate / serial_rate,
        "passed": sum(1 for r in rows if r["pass"]),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
