"""Does stepping every hull's plant together pay? The world's per-hull loop (`Plant.advance`, one
control period of 5 plant steps) against RK4 alone vectorised over hulls with numpy; prints JSON.

The numpy side does less than the loop (no actuator lags, no environment), so where it still loses
the batched plant cannot win; numpy's cost per operation (about a microsecond) is paid once a step
whatever the fleet, the loop's cost grows with the fleet.
Run: python bench/bench_plant_batch.py [--repeat N]
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import timeit

import numpy as np

from sim_harness.plant import Plant
from vessel.model.dynamics import HullState
from vessel.model.params import paper_boat
from vessel.model.propulsion import ActuatorCommand

STEPS, DT = 5, 0.01


def per_hull_loop(n: int):
    p = paper_boat()
    plants = [Plant(p, HullState(0.0, 0.0, 0.1 * i, 0.5, 0.0, 0.0)) for i in range(n)]
    command, forcing = ActuatorCommand(60.0, 0.1), [4.2, 4.3, 4.1, 4.0, 4.2]

    def go() -> None:
        for plant in plants:
            plant.advance(DT, command, forcing, (0.0, -1.0), (0.0, 0.0))
    return go


def numpy_rk4(n: int):
    p = paper_boat()
    state = np.zeros((6, n))
    state[2], state[3] = np.arange(n) * 0.1, 0.5
    m11, m22, m33, d11, d22, d33 = (np.full(n, getattr(p, k)) for k in ("m11", "m22", "m33", "d11", "d22", "d33"))
    fx, fy, fn = np.full(n, 5.0), np.full(n, 0.5), np.full(n, -0.1)

    def rhs(th, u, v, r):
        c, s = np.cos(th), np.sin(th)
        return np.array([u * c - v * s, u * s + v * c, r, (m22 * v * r - d11 * u + fx) / m11,
                         (-m11 * u * r - d22 * v + fy) / m22, ((m11 - m22) * u * v - d33 * r + fn) / m33])

    def go() -> None:
        nonlocal state
        for _ in range(STEPS):
            k1 = rhs(*state[2:])
            k2 = rhs(*(state[2:] + 0.5 * DT * k1[2:]))
            k3 = rhs(*(state[2:] + 0.5 * DT * k2[2:]))
            k4 = rhs(*(state[2:] + DT * k3[2:]))
            state = state + DT / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return go


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    rows = {}
    for n in (1, 3, 7, 20, 40, 100):
        loop = min(timeit.repeat(per_hull_loop(n), number=200, repeat=args.repeat)) / 200 * 1e6
        batch = min(timeit.repeat(numpy_rk4(n), number=200, repeat=args.repeat)) / 200 * 1e6
        rows[str(n)] = {"per_hull_loop_us": round(loop, 1), "numpy_rk4_only_us": round(batch, 1),
                        "loop_over_numpy": round(loop / batch, 2)}
    date = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    print(json.dumps({"benchmark": "plant-batch", "date": date, "python": platform.python_version(),
                      "per_control_period": rows}, indent=2))


if __name__ == "__main__":
    main()
