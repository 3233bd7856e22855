"""The generator's shapes of 9, 12 and 16 boats swept as `swarm sim sweep` sweeps one; prints JSON.

For each shape (wedge, column, diamond, grid; 3.5 m spacing for the diamond, 3 m for the others)
and count (9, 12, 16), the grid of `swarm sim sweep`: 8 directions of a 6 N disturbance with its
gusts and waves, seeds 1-3 with the plant drawn at random inside Table 2 (`--plant random`), 120 s,
sensor noise on, in-process; each run judged by the sweep's criteria (`sim_harness.sweep`:
every follower <= 0.10 m rms and <= 0.30 m max after 30 s in formation, converged within 90 s, no
two hulls within the minimum separation, no spell in rejoin over 60 s, ...). The runs go to one
process pool (`--workers`). Baseline: each shape with no disturbance (seed 1), the same criteria.
Run: python bench/bench_shape_sweep.py [--workers 2] [--only grid-12] [--seeds 3] [--directions 8]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

KINDS = {"wedge": 3.0, "column": 3.0, "diamond": 3.5, "grid": 3.0}
COUNTS = (9, 12, 16)
FORCE_N = 6.0


def jobs_of(name: str, directions: int, seeds: int) -> list[Any]:
    """The sweep's jobs for the shape `name` (kind-count), and its calm baseline (the first)."""
    from formation_config.fileformat import formation_from_mapping
    from formation_config.shapes import generate
    from sim_harness.environment import EnvironmentSpec
    from sim_harness.scenarios import Scenario
    from sim_harness.sweep import SweepSpec, plan

    kind, count = name.split("-")
    formation = formation_from_mapping({"fleet": name, "rate_hz": 20.0,
                                        **generate(kind, int(count), KINDS[kind])}, f"{name}.toml")
    scenario = Scenario(name, formation, EnvironmentSpec())
    calm = plan(scenario, SweepSpec(directions=1, forces_n=(0.0,), seeds=1, plant="random"))
    return calm + plan(scenario, SweepSpec(directions=directions, forces_n=(FORCE_N,), seeds=seeds, plant="random"))


def one(name: str, job: Any) -> dict[str, Any]:
    from sim_harness.sweep import evaluate

    row = evaluate(job)
    followers = row["followers"].values()

    def worst(key: str, high: bool = True) -> float | None:
        values = [m[key] for m in followers if m[key] is not None]
        return (max(values) if high else min(values)) if values else None

    return {"shape": name, "force_n": row["force_n"], "direction_deg": row["direction_deg"], "seed": row["seed"],
            "pass": row["pass"], "failures": row["failures"][:6], "error": row.get("error"),
            "worst_rms_m": worst("rms_error_m"), "worst_max_m": worst("max_error_m"),
            "closest_m": worst("min_separation_m", high=False), "longest_rejoin_s": worst("rejoin_longest_s"),
            "never_entered": sum(m["converged_s"] is None for m in followers)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--directions", type=int, default=8)
    parser.add_argument("--seeds", type=int, default=3)
    names = [f"{k}-{n}" for k in KINDS for n in COUNTS]
    parser.add_argument("--only", choices=names, action="append", help="one shape (again for more)")
    args = parser.parse_args()
    if args.workers < 1 or args.directions < 1 or args.seeds < 1:
        print("bench_shape_sweep: --workers, --directions and --seeds must be at least 1", file=sys.stderr)
        raise SystemExit(2)
    shapes = args.only or names
    work = [(name, job) for name in shapes for job in jobs_of(name, args.directions, args.seeds)]
    started = time.monotonic()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        runs = list(pool.map(one, *zip(*work, strict=True), chunksize=1))
    report: dict[str, Any] = {
        "benchmark": "shape-sweep", "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "load_average_1_5_15_min": [round(x, 2) for x in os.getloadavg()],
        "elapsed_s": round(time.monotonic() - started, 1), "force_n": FORCE_N, "directions": args.directions,
        "seeds": args.seeds, "plant": "random", "summary": {}, "runs": runs}
    for name in shapes:
        mine = [r for r in runs if r["shape"] == name]
        calm, swept = mine[0], mine[1:]

        def top(key: str, rows: list[dict[str, Any]], high: bool = True) -> float | None:
            values = [r[key] for r in rows if r[key] is not None]
            return round(max(values) if high else min(values), 3) if values else None

        report["summary"][name] = {
            "baseline_calm_pass": calm["pass"], "baseline_calm_worst_rms_m": top("worst_rms_m", [calm]),
            "runs": len(swept), "passed": sum(r["pass"] for r in swept),
            "worst_rms_m": top("worst_rms_m", swept), "closest_m": top("closest_m", swept, high=False),
            "longest_rejoin_s": top("longest_rejoin_s", swept),
            "followers_never_in_formation": sum(r["never_entered"] for r in swept),
            "failed_checks": sorted({f["check"] for r in swept for f in r["failures"]})}
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
