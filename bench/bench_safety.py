"""Closest approaches with a boat killed: every vessel of a formation killed in turn, from every direction; prints JSON.

For each formation (the 7-vessel wedge and the 9-boat diamond of the shape generator, 3.5 m
spacing for the diamond, 3 m for the wedge), each of its vessels is killed at 60 s of a 180 s
in-process run (worst-corner plant, noise on) under a 3 N disturbance from each of 8 directions.
Each run gives the closest approach of any two hulls (CG distance, the dead hull included, which
drifts on in the simulation), which pair and when, and whether the dead hull was one of the pair;
and each remaining follower's error at the end. The runs go to a process pool (`--workers`).
Baseline: the same runs with no kill, the closest approach of the intact formation.
Run: python bench/bench_safety.py [--workers 2] [--directions 8] [--only wedge-7|diamond-9]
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

SHAPES = {"wedge-7": ("wedge", 7, 3.0), "diamond-9": ("diamond", 9, 3.5)}
KILL_AT_S, DURATION_S, FORCE_N = 60.0, 180.0, 3.0


def one(shape: str, kill: str | None, from_deg: float) -> dict[str, Any]:
    """One run: the closest approach of any two hulls after the kill (or over the run, with none)."""
    import numpy as np

    from formation_config.fileformat import formation_from_mapping
    from formation_config.shapes import generate
    from sim_harness.engine import RunSettings, run
    from sim_harness.environment import EnvironmentSpec, Event
    from sim_harness.metrics import run_metrics

    kind, count, spacing = SHAPES[shape]
    formation = formation_from_mapping({"fleet": shape, "rate_hz": 20.0, **generate(kind, count, spacing)}, shape)
    events = (Event(KILL_AT_S, kill=kill),) if kill else ()
    result = run(formation, RunSettings(duration_s=DURATION_S, environment=EnvironmentSpec(FORCE_N, from_deg=from_deg),
                                        events=events))
    s = result.series
    ids = sorted(s)
    after = s[ids[0]]["t"] >= (KILL_AT_S if kill else 20.0)
    best = (float("inf"), "", 0.0)
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            d = np.hypot(s[a]["x"] - s[b]["x"], s[a]["y"] - s[b]["y"])[after]
            k = int(np.argmin(d))
            if float(d[k]) < best[0]:
                best = (float(d[k]), f"{a}-{b}", float(s[a]["t"][after][k]))
    metrics = run_metrics(result)
    ends = [m["error_end_m"] for v, m in metrics.items() if v != kill and m["error_end_m"] is not None]
    # How long after the repair the last remaining follower was last more than 0.10 m off its slot.
    repaired = (KILL_AT_S if kill else 20.0) + formation.repair_delay_s
    late = 0.0
    for v in ids:
        if v == kill or not v.startswith("F"):
            continue
        off = (s[v]["t"] >= repaired) & ~(np.asarray(s[v]["error"]) <= 0.10)
        if off.any():
            late = max(late, float(s[v]["t"][off][-1]) - repaired)
    return {"shape": shape, "kill": kill, "from_deg": from_deg, "closest_m": round(best[0], 3), "pair": best[1],
            "at_s": round(best[2], 2), "with_dead_hull": bool(kill) and kill in best[1].split("-"),
            "worst_end_error_m": round(max(ends), 3) if ends else None,
            "back_under_0_10_m_after_repair_s": round(late, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--directions", type=int, default=8)
    parser.add_argument("--only", choices=sorted(SHAPES), help="one formation")
    args = parser.parse_args()
    if args.workers < 1 or args.directions < 1:
        print("bench_safety: --workers and --directions must be at least 1", file=sys.stderr)
        raise SystemExit(2)
    shapes = [args.only] if args.only else list(SHAPES)
    directions = [360.0 * k / args.directions for k in range(args.directions)]
    jobs = []
    for shape in shapes:
        count = SHAPES[shape][1]
        for deg in directions:
            jobs.append((shape, None, deg))
            jobs += [(shape, f"F{k}", deg) for k in range(1, count + 1)]
    started = time.monotonic()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        runs = list(pool.map(one, *zip(*jobs, strict=True)))
    report: dict[str, Any] = {"benchmark": "safety-kills",
                              "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                              "load_average_1_5_15_min": [round(x, 2) for x in os.getloadavg()],
                              "elapsed_s": round(time.monotonic() - started, 1), "force_n": FORCE_N,
                              "kill_at_s": KILL_AT_S, "duration_s": DURATION_S, "summary": {}, "runs": runs}
    for shape in shapes:
        mine = [r for r in runs if r["shape"] == shape]
        killed = [r for r in mine if r["kill"]]
        intact = [r for r in mine if not r["kill"]]
        worst = min(killed, key=lambda r: r["closest_m"])
        report["summary"][shape] = {
            "baseline_intact_closest_m": min(r["closest_m"] for r in intact),
            "killed_closest_m": worst["closest_m"], "worst_run": worst,
            "runs_under_1_6_m": sum(r["closest_m"] < 1.6 for r in killed), "runs": len(killed),
            "runs_under_1_6_m_with_the_dead_hull": sum(r["closest_m"] < 1.6 and r["with_dead_hull"] for r in killed),
            "worst_end_error_m": max(r["worst_end_error_m"] or 0.0 for r in killed),
            "latest_back_under_0_10_m_after_repair_s": max(r["back_under_0_10_m_after_repair_s"] for r in killed),
            "runs_not_back_within_60_s": sum(r["back_under_0_10_m_after_repair_s"] > 60.0 for r in killed)}
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
