"""Scattered starts of the 7-vessel wedge, with and without the supervisor's traffic rule.

Each start moves every vessel up to `--spread` metres ahead/astern and to either side of its steady
place (drawn from the seed; redrawn until every pair is at least 3 m apart), and flies the in-process
engine for `--duration` seconds (worst-corner plant, Table 2 noise, calm). Prints JSON: per seed the
closest pair of hulls over the run, when, and the worst follower's converged time, with and without
the rule.

    .venv/bin/python bench/scattered_starts.py --seeds 20
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from formation_config.fileformat import formation_from_mapping
from formation_config.shapes import generate
from sim_harness.engine import RunResult, RunSettings, run
from sim_harness.metrics import run_metrics


def closest(result: RunResult) -> tuple[float, tuple[str, str], float]:
    best: tuple[float, tuple[str, str], float] = (float("inf"), ("", ""), 0.0)
    ids = list(result.series)
    for k, a in enumerate(ids):
        for b in ids[k + 1:]:
            sa, sb = result.series[a], result.series[b]
            d = np.hypot(sa["x"] - sb["x"], sa["y"] - sb["y"])
            i = int(np.argmin(d))
            if d[i] < best[0]:
                best = (float(d[i]), (a, b), float(sa["t"][i]))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--spread", type=float, default=6.0)
    parser.add_argument("--duration", type=float, default=120.0)
    args = parser.parse_args()
    f = formation_from_mapping({"fleet": "w", "rate_hz": 20.0, **generate("wedge", 7, 3.0)}, "w.toml")
    minimum = f.checks.min_separation_m
    rows = []
    began = time.time()
    for seed in range(1, args.seeds + 1):
        rng = np.random.default_rng(seed)
        while True:
            offsets = tuple((v.id, float(rng.uniform(-args.spread, args.spread)),
                             float(rng.uniform(-args.spread, args.spread))) for v in f.vessels)
            if closest(run(f, RunSettings(duration_s=0.0, seed=seed, start_offsets_m=offsets)))[0] > 3.0:
                break
        row: dict[str, object] = {"seed": seed}
        for name, traffic in (("without", False), ("with", True)):
            result = run(f, RunSettings(duration_s=args.duration, seed=seed, start_offsets_m=offsets, traffic=traffic))
            distance, pair, at = closest(result)
            converged = [m["converged_s"] for m in run_metrics(result).values()]
            row[name] = {"closest_m": round(distance, 3), "pair": list(pair), "at_s": at,
                         "worst_converged_s": None if None in converged else max(converged)}
        rows.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)
    under = {name: sum(r[name]["closest_m"] < minimum for r in rows) for name in ("without", "with")}  # type: ignore[index]
    print(json.dumps({"benchmark": "scattered-starts", "formation": "wedge-7", "seeds": args.seeds,
                      "spread_m": args.spread, "duration_s": args.duration, "min_separation_m": minimum,
                      "starts_under_minimum": under,
                      "closest_without_m": min(r["without"]["closest_m"] for r in rows),  # type: ignore[index]
                      "closest_with_m": min(r["with"]["closest_m"] for r in rows),  # type: ignore[index]
                      "wall_s": round(time.time() - began, 1), "runs": rows}, indent=1))


if __name__ == "__main__":
    main()
