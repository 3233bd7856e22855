"""Benchmark of the in-process engine, pure Python and the compiled wheel side by side in one run; prints JSON.

Targets (issue 17): paper-straight >= 500x real time and the 20-vessel wedge >= 50x, in-process.
The sides (bench/sides.py): `pure`, this tree in `.venv`; `compiled`, the wheel `make fast`
installs into `.venv-fast` (its per-tick modules compiled with mypyc), left out with a note when
there is none; and with `--baseline REV` an earlier revision of the tree (extracted by `git
archive`, run pure by this interpreter). Each run is a child process of its own (a fresh
interpreter, nothing cached) in its side's interpreter, the sides by turns so that all see the
same machine; the figure of each case is the median over `--repeat` runs, wall clock and CPU
time, and the real-time factor is simulated over wall seconds. The runs' rms errors are printed
too (paper-straight F1 0.0076 m): every side must give the same. The references' own cost per
tick (`formation_references`) is measured on each side as well.
Run: python bench/bench_engine.py [--repeat N] [--baseline REV]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import tarfile
import tempfile
import time
import timeit
from pathlib import Path

import sides

ROOT = Path(__file__).resolve().parent.parent
CASES = {"paper_straight_120s": 120.0, "wedge_20_120s": 120.0}
TARGETS = {"paper_straight_120s": 500.0, "wedge_20_120s": 50.0}


def _formation(case: str):
    from formation_config.fileformat import formation_from_mapping
    from formation_config.shapes import generate
    from sim_harness.scenarios import built_in

    straight = built_in("paper-straight")
    if case == "paper_straight_120s":
        return straight.formation, straight.environment
    wedge = formation_from_mapping({"fleet": "wedge-20", "rate_hz": 20.0, **generate("wedge", 20, 3.0)}, "wedge-20")
    return wedge, straight.environment


def child(case: str) -> None:
    """One run of `case` in this interpreter (whichever tree is first on sys.path)."""
    from formation_config.references import formation_references
    from sim_harness.engine import RunSettings, run
    from sim_harness.metrics import run_metrics

    formation, env = _formation(case)
    refs = min(timeit.repeat(lambda: formation_references(formation, 37.3), number=200, repeat=3)) / 200
    wall0, cpu0 = time.perf_counter(), time.process_time()
    result = run(formation, RunSettings(duration_s=CASES[case], environment=env))
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    metrics = run_metrics(result)
    import sides

    print(json.dumps({"wall_s": wall, "cpu_s": cpu, "references_us": refs * 1e6, "imported": sides.imported(),
                      "rms_m": {k: round(v["rms_error_m"], 6) for k, v in sorted(metrics.items())[:3]}}))


def _extract(rev: str, into: Path) -> None:
    archive = into / "tree.tar"
    with archive.open("wb") as f:
        got = subprocess.run(["git", "-C", str(ROOT), "archive", rev], stdout=f, check=False, stderr=subprocess.PIPE)
    if got.returncode != 0:
        raise SystemExit(f"no revision {rev!r} in {ROOT}: {got.stderr.decode().strip()}")
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")


def _summary(runs: list[dict[str, object]], simulated: float) -> dict[str, object]:
    wall = statistics.median(float(r["wall_s"]) for r in runs)  # type: ignore[arg-type]
    return {"wall_s": wall, "cpu_s": statistics.median(float(r["cpu_s"]) for r in runs),  # type: ignore[arg-type]
            "real_time_factor": simulated / wall,
            "best_real_time_factor": simulated / min(float(r["wall_s"]) for r in runs),  # type: ignore[arg-type]
            "references_us_per_tick": statistics.median(float(r["references_us"]) for r in runs),  # type: ignore[arg-type]
            "rms_m": runs[0]["rms_m"], "same_rms_every_run": all(r["rms_m"] == runs[0]["rms_m"] for r in runs)}


def _ratios(fast: dict[str, object], slow: dict[str, object]) -> dict[str, float]:
    """How many times as fast `fast` ran as `slow`: wall clock, CPU, the references."""
    return {"wall": float(slow["wall_s"]) / float(fast["wall_s"]),  # type: ignore[arg-type]
            "cpu": float(slow["cpu_s"]) / float(fast["cpu_s"]),  # type: ignore[arg-type]
            "references": float(slow["references_us_per_tick"]) / float(fast["references_us_per_tick"])}  # type: ignore[arg-type]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--baseline", default="none", help="a git revision to run as a third side, or none")
    args = parser.parse_args()
    load_before = os.getloadavg()
    started = time.monotonic()
    notes = []
    with tempfile.TemporaryDirectory(prefix="bench-engine-") as tmp:
        runs = [sides.pure()]
        fast = sides.compiled()
        if fast is None:
            notes.append(sides.MISSING)
        else:
            runs.append(fast)
        if args.baseline != "none":
            _extract(args.baseline, Path(tmp))
            runs.append(sides.baseline(Path(tmp) / "tree", args.baseline))
        results: dict[str, dict[str, list[dict[str, object]]]] = {c: {s.name: [] for s in runs} for c in CASES}
        imported: dict[str, object] = {}
        for _ in range(max(1, args.repeat)):
            for case in CASES:
                for side in runs:
                    got = sides.run(side, "bench_engine", "child", case)
                    imported[side.name] = got["imported"]
                    results[case][side.name].append(got)
    engine: dict[str, dict[str, object]] = {}
    for case, simulated in CASES.items():
        entry: dict[str, object] = {s.name: _summary(results[case][s.name], simulated) for s in runs}
        if fast is not None:
            entry["compiled_over_pure"] = _ratios(entry["compiled"], entry["pure"])  # type: ignore[arg-type]
        for side in runs[1:]:
            if side.name.startswith("baseline"):
                entry["pure_over_baseline"] = _ratios(entry["pure"], entry[side.name])  # type: ignore[arg-type]
        entry["same_rms_on_every_side"] = len({json.dumps(e["rms_m"]) for e in entry.values()  # type: ignore[index]
                                               if isinstance(e, dict) and "rms_m" in e}) == 1
        engine[case] = entry
    report: dict[str, object] = {
        "benchmark": "inprocess-engine",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "processor": platform.machine(),
                    "cpus": os.cpu_count(), "system": platform.system()},
        "load_average_1_5_15_min": {"before": [round(x, 2) for x in load_before],
                                    "after": [round(x, 2) for x in os.getloadavg()]},
        "elapsed_s": round(time.monotonic() - started, 1),
        "sides": imported, "baseline": args.baseline, "repeat": args.repeat, "targets_real_time_factor": TARGETS,
        "engine": engine,
        "met": {c: {s.name: float(engine[c][s.name]["real_time_factor"]) >= TARGETS[c]  # type: ignore[index]
                    for s in runs} for c in CASES},
    }
    if fast is not None:
        matches, differs = sides.wheel_matches_tree(str(imported["compiled"]["packages"]))  # type: ignore[index]
        report["wheel_matches_tree"] = matches
        if differs:
            report["wheel_differs_at"] = differs
    if notes:
        report["notes"] = notes
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
