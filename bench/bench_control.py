"""Benchmark of the controller and the in-process engine; prints JSON.

Targets (issue 4): one sliding-mode step (input-output model, gains, planner) <= 50 us median;
paper-straight, 120 s simulated in-process, >= 200x real time; a 20-vessel wedge >= 20x.
Baselines in the same run: one l-l model evaluation and one hull RK4 step.
Run: python bench/bench_control.py [--repeat N]
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import statistics
import time
import timeit

from formation_config.fileformat import formation_from_mapping
from formation_config.shapes import generate
from sim_harness.engine import RunSettings, run
from sim_harness.scenarios import built_in
from vessel.control.gains import gain_bound, output_rows
from vessel.control.smc import SlidingModeController, SlidingModeSettings
from vessel.model.dynamics import BodyForces, HullState, rk4_step
from vessel.model.geometry import PointKinematics
from vessel.model.io_models import ll_model
from vessel.model.params import paper_boat


def per_call_us(fn, number: int, repeat: int) -> dict[str, float]:
    times = [t / number * 1e6 for t in timeit.repeat(fn, number=number, repeat=repeat)]
    return {"median_us": statistics.median(times), "min_us": min(times)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    p = paper_boat()
    follower = HullState(0.0, 0.05, math.radians(-17), 0.48, 0.13, 0.0)
    q1 = PointKinematics(3.5, -0.75, 0.5, 0.0, 0.0, 0.0)
    q2 = PointKinematics(3.5, 0.75, 0.5, 0.0, 0.0, 0.0)
    smc = SlidingModeController(p, SlidingModeSettings(sample_time_s=0.05), "l-l", (1.677, 1.677))
    smc.enter(0.0, follower, (q1, q2))
    clock = {"t": 0.0}

    def smc_step():
        clock["t"] += 0.05
        smc.step(clock["t"], follower, (q1, q2), BodyForces(0.0, 4.0, 0.0))

    every = SlidingModeController(p, SlidingModeSettings(sample_time_s=0.05, gain_period_ticks=1),
                                  "l-l", (1.677, 1.677))
    every.enter(0.0, follower, (q1, q2))

    def smc_step_fresh_gains():
        clock["t"] += 0.05
        every.step(clock["t"], follower, (q1, q2))

    m = ll_model(follower, q1, q2, p, 2.0)
    rows = output_rows((m.bearing[0] - follower.theta, m.bearing[1] - follower.theta), 2.0, None)
    n = 2000
    micro = {
        "smc_step": per_call_us(smc_step, n, args.repeat),
        "smc_step_gains_every_tick": per_call_us(smc_step_fresh_gains, n // 4, args.repeat),
        "gain_bound": per_call_us(lambda: gain_bound(p, follower, rows, (0.0, 0.0), (3.5, 3.5, 0.0),
                                                     (1.4, 1.4)), n // 4, args.repeat),
        "ll_model_baseline": per_call_us(lambda: ll_model(follower, q1, q2, p, 2.0), n, args.repeat),
        "rk4_step_baseline": per_call_us(lambda: rk4_step(follower, BodyForces(10, 0, 0), p, 0.01), n,
                                         args.repeat),
    }
    engine = {}
    straight = built_in("paper-straight")
    wedge = formation_from_mapping({"fleet": "wedge-20", "rate_hz": 20.0, **generate("wedge", 20, 3.0)},
                                   "wedge-20")
    for name, formation, env in (("paper_straight_120s", straight.formation, straight.environment),
                                 ("wedge_20_120s", wedge, straight.environment)):
        walls = []
        for _ in range(max(1, args.repeat // 3)):
            start = time.perf_counter()
            run(formation, RunSettings(duration_s=120.0, environment=env))
            walls.append(time.perf_counter() - start)
        wall = statistics.median(walls)
        engine[name] = {"vessels": len(formation.vessels), "wall_s": wall, "real_time_factor": 120.0 / wall}
    report = {
        "benchmark": "control-and-inprocess-engine",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "processor": platform.machine(),
                    "cpus": os.cpu_count(), "system": platform.system()},
        "targets": {"smc_step_us": 50.0, "paper_straight_rtf": 200.0, "wedge_20_rtf": 20.0},
        "micro": micro,
        "ratios": {"smc_step_over_ll_model": micro["smc_step"]["median_us"]
                   / micro["ll_model_baseline"]["median_us"]},
        "engine": engine,
        "met": {
            "smc_step": micro["smc_step"]["median_us"] <= 50.0,
            "paper_straight": engine["paper_straight_120s"]["real_time_factor"] >= 200.0,
            "wedge_20": engine["wedge_20_120s"]["real_time_factor"] >= 20.0,
        },
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
