"""Benchmark of `swarm formation check` on large formations; prints JSON.

Target (issue 3): checking a 100-vessel formation, with the leaders' trajectories sampled over the
horizon (120 s at 0.5 s), within 1 s. Baseline in the same run: the same check of the paper's
one-follower straight-line formation, and the steady formation alone.
Run: python bench/bench_formation.py [--repeat N]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from formation_config.checks import check_formation
from formation_config.fileformat import formation_from_mapping, load_formation
from formation_config.shapes import SHAPES, generate
from formation_config.steady import steady_tracks

ROOT = Path(__file__).resolve().parents[1]


def timed(fn, repeat: int) -> dict[str, float]:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    small = load_formation(ROOT / "formation_config" / "examples" / "paper-straight.toml")
    results: dict[str, object] = {"paper_straight_check": timed(lambda: check_formation(small), args.repeat)}
    for shape in SHAPES:
        big = formation_from_mapping({"fleet": "bench", "rate_hz": 20.0, **generate(shape, 100, 3.0)},
                                     "bench")
        t = np.linspace(0.0, big.checks.horizon_s, int(big.checks.horizon_s / big.checks.step_s) + 1)
        results[f"{shape}_100_check"] = timed(lambda big=big: check_formation(big), args.repeat)
        results[f"{shape}_100_steady_only"] = timed(lambda big=big, t=t: steady_tracks(big, t), args.repeat)
    worst = max(v["median_s"] for k, v in results.items() if k.endswith("_100_check"))  # type: ignore[index]
    report = {
        "benchmark": "formation-check",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "processor": platform.machine(),
                    "cpus": os.cpu_count(), "system": platform.system()},
        "samples_per_trajectory": int(small.checks.horizon_s / small.checks.step_s) + 1,
        "target_s": 1.0,
        "results": results,
        "worst_100_vessel_check_s": worst,
        "ratio_worst_100_over_paper_straight": worst / results["paper_straight_check"]["median_s"],  # type: ignore[index]
        "met": worst <= 1.0,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
