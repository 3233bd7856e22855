"""Benchmark of the per-vessel control path alone (`ControlStack.tick`) against a base tree; prints JSON.

The control stacks' inputs are captured from an in-process run (every call of `ControlStack.tick`
of paper-straight, 60 s, and of the 20-vessel wedge, 20 s: the measured states, the leaders as seen,
the commands), then replayed on fresh stacks, built as the engine builds them, in this tree and in
`--baseline` (a git revision, extracted by `git archive`), by turns, each replay a fresh child
process. Each figure is the least CPU time a tick over `--repeat` replays. The replays' outputs
(mode, command, tracking, disturbance estimate, desired point, reference of every tick) are hashed:
the two trees must give the same digest, the control path's results to the bit. Both trees run
pure Python (the capture patches `ControlStack.tick`, which a compiled engine would call directly).
Run: python bench/bench_stack.py [--repeat N] [--baseline REV]
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import os
import pickle
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_engine import _extract

ROOT = Path(__file__).resolve().parent.parent
CASES = {"paper_straight_60s": 60.0, "wedge_20_20s": 20.0}


def _formation(case: str):  # type: ignore[no-untyped-def]
    from formation_config.fileformat import formation_from_mapping
    from formation_config.shapes import generate
    from sim_harness.scenarios import built_in

    straight = built_in("paper-straight")
    if case.startswith("paper_straight"):
        return straight.formation, straight.environment
    return formation_from_mapping({"fleet": "wedge-20", "rate_hz": 20.0, **generate("wedge", 20, 3.0)},
                                  "wedge-20"), straight.environment


def capture(case: str, out: str) -> None:
    """Run `case` in this interpreter and pickle every stack tick's arguments, in order."""
    import vessel.control.stack as stack
    from sim_harness.engine import RunSettings, run

    formation, env = _formation(case)
    calls: list[tuple[int, tuple[object, ...], dict[str, object]]] = []
    index: dict[int, int] = {}
    tick = stack.ControlStack.tick

    def recording(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        calls.append((index.setdefault(id(self), len(index)), args, kwargs))
        return tick(self, *args, **kwargs)

    stack.ControlStack.tick = recording  # type: ignore[method-assign]
    run(formation, RunSettings(duration_s=CASES[case], environment=env))
    Path(out).write_bytes(pickle.dumps(calls))


def replay(case: str, calls_file: str) -> None:
    """Replay the captured ticks on fresh stacks; print the CPU time a tick and the outputs' digest."""
    from sim_harness.engine import RunSettings, controllers

    formation, env = _formation(case)
    calls = pickle.loads(Path(calls_file).read_bytes())  # written by `capture` above
    stacks = list(controllers(formation, RunSettings(environment=env)).values())
    reports = []
    cpu0 = time.process_time()
    for i, args, kwargs in calls:
        reports.append(stacks[i].tick(*args, **kwargs))
    cpu = time.process_time() - cpu0
    digest = hashlib.sha256(repr([(r.mode, r.command, r.output.tracking, r.disturbance, r.desired_point,
                                   r.reference) for r in reports]).encode()).hexdigest()[:16]
    tree = str(Path(str(sys.modules["vessel"].__file__)).parents[1])  # a package's __init__ is never compiled
    print(json.dumps({"tree": tree, "us_per_tick": 1e6 * cpu / len(calls), "ticks": len(calls), "digest": digest}))


def _child(tree: Path, *args: str) -> dict[str, object]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); import bench_stack; "
                          f"bench_stack.{args[0]}(*sys.argv[2:])", str(ROOT / "bench"), *args[1:]],
                         cwd=tree, env=env, capture_output=True, text=True,
                         timeout=900, check=False)
    if out.returncode != 0:
        raise SystemExit(f"{args[0]} of {args[1]} in {tree} failed: {out.stderr.strip().splitlines()[-1:]}")
    lines = out.stdout.strip().splitlines()
    got: dict[str, object] = json.loads(lines[-1]) if lines else {}
    if "tree" in got and Path(str(got["tree"])).resolve() != tree.resolve():
        raise SystemExit(f"the replay in {tree} imported {got['tree']}")
    return got


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--baseline", default="5ae1fda", help="a git revision")
    args = parser.parse_args()
    load_before = os.getloadavg()
    report: dict[str, object] = {}
    with tempfile.TemporaryDirectory(prefix="bench-stack-") as tmp:
        _extract(args.baseline, Path(tmp))
        base = Path(tmp) / "tree"
        for case in CASES:
            calls = str(Path(tmp) / f"{case}.pickle")
            _child(ROOT, "capture", case, calls)
            runs: dict[str, list[dict[str, object]]] = {"current": [], "baseline": []}
            for _ in range(max(1, args.repeat)):
                runs["current"].append(_child(ROOT, "replay", case, calls))
                runs["baseline"].append(_child(base, "replay", case, calls))
            best = {k: min(float(r["us_per_tick"]) for r in v) for k, v in runs.items()}
            digests = {k: sorted({str(r["digest"]) for r in v}) for k, v in runs.items()}
            report[case] = {"ticks": runs["current"][0]["ticks"], "us_per_tick": best,
                            "speed_up": best["baseline"] / best["current"], "digests": digests,
                            "identical": digests["current"] == digests["baseline"] and len(digests["current"]) == 1}
    print(json.dumps({
        "benchmark": "control-stack-replay",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "processor": platform.machine(), "cpus": os.cpu_count()},
        "load_average_1_5_15_min": {"before": [round(x, 2) for x in load_before],
                                    "after": [round(x, 2) for x in os.getloadavg()]},
        "baseline": args.baseline, "repeat": args.repeat, "cases": report}, indent=2))


if __name__ == "__main__":
    main()
