"""Benchmark of the in-process engine against an earlier revision of itself, in the same run; prints JSON.

Targets (issue 17): paper-straight >= 500x real time and the 20-vessel wedge >= 50x, in-process.
The baseline is the engine of `--baseline` (a git revision; default 6328732, the last before issue
17), extracted to a temporary directory and run by the same interpreter in a child process,
interleaved with the current tree's runs so that both see the same machine. Each run is a child
process of its own (a fresh interpreter, nothing cached); the figure of each case is the median
over `--repeat` runs, wall clock and CPU time, and the real-time factor is simulated over wall
seconds. The runs' rms errors are printed too: the physics did not change (paper-straight F1 0.0076 m).
The references' own cost per tick (`formation_references`) is measured for both trees as well.
This tree runs with its native build when it has a usable one (`compiled` says so; `make` builds
it, `USV_SWARM_PURE=1` runs it pure); the baseline, extracted from git, has none and runs pure.
Run: python bench/bench_engine.py [--repeat N] [--baseline REV | --baseline none]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
import timeit
from pathlib import Path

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
    import sim_harness
    import sim_harness.engine

    tree = str(Path(str(sim_harness.__file__)).parent.parent)  # a package's __init__ is never compiled
    compiled = str(sim_harness.engine.__file__).endswith(".so")  # vessel/native.py: the tree's build, if usable
    print(json.dumps({"tree": tree, "compiled": compiled, "wall_s": wall, "cpu_s": cpu, "references_us": refs * 1e6,
                      "rms_m": {k: round(v["rms_error_m"], 6) for k, v in sorted(metrics.items())[:3]}}))


def _run(tree: Path, case: str) -> dict[str, object]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
                          "import bench_engine; bench_engine.child(sys.argv[2])", str(ROOT / "bench"), case],
                         cwd=tree, env=env, capture_output=True, text=True, timeout=1800, check=False)
    if out.returncode != 0:
        raise SystemExit(f"a run of {case} in {tree} failed: {out.stderr.strip().splitlines()[-1:]}")
    got: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    if Path(str(got["tree"])).resolve() != tree.resolve():
        raise SystemExit(f"the run of {tree} imported {got['tree']}")
    return got


def _extract(rev: str, into: Path) -> None:
    archive = into / "tree.tar"
    with archive.open("wb") as f:
        got = subprocess.run(["git", "-C", str(ROOT), "archive", rev], stdout=f, check=False, stderr=subprocess.PIPE)
    if got.returncode != 0:
        raise SystemExit(f"no revision {rev!r} in {ROOT}: {got.stderr.decode().strip()}")
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")


def _summary(runs: list[dict[str, object]], simulated: float) -> dict[str, object]:
    wall = statistics.median(float(r["wall_s"]) for r in runs)
    return {"wall_s": wall, "cpu_s": statistics.median(float(r["cpu_s"]) for r in runs),
            "real_time_factor": simulated / wall,
            "best_real_time_factor": simulated / min(float(r["wall_s"]) for r in runs),
            "references_us_per_tick": statistics.median(float(r["references_us"]) for r in runs),
            "rms_m": runs[0]["rms_m"], "compiled": all(bool(r["compiled"]) for r in runs)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--baseline", default="6328732", help="a git revision, or none")
    args = parser.parse_args()
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench-engine-") as tmp:
        base = None
        if args.baseline != "none":
            _extract(args.baseline, Path(tmp))
            base = Path(tmp) / "tree"
        results: dict[str, dict[str, list[dict[str, object]]]] = {c: {"current": [], "baseline": []} for c in CASES}
        for _ in range(max(1, args.repeat)):
            for case in CASES:
                results[case]["current"].append(_run(ROOT, case))
                if base is not None:
                    results[case]["baseline"].append(_run(base, case))
    engine = {}
    for case, simulated in CASES.items():
        cur = _summary(results[case]["current"], simulated)
        entry: dict[str, object] = {"current": cur}
        if base is not None:
            old = _summary(results[case]["baseline"], simulated)
            entry["baseline"] = old
            entry["speed_up_wall"] = float(old["wall_s"]) / float(cur["wall_s"])
            entry["speed_up_cpu"] = float(old["cpu_s"]) / float(cur["cpu_s"])
            entry["references_speed_up"] = (float(old["references_us_per_tick"])
                                            / float(cur["references_us_per_tick"]))
        engine[case] = entry
    report = {
        "benchmark": "inprocess-engine",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "processor": platform.machine(),
                    "cpus": os.cpu_count(), "system": platform.system()},
        "load_average_1_5_15_min": {"before": [round(x, 2) for x in load_before],
                                    "after": [round(x, 2) for x in os.getloadavg()]},
        "baseline": args.baseline, "repeat": args.repeat, "targets_real_time_factor": TARGETS,
        "engine": engine,
        "met": {c: float(engine[c]["current"]["real_time_factor"]) >= TARGETS[c]
                for c in CASES},
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
