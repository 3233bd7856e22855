"""Line abreast to column and back while the fleet runs (issue 15); prints JSON.

Seven vessels at 3 m, worst-corner plant, noise on, 0.5 m/s, in the in-process engine: the column
applied at t = 60 s and line abreast again at 180 s (each switching SWITCH_DELAY_S later). For each switch and
follower: the time after the switch from which the error stays under 0.10 m (the acceptance: within
90 s), the same for the shape error, the least speed and thrust on the way and the modes flown; the
closest pair of hulls (CG distance, against the minimum separation) and the closest pair the
supervisor's transition check predicted (straight simultaneous control-point paths). The baseline in
the same run is the stack without the transition mode (formation re-entered through the planner of
eq 26-28, as before).
Run: python bench/bench_transitions.py [--duration S] [--spacing M] [--only transition|baseline]
"""

from __future__ import annotations

import argparse
import datetime
import itertools
import json
import os
import platform
import time

import numpy as np

from formation_config.fileformat import formation_from_mapping
from formation_config.live import SWITCH_DELAY_S
from formation_config.shapes import generate
from formation_config.steady import steady_at
from sim_harness.engine import MODES, RunResult, RunSettings, run
from sim_harness.environment import Event
from vessel.control.modes import Mode
from vessel.control.table import PAPER

SWITCHES_S = (60.0, 180.0)
WINDOW_S = 119.0  # after each switch: how long is looked at
TOLERANCE_M = 0.10


def fleet(shape: str, spacing: float):
    return formation_from_mapping({"fleet": "bench", "rate_hz": 20.0, **generate(shape, 7, spacing)}, f"{shape}.toml")


def settled_after(t: np.ndarray, error: np.ndarray, t_switch: float) -> float | None:
    """Seconds after `t_switch` from which `error` stays under the tolerance in the window; None if never."""
    window = (t >= t_switch) & (t < t_switch + WINDOW_S)
    bad = np.flatnonzero(~(error[window] < TOLERANCE_M))
    if len(bad) == 0:
        return 0.0
    if bad[-1] == int(window.sum()) - 1:
        return None
    return round(float(t[window][bad[-1] + 1] - t_switch), 2)


def closest(r: RunResult, start: float, end: float) -> dict[str, object]:
    best: dict[str, object] = {"m": float("inf")}
    for a, b in itertools.combinations(sorted(r.series), 2):
        sa, sb = r.series[a], r.series[b]
        use = (sa["t"] >= start) & (sa["t"] < end)
        gap = np.hypot(sa["x"] - sb["x"], sa["y"] - sb["y"])[use]
        i = int(np.argmin(gap))
        if gap[i] < best["m"]:  # type: ignore[operator]
            best = {"m": round(float(gap[i]), 3), "pair": [a, b], "t_s": round(float(sa["t"][use][i]), 2)}
    return best


def predicted_closest(r: RunResult, new, t_request: float) -> dict[str, object]:
    """The closest pair on the transition check's paths: control points at the request, straight to
    the new slots at the switch, all over the same share of the way."""
    i = int(np.searchsorted(r.series["F1"]["t"], t_request))
    start = {v: (s["px"][i], s["py"][i]) for v, s in r.series.items()}
    slots = steady_at(new, t_request + SWITCH_DELAY_S)
    share = np.linspace(0.0, 1.0, 201)
    best: dict[str, object] = {"m": float("inf")}
    for a, b in itertools.combinations(sorted(start), 2):
        pa = np.array(start[a])[None] + share[:, None] * (np.array(slots[a].point) - np.array(start[a]))[None]
        pb = np.array(start[b])[None] + share[:, None] * (np.array(slots[b].point) - np.array(start[b]))[None]
        gap = float(np.min(np.hypot(*(pa - pb).T)))
        if gap < best["m"]:  # type: ignore[operator]
            best = {"m": round(gap, 3), "pair": [a, b]}
    return best


def measure(name: str, table, args) -> dict[str, object]:
    line, column = fleet("line-abreast", args.spacing), fleet("column", args.spacing)
    settings = RunSettings(duration_s=args.duration, controller=table,
                           events=(Event(SWITCHES_S[0], apply=column), Event(SWITCHES_S[1], apply=line)))
    start = time.perf_counter()
    r = run(line, settings)
    wall = time.perf_counter() - start
    n_max = line.vessels[0].settings.params.max_rps
    switches = []
    for at, new in zip(SWITCHES_S, (column, line), strict=True):
        t_switch = at + SWITCH_DELAY_S
        end = t_switch + WINDOW_S
        followers: dict[str, object] = {}
        for vid, s in sorted(r.series.items()):
            t = s["t"]
            w = (t >= t_switch) & (t < end)
            modes = s["mode"][w]
            visited = [MODES[int(m)].value for k, m in enumerate(modes) if k == 0 or m != modes[k - 1]]
            followers[vid] = {
                "settled_s": settled_after(t, s["error"], t_switch),
                "shape_settled_s": settled_after(t, s["shape"], t_switch),
                "transition_s": round(float(np.sum(modes == MODES.index(Mode.TRANSITION)) / line.rate_hz), 2),
                "least_speed_mps": round(float(np.min(np.hypot(s["u"][w], s["v"][w]))), 3),
                "least_thrust_rps": round(float(np.min(s["n_cmd"][w])), 1),
                "at_full_thrust_share": round(float(np.mean(s["n_cmd"][w] >= n_max - 1e-6)), 4),
                "modes": visited,
            }
        settled = [f["settled_s"] for f in followers.values()]  # type: ignore[index]
        switches.append({
            "to": "column" if new is column else "line-abreast", "switch_s": t_switch,
            "followers": followers,
            "worst_settled_s": None if None in settled else max(settled),
            "closest_hulls": closest(r, t_switch, end),
            "check_predicted_closest_control_points": predicted_closest(r, new, at),
        })
    worst = [s["worst_settled_s"] for s in switches]
    overall = closest(r, 0.0, args.duration + 1.0)
    return {
        "name": name, "wall_s": round(wall, 1), "log": [e.text for e in r.log], "switches": switches,
        "closest_hulls_m": overall, "min_separation_m": line.checks.min_separation_m,
        "met": (None not in worst and max(worst) <= 90.0  # type: ignore[type-var, operator]
                and overall["m"] >= line.checks.min_separation_m),  # type: ignore[operator]
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=300.0)
    parser.add_argument("--spacing", type=float, default=3.0)
    parser.add_argument("--only", choices=("transition", "baseline"))
    args = parser.parse_args()
    runs = []
    if args.only != "transition":
        runs.append(measure("baseline: formation re-entered through the planner", PAPER.without(Mode.TRANSITION), args))
    if args.only != "baseline":
        runs.append(measure("transition: straight path to the new slot", PAPER, args))
    report = {
        "benchmark": "live-transitions",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "processor": platform.machine(),
                    "cpus": os.cpu_count(), "system": platform.system()},
        "scenario": {"vessels": 7, "spacing_m": args.spacing, "speed_mps": 0.5, "plant": "worst corner",
                     "noise": True, "applied_at_s": list(SWITCHES_S), "tolerance_m": TOLERANCE_M,
                     "acceptance": "every follower under 0.10 m within 90 s of each switch, separation kept"},
        "runs": runs,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
