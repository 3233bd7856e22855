"""How fast the children of a launcher stop when it is stopped or killed; prints JSON.

Target (issue 13): when `swarm sim run --engine processes` or `swarm fleet up` is killed with
SIGKILL, every child it started has exited within 5 s. For each launcher and round this starts the
launcher (paper-straight; the run in lockstep), waits until every child runs (and, for the run,
its recording grows), then sends one signal to the launcher alone and times, from the signal, until
the last child has exited. The baseline, measured in the same session: SIGTERM, on which the
launcher stops its children itself (SIGTERM to each, routers last); on SIGKILL nobody stops them
and each child sees its lifeline break. Children are found by pid from /proc; nothing is killed by
name. Run: python bench/bench_hygiene.py [--rounds 3]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from swarm.runtime.processes import children_of, free_port, running  # noqa: E402

EXAMPLE = ROOT / "formation_config" / "examples" / "paper-straight.toml"


def wait(cond, timeout_s: float, step_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(step_s)
    return cond()


def one(launcher: str, sig: signal.Signals, work: Path) -> dict[str, float | int]:
    """Start `launcher`, signal it once it runs, and time its children's exit."""
    if launcher == "sim run":
        args = ["sim", "run", "paper-straight", "--engine", "processes", "--out", str(work / "run")]
        count = 7  # router, recorder, supervisor, L1, L2, F1, world
    else:
        args = ["fleet", "up", str(EXAMPLE), "--port", str(free_port())]
        count = 5  # router, supervisor, L1, L2, F1
    p = subprocess.Popen([sys.executable, "-m", "swarm", *args], cwd=ROOT, stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kids: set[int] = set()
    try:
        if not wait(lambda: len(children_of(p.pid)) == count, 60.0, 0.05):
            raise RuntimeError(f"{launcher}: its children did not all start")
        kids = children_of(p.pid)
        recording = work / "run" / "run.mcap"
        if launcher == "sim run" and not wait(lambda: recording.is_file() and recording.stat().st_size > 150_000,
                                              90.0, 0.05):
            raise RuntimeError("sim run: the recording did not grow")
        if launcher == "fleet up":
            time.sleep(3.0)  # the vessels are up and flying (no recording to watch)
        os.kill(p.pid, sig)
        sent = time.monotonic()
        gone = wait(lambda: not any(running(k) for k in kids), 30.0, 0.005)
        took = time.monotonic() - sent
        p.wait(timeout=30)
        return {"seconds": round(took, 3), "all_gone": gone, "children": len(kids), "exit_code": p.returncode}
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)
        for pid in kids:
            if running(pid):
                os.kill(pid, signal.SIGKILL)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    results: dict[str, dict[str, object]] = {}
    load_before = os.getloadavg()[0]
    for launcher in ("sim run", "fleet up"):
        for sig in (signal.SIGTERM, signal.SIGKILL):  # the baseline first, then alternating
            results[f"{launcher} {sig.name}"] = {"runs": []}
    for _ in range(args.rounds):
        for launcher in ("sim run", "fleet up"):
            for sig in (signal.SIGTERM, signal.SIGKILL):
                with tempfile.TemporaryDirectory() as tmp:
                    runs = results[f"{launcher} {sig.name}"]["runs"]
                    assert isinstance(runs, list)
                    runs.append(one(launcher, sig, Path(tmp)))
    for entry in results.values():
        runs = entry["runs"]
        assert isinstance(runs, list)
        seconds = [r["seconds"] for r in runs]
        entry.update(median_s=statistics.median(seconds), max_s=max(seconds),
                     all_gone=all(r["all_gone"] for r in runs))
    for launcher in ("sim run", "fleet up"):
        kill, term = results[f"{launcher} SIGKILL"], results[f"{launcher} SIGTERM"]
        kill["ratio_to_sigterm"] = round(float(kill["median_s"]) / float(term["median_s"]), 2)  # type: ignore[arg-type]
    print(json.dumps({
        "bench": "hygiene", "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": f"{os.cpu_count()}-core {platform.machine()}, Python {platform.python_version()}",
        "load_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)], "target_s": 5.0,
        "rounds": args.rounds, "results": results}, indent=2))


if __name__ == "__main__":
    main()
