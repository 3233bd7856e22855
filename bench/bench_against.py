"""Benchmarks of this tree against an earlier commit, measured in the same run; prints JSON.

The earlier commit is exported (`git archive`) to a temporary folder, and the model benchmark
(`bench_model.py`) and the controller and in-process engine benchmark (`bench_control.py`) run in
both trees by turns, each tree with its own code on the path and this interpreter. Each figure is
the median over the rounds; the ratio is this tree's figure over the earlier one's, written so that
a ratio above 1 is always slower (times as they are, real-time factors inverted).

Run: python bench/bench_against.py --base REV [--rounds 3] [--repeat 5]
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
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# (program, JSON path to a figure, True where larger is faster)
FIGURES = (
    ("bench_model.py", ("results", "rk4_step", "median_us"), False),
    ("bench_model.py", ("results", "ll_model", "median_us"), False),
    ("bench_model.py", ("results", "lpsi_model", "median_us"), False),
    ("bench_control.py", ("micro", "smc_step", "median_us"), False),
    ("bench_control.py", ("micro", "gain_bound", "median_us"), False),
    ("bench_control.py", ("engine", "paper_straight_120s", "real_time_factor"), True),
    ("bench_control.py", ("engine", "wedge_20_120s", "real_time_factor"), True),
)


def export(rev: str, into: Path) -> Path:
    """The tree of `rev`, unpacked under `into`."""
    archive = into / "base.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive), rev], check=True)
    tree = into / "base"
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter="data")
    return tree


def run_bench(tree: Path, program: str, repeat: int) -> dict[str, object]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, str(tree / "bench" / program), "--repeat", str(repeat)], cwd=tree, env=env,
                         capture_output=True, text=True, check=True, timeout=1800).stdout
    result: dict[str, object] = json.loads(out)
    return result


def figure(report: dict[str, object], path: tuple[str, ...]) -> float:
    node: object = report
    for key in path:
        assert isinstance(node, dict)
        node = node[key]
    assert isinstance(node, int | float)
    return float(node)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="the commit to compare against")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    base_rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", args.base], capture_output=True, text=True,
                              check=True).stdout.strip()
    programs = sorted({p for p, _, _ in FIGURES})
    samples: dict[str, dict[str, list[float]]] = {"base": {}, "this": {}}
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"base": export(base_rev, Path(tmp)), "this": ROOT}
        for _ in range(args.rounds):
            for program in programs:
                for side in ("base", "this"):
                    report = run_bench(trees[side], program, args.repeat)
                    for prog, path, _ in FIGURES:
                        if prog == program:
                            samples[side].setdefault("/".join(path), []).append(figure(report, path))
    figures = {}
    for _, path, faster_is_larger in FIGURES:
        name = "/".join(path)
        base, this = statistics.median(samples["base"][name]), statistics.median(samples["this"][name])
        slower = base / this if faster_is_larger else this / base
        figures[name] = {"base": base, "this": this, "slowdown": slower, "within_10_percent": slower <= 1.10}
    print(json.dumps({
        "benchmark": "against-base",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "processor": platform.machine(), "cpus": os.cpu_count()},
        "base": base_rev, "rounds": args.rounds, "figures": figures,
        "all_within_10_percent": all(f["within_10_percent"] for f in figures.values()),
    }, indent=2))


if __name__ == "__main__":
    main()
