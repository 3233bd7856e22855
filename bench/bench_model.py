"""Benchmark of the vessel model's hot paths; prints JSON.

Targets (issue 2, median, CPython): one RK4 step of the hull <= 25 us; one l-l input-output
evaluation <= 25 us. Baselines measured in the same run, since this machine is shared and noisy:
- `call_baseline`: a pure-Python function of six floats returning a tuple (the floor of any step);
- `numpy_rk4`: the same RK4 step written with small numpy arrays, the obvious alternative.
Run: python bench/bench_model.py [--repeat N]
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import statistics
import timeit

import numpy as np

from vessel.model.dynamics import BodyForces, HullState, body_acceleration, rk4_step
from vessel.model.geometry import leader_kinematics
from vessel.model.io_models import ll_model, lpsi_model
from vessel.model.params import paper_boat
from vessel.model.propulsion import forces_from_inputs, inputs_from_force


def per_call_us(fn, number: int, repeat: int) -> dict[str, float]:
    times = [t / number * 1e6 for t in timeit.repeat(fn, number=number, repeat=repeat)]
    return {"median_us": statistics.median(times), "min_us": min(times), "max_us": max(times)}


def numpy_rk4(p):
    m = np.array([p.m11, p.m22, p.m33])

    def rhs(z, f):
        c, s = math.cos(z[2]), math.sin(z[2])
        u, v, r = z[3], z[4], z[5]
        acc = (np.array([p.m22 * v * r - p.d11 * u, -p.m11 * u * r - p.d22 * v,
                         (p.m11 - p.m22) * u * v - p.d33 * r]) + f) / m
        return np.concatenate(([u * c - v * s, u * s + v * c, r], acc))

    def step(z, f, dt):
        k1 = rhs(z, f)
        k2 = rhs(z + 0.5 * dt * k1, f)
        k3 = rhs(z + 0.5 * dt * k2, f)
        k4 = rhs(z + dt * k3, f)
        return z + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

    return step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--number", type=int, default=2000)
    args = parser.parse_args()

    p = paper_boat()
    state = HullState(1.0, 2.0, 0.3, 0.5, 0.05, 0.02)
    tau = forces_from_inputs(90.0, 0.1, p)
    dist = BodyForces(0.0, 4.2, 0.0)
    leader_state = HullState(5.0, -0.75, 0.0, 0.5, 0.0, 0.0)
    leader = leader_kinematics(leader_state, body_acceleration(leader_state, BodyForces(), p))
    leader2 = leader_kinematics(HullState(5.0, 0.75, 0.0, 0.5, 0.0, 0.0),
                                body_acceleration(leader_state, BodyForces(), p))
    step_np = numpy_rk4(p)
    z = np.array([1.0, 2.0, 0.3, 0.5, 0.05, 0.02])
    f = np.array([tau.surge_n, tau.sway_n, tau.yaw_nm])

    def call_baseline(x=1.0, y=2.0, t=0.3, u=0.5, v=0.05, r=0.02):
        return (x + u, y + v, t + r, u, v, r)

    n, rep = args.number, args.repeat
    results = {
        "call_baseline": per_call_us(call_baseline, n, rep),
        "rk4_step": per_call_us(lambda: rk4_step(state, tau, p, 0.01, dist), n, rep),
        "numpy_rk4": per_call_us(lambda: step_np(z, f, 0.01), n // 4, rep),
        "ll_model": per_call_us(lambda: ll_model(state, leader, leader2, p, 2.0, dist), n, rep),
        "lpsi_model": per_call_us(lambda: lpsi_model(state, leader, p, 2.0, dist), n, rep),
        "inputs_from_force": per_call_us(lambda: inputs_from_force(12.0, 3.0, p), n, rep),
    }
    report = {
        "benchmark": "vessel-model",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "implementation": platform.python_implementation(),
                    "processor": platform.machine(), "cpus": os.cpu_count(), "system": platform.system()},
        "targets_us": {"rk4_step": 25.0, "ll_model": 25.0},
        "results": results,
        "ratios": {
            "rk4_step_over_call_baseline": results["rk4_step"]["median_us"]
            / results["call_baseline"]["median_us"],
            "numpy_rk4_over_rk4_step": results["numpy_rk4"]["median_us"]
            / results["rk4_step"]["median_us"],
            "ll_model_over_call_baseline": results["ll_model"]["median_us"]
            / results["call_baseline"]["median_us"],
        },
        "met": {
            "rk4_step": results["rk4_step"]["median_us"] <= 25.0,
            "ll_model": results["ll_model"]["median_us"] <= 25.0,
        },
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
