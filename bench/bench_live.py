"""A live formation on processes: the 7-vessel wedge loses F2 at 60 s and repairs itself.

    .venv/bin/python bench/bench_live.py [--duration 180] [--only NAME] > live.json

Cases (lockstep processes, worst-corner plant, sensor noise on, 0.5 m/s, each against the in-process
engine on the same scenario, which must equal it bit for bit):
- kill: F2's process is killed at 60 s;
- kill-no-supervisor: the supervisor is killed at 30 s, then F2 at 60 s (the nodes repair alone);
- restart: F2 killed at 60 s and its process started again at 150 s: it joins at the free tail slot
  the rule gives (run for at least 360 s).
Prints one JSON object: per case the repair's time and what it changed, whether the repaired graph
passes `swarm formation check`, the closest two hulls came over the whole run (F2's drifting hull
included) against the minimum separation, per remaining follower the time after the kill until its
error stays under 0.10 m, the lockstep/in-process equality, and the wall time of both engines.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from formation_config.checks import check_formation, has_errors  # noqa: E402
from formation_config.shapes import generate  # noqa: E402
from sim_harness.engine import CHANNELS, run  # noqa: E402
from sim_harness.launcher import run_processes  # noqa: E402
from sim_harness.scenarios import load_scenario, scenario_settings  # noqa: E402

KILL_AT_S, RESTART_AT_S = 60.0, 150.0
CASES = {"kill": [(KILL_AT_S, 'kill = "F2"')],
         "kill-no-supervisor": [(30.0, 'kill = "supervisor"'), (KILL_AT_S, 'kill = "F2"')],
         "restart": [(KILL_AT_S, 'kill = "F2"'), (RESTART_AT_S, 'restart = "F2"')]}
LONGER = {"restart": 360.0}  # the shortest run a case needs


def scenario_file(folder: Path, duration: float, events: list[tuple[float, str]]) -> Path:
    (folder / "w7.toml").write_text(_formation_text())
    body = f'formation = "w7.toml"\nduration_s = {duration!r}\nseed = 1\n[plant]\nperturbation = "worst"\n'
    body += "".join(f"[[events]]\nat_s = {at!r}\n{line}\n" for at, line in events)
    path = folder / "scenario.toml"
    path.write_text(body)
    return path


def _formation_text() -> str:
    import tomlkit

    return tomlkit.dumps({"fleet": "w7", "rate_hz": 20.0, **generate("wedge", 7, 3.0)})


def closest(series: dict[str, dict[str, np.ndarray]]) -> tuple[float, str]:
    best, pair = math.inf, ""
    for a, b in itertools.combinations(sorted(series), 2):
        gap = float(np.min(np.hypot(series[a]["x"] - series[b]["x"], series[a]["y"] - series[b]["y"])))
        if gap < best:
            best, pair = gap, f"{a}-{b}"
    return best, pair


def back_under(s: dict[str, np.ndarray], after: float, limit: float = 0.10) -> float | None:
    """Seconds after `after` until the error stays under `limit` to the end (None: never)."""
    t, e = s["t"], s["error"]
    late = t >= after
    bad = np.where(late & ~(e < limit))[0]
    if len(bad) == 0:
        return 0.0
    if bad[-1] == len(t) - 1:
        return None
    return float(t[bad[-1] + 1] - after)


def case(name: str, duration: float, folder: Path) -> dict[str, Any]:
    path = scenario_file(folder, max(duration, LONGER.get(name, 0.0)), CASES[name])
    loaded = load_scenario(str(path))
    began = time.monotonic()
    reference = run(loaded.formation, scenario_settings(loaded))
    inprocess_s = time.monotonic() - began
    out = folder / "out"
    began = time.monotonic()
    run_processes(str(path), out, "lockstep", [], quiet=True)
    lockstep_s = time.monotonic() - began
    data = np.load(out / "series.npz")
    unequal = [f"{vid}/{c}" for vid in reference.series for c in CHANNELS
               if not np.array_equal(data[f"{vid}/{c}"], reference.series[vid][c], equal_nan=True)]
    repairs = [e for e in reference.log if "lost" in e.text]
    joins = [e for e in reference.log if "joined" in e.text]
    gap, pair = closest(reference.series)
    minimum = loaded.formation.checks.min_separation_m
    return {
        "repair_t_s": repairs[0].t if repairs else None,
        "repair_after_kill_s": repairs[0].t - KILL_AT_S if repairs else None,
        "repair": repairs[0].text if repairs else None,
        "repaired_graph_passes_check": not has_errors(check_formation(reference.formation)),
        "closest_m": gap, "closest_pair": pair, "min_separation_m": minimum, "separation_kept": gap >= minimum,
        "back_under_0.10_m_after_kill_s": {vid: back_under(s, KILL_AT_S) for vid, s in reference.series.items()
                                           if vid != "F2"},
        "join": joins[0].text if joins else None,
        "rejoined_under_0.10_m_after_restart_s": back_under(reference.series["F2"], RESTART_AT_S) if joins else None,
        "lockstep_equals_inprocess": not unequal, "unequal_channels": unequal[:10],
        "wall_s": {"inprocess": inprocess_s, "lockstep": lockstep_s},
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=180.0)
    parser.add_argument("--only", choices=sorted(CASES), action="append")
    args = parser.parse_args()
    results: dict[str, Any] = {"duration_s": args.duration, "formation": "wedge-7 (shape generator, 3 m)",
                               "kill_at_s": KILL_AT_S}
    for name in args.only or list(CASES):
        with tempfile.TemporaryDirectory() as tmp:
            results[name] = case(name, args.duration, Path(tmp))
        print(f"{name}: {json.dumps(results[name])}", file=sys.stderr)
    print(json.dumps(results, indent=2, default=lambda x: None if isinstance(x, float) and math.isnan(x) else x))
    return 0


if __name__ == "__main__":
    sys.exit(main())
