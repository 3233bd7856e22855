"""Whether this tree's in-process runs equal a base tree's to the bit, every recorded channel; prints JSON.

A speed-up of the engine or the control path must leave every number the same. This runs the same
cases in this tree and in `--baseline` (a git revision, extracted by `git archive`), each in a
child process of its own, and compares every channel of every vessel's series as bytes: 60 s of
paper-straight and of the 7-vessel wedge (`formation_config.shapes.generate("wedge", 7, 3.0)`),
and with `--more` 80 s of paper-circle, 60 s of paper-zigzag, the wedge with a vessel killed at
35 s (its followers repair the graph) and the wedge with no observer, no smoothing and no noise.
Run: python bench/same_results.py [--baseline REV] [--more]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from bench_engine import _extract

ROOT = Path(__file__).resolve().parent.parent


def _cases(more: bool):  # type: ignore[no-untyped-def]
    from formation_config.fileformat import formation_from_mapping
    from formation_config.shapes import generate
    from sim_harness.engine import RunSettings
    from sim_harness.environment import Event
    from sim_harness.scenarios import built_in

    straight = built_in("paper-straight")
    wedge = formation_from_mapping({"fleet": "wedge-7", "rate_hz": 20.0, **generate("wedge", 7, 3.0)}, "wedge-7")
    cases = {"paper-straight": (straight.formation, RunSettings(duration_s=60.0, environment=straight.environment)),
             "wedge-7": (wedge, RunSettings(duration_s=60.0, environment=straight.environment))}
    if more:
        circle, zigzag = built_in("paper-circle"), built_in("paper-zigzag")
        cases["paper-circle"] = (circle.formation, RunSettings(duration_s=80.0, environment=circle.environment))
        cases["paper-zigzag"] = (zigzag.formation, RunSettings(duration_s=60.0, environment=zigzag.environment))
        cases["wedge-7-kill"] = (wedge, RunSettings(duration_s=60.0, environment=straight.environment,
                                                    events=(Event(at_s=35.0, kill=wedge.vessels[1].id),)))
        cases["wedge-7-plain"] = (wedge, RunSettings(duration_s=40.0, environment=straight.environment,
                                                     observer=False, smoothing=False, noise=False))
    return cases


def record(out: str, more: str) -> None:
    """Run the cases in this interpreter (whichever tree is first on sys.path); save every channel."""
    from sim_harness.engine import run

    arrays = {}
    for name, (formation, settings) in _cases(more == "1").items():
        for vid, channels in run(formation, settings).series.items():
            for channel, values in channels.items():
                arrays[f"{name}/{vid}/{channel}"] = values
    np.savez(out, **arrays)


def _record(tree: Path, out: Path, more: bool) -> None:
    got = subprocess.run([sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); import same_results; "
                          "same_results.record(*sys.argv[2:])", str(ROOT / "bench"), str(out), "1" if more else "0"],
                         cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)}, capture_output=True, text=True,
                         timeout=1800, check=False)
    if got.returncode != 0:
        raise SystemExit(f"the runs in {tree} failed: {got.stderr.strip().splitlines()[-1:]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="5ae1fda", help="a git revision")
    parser.add_argument("--more", action="store_true", help="four more cases (circle, zigzag, a kill, no filters)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="same-results-") as tmp:
        _extract(args.baseline, Path(tmp))
        _record(ROOT, Path(tmp) / "current.npz", args.more)
        _record(Path(tmp) / "tree", Path(tmp) / "baseline.npz", args.more)
        current, baseline = np.load(Path(tmp) / "current.npz"), np.load(Path(tmp) / "baseline.npz")
        cases: dict[str, dict[str, object]] = {}
        for key in sorted(set(current.files) | set(baseline.files)):
            case = cases.setdefault(key.split("/", 1)[0], {"channels": 0, "values": 0, "differ": []})
            a = current[key] if key in current.files else None
            b = baseline[key] if key in baseline.files else None
            case["channels"] = int(case["channels"]) + 1  # type: ignore[call-overload]
            case["values"] = int(case["values"]) + (0 if a is None else a.size)  # type: ignore[call-overload]
            if a is None or b is None or a.shape != b.shape or a.tobytes() != b.tobytes():
                case["differ"].append(key.split("/", 1)[1])  # type: ignore[attr-defined]
    print(json.dumps({"benchmark": "same-results", "baseline": args.baseline, "cases": cases,
                      "identical": all(not c["differ"] for c in cases.values())}, indent=2))


if __name__ == "__main__":
    main()
