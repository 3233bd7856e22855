"""Whether `vessel.values.quick_init` still pays in pure Python: the in-process engine with it and without; prints JSON.

Each run is a child process of `.venv`'s pure tree (bench/sides.py); "without" replaces
`quick_init` by a function that returns its class unchanged before any module of the project is
imported, so that every value type keeps the `__init__` its dataclass wrote. The sides run by
turns, `--repeat` times; the figures are medians of wall and CPU seconds (paper-straight 120 s and
the 20-vessel wedge 30 s simulated). Also the time to build one `HullState` both ways (after the
run: timed before it, its hundreds of thousands of values slowed the run that followed), and the
digests of the runs' channels (the two must be the same).
Run: python bench/bench_quick_init.py [--repeat N]
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import os
import statistics
import time
import timeit

import sides

CASES = {"paper_straight_120s": ("paper-straight", 120.0), "wedge_20_30s": ("wedge-20", 30.0)}


def child(case: str, quick: str) -> None:
    """One run of `case`, with quick_init ("1") or with the dataclasses' own `__init__` ("0")."""
    if quick == "0":
        import vessel.values

        vessel.values.quick_init = lambda cls: cls  # before the modules that call it are imported
    from formation_config.fileformat import formation_from_mapping
    from formation_config.shapes import generate
    from sim_harness.engine import RunSettings, run
    from sim_harness.scenarios import built_in
    from vessel.model.dynamics import HullState

    name, seconds = CASES[case]
    straight = built_in("paper-straight")
    formation = straight.formation if name == "paper-straight" else formation_from_mapping(
        {"fleet": "wedge-20", "rate_hz": 20.0, **generate("wedge", 20, 3.0)}, "wedge-20")
    wall0, cpu0 = time.perf_counter(), time.process_time()
    result = run(formation, RunSettings(duration_s=seconds, environment=straight.environment))
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    build = min(timeit.repeat(lambda: HullState(1.0, 2.0, 3.0, 0.5, -0.25, 0.125), number=100_000, repeat=5)) / 1e5
    digest = hashlib.sha256(b"".join(result.series[v][c].tobytes() for v in sorted(result.series)
                                     for c in sorted(result.series[v]))).hexdigest()[:16]
    print(json.dumps({"wall_s": wall, "cpu_s": cpu, "hull_state_us": build * 1e6, "digest": digest,
                      "imported": sides.imported()}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    load_before = os.getloadavg()
    pure = sides.pure()
    runs: dict[str, dict[str, list[dict[str, object]]]] = {c: {"quick_init": [], "dataclass": []} for c in CASES}
    for _ in range(max(1, args.repeat)):
        for case in CASES:
            runs[case]["quick_init"].append(sides.run(pure, "bench_quick_init", "child", case, "1"))
            runs[case]["dataclass"].append(sides.run(pure, "bench_quick_init", "child", case, "0"))
    report: dict[str, object] = {"benchmark": "quick-init", "date": datetime.datetime.now(datetime.UTC)
                                 .isoformat(timespec="seconds"), "repeat": args.repeat}
    for case, (_, seconds) in CASES.items():
        entry: dict[str, object] = {}
        for form, got in runs[case].items():
            wall = statistics.median(float(r["wall_s"]) for r in got)  # type: ignore[arg-type]
            entry[form] = {"wall_s": round(wall, 2), "real_time_factor": round(seconds / wall, 1),
                           "cpu_s": round(statistics.median(float(r["cpu_s"]) for r in got), 2),  # type: ignore[arg-type]
                           "hull_state_us": round(min(float(r["hull_state_us"]) for r in got), 3)}  # type: ignore[arg-type]
        quick, plain = entry["quick_init"], entry["dataclass"]
        entry["speed_up_cpu"] = round(float(plain["cpu_s"]) / float(quick["cpu_s"]), 3)  # type: ignore[index]
        entry["same_digest"] = len({r["digest"] for form in runs[case].values() for r in form}) == 1
        report[case] = entry
    report["load_average_1_5_15_min"] = {"before": [round(x, 2) for x in load_before],
                                         "after": [round(x, 2) for x in os.getloadavg()]}
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
