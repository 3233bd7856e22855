"""Benchmark of the many-process simulation; prints JSON.

Targets (issue 17): lockstep real-time factor, paper-straight >= 50x and the 7-vessel wedge >= 10x;
real time at 20 Hz, the largest fleet of vessel processes with <= 1 % missed ticks and p99 leader-
state age <= 100 ms in every run (target 40 vessels, 5 runs of 5); resident memory per vessel
process <= 60 MB.
Baselines in the same run: the in-process engine on the same scenario; the same processes and
messages on bare zenoh-python (`lockstep_floor.py`), the most this process layout reaches on the
machine at that moment; and the CPU time a bare zenoh-python subscriber spends per delivered sample;
the lockstep runs also report the most CPU cores the whole fleet used at once.
The real-time factor is taken over the world's tick loop (start-up excluded) and over the whole
launch; the lockstep runs give each process's CPU a tick. Run:
python bench/bench_processes.py [--sizes 5,10,20 | --sizes ''] [--runs 5] [--skip-lockstep]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from fleet_cpu import CpuSampler, rss_mb  # noqa: E402
from lockstep_floor import floor  # noqa: E402

from formation_config.editor import new_document, save_document  # noqa: E402
from sim_harness.engine import RunSettings, run  # noqa: E402
from sim_harness.launcher import run_processes  # noqa: E402
from sim_harness.scenarios import load_scenario  # noqa: E402
from swarm.runtime.session import LEAN_RUNTIME  # noqa: E402


def lockstep(scenario: str, duration: float, tmp: Path) -> dict[str, object]:
    """One lockstep run of `scenario`, with two baselines of the same moment: the in-process engine
    and the bare-zenoh floor of the same processes and messages (`lockstep_floor`), taken just
    after it; `rtf_to_floor` is the run's real-time factor over the floor's."""
    start = time.perf_counter()
    with CpuSampler() as cpu:
        world = run_processes(scenario, tmp / f"ls-{Path(scenario).stem}", "lockstep", ["--duration", str(duration)],
                              quiet=True)
    wall = time.perf_counter() - start
    loaded = load_scenario(scenario)
    t0 = time.perf_counter()
    run(loaded.formation, RunSettings(duration_s=duration, environment=loaded.environment))
    inproc = time.perf_counter() - t0
    bare = floor(scenario, duration)
    return {"rtf_to_floor": duration / world["loop_wall_s"] / bare["rtf_loop"], "floor": bare,
            "duration_s": duration, "launch_wall_s": wall, "loop_wall_s": world["loop_wall_s"],
            "rtf_loop": duration / world["loop_wall_s"], "rtf_launch": duration / wall,
            "inprocess_rtf": duration / inproc, "fleet_cpu_cores_busiest": cpu.busiest_cores(),
            "cpu_ms_per_tick": cpu.per_tick_ms(int(world["ticks"]), float(world["loop_wall_s"])),
            "vessel_rss_mb_peak": sorted(cpu.vessel_rss.values())[-1] if cpu.vessel_rss else None}


def delivery_cpu(runtime: str | None, seconds: float = 5.0, rate_hz: float = 1000.0) -> dict[str, float]:
    """Baseline: CPU time a bare zenoh-python subscriber spends per delivered 111-byte sample, with
    a callback on zenoh's thread that only counts (the cheapest way a sample reaches Python).
    `runtime`: the subscriber's ZENOH_RUNTIME (None: zenoh's default)."""
    import socket

    import zenoh

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    conf = zenoh.Config()
    for key, value in {"mode": "peer", "scouting/multicast/enabled": False, "scouting/delay": 50,
                       "listen/endpoints": [f"tcp/127.0.0.1:{port}"], "connect/endpoints": []}.items():
        conf.insert_json5(key, json.dumps(value))
    with zenoh.open(conf) as session:
        up = threading.Event()
        token = session.liveliness().declare_subscriber("bench/sub", lambda s: up.set(), history=True)
        env = {k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"}
        if runtime is not None:
            env["ZENOH_RUNTIME"] = runtime
        proc = subprocess.Popen([sys.executable, __file__, "--subscriber", str(port), "--seconds", str(seconds)],
                                stdout=subprocess.PIPE, text=True, env=env)
        try:
            if not up.wait(20):
                raise RuntimeError("the baseline subscriber did not come up")
            pub = session.declare_publisher("bench/x")
            payload = b"x" * 111
            end = time.monotonic() + seconds + 1.0
            while time.monotonic() < end and proc.poll() is None:
                pub.put(payload)
                time.sleep(1.0 / rate_hz)
            out, _ = proc.communicate(timeout=20)
        finally:
            token.undeclare()
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return dict(json.loads(out))


def subscriber(port: int, seconds: float) -> None:
    import zenoh

    conf = zenoh.Config()
    for key, value in {"mode": "peer", "scouting/multicast/enabled": False, "scouting/delay": 50,
                       "listen/endpoints": [], "connect/endpoints": [f"tcp/127.0.0.1:{port}"]}.items():
        conf.insert_json5(key, json.dumps(value))
    count = [0]

    def on_sample(sample: object) -> None:
        count[0] += 1

    with zenoh.open(conf) as session:
        sub = session.declare_subscriber("bench/x", zenoh.handlers.Callback(on_sample, indirect=False))
        token = session.liveliness().declare_token("bench/sub")
        while count[0] == 0:
            time.sleep(0.01)
        c0, n0, w0 = time.process_time(), count[0], time.monotonic()
        time.sleep(seconds)
        cpu, n, wall = time.process_time() - c0, count[0] - n0, time.monotonic() - w0
        token.undeclare()
        sub.undeclare()
    print(json.dumps({"samples": n, "rate_hz": n / wall, "cpu_us_per_sample": 1e6 * cpu / max(1, n)}))


def realtime(size: int, duration: float, tmp: Path) -> dict[str, object]:
    path = tmp / f"grid-{size}.toml"
    save_document(new_document(f"grid-{size}", shape="grid", count=size, spacing=3.0), path)
    memory: list[float] = []
    stop = threading.Event()

    def sample_memory() -> None:
        me = os.getpid()
        while not stop.wait(2.0):
            out = subprocess.run(["ps", "-ww", "-o", "pid=,args=", "--ppid", str(me)], capture_output=True,
                                 text=True).stdout
            for line in out.splitlines():
                pid, args = line.split(None, 1)
                if "vessel run" in args:
                    memory.append(rss_mb(int(pid)))

    sampler = threading.Thread(target=sample_memory, daemon=True)
    sampler.start()
    try:
        world = run_processes(str(path), tmp / f"rt-{size}", "realtime", ["--duration", str(duration)], quiet=True)
    finally:
        stop.set()
        sampler.join(timeout=5)
    ticks = int(world["ticks"])
    return {"vessels": size, "ticks": ticks, "missed_ticks": world["missed_ticks"],
            "missed_fraction": world["missed_ticks"] / max(1, ticks),
            "leader_age_p99_ms": None if world["leader_age_p99_s"] is None else 1e3 * world["leader_age_p99_s"],
            "vessel_rss_mb_max": max(memory) if memory else None,
            "vessel_rss_mb_median": sorted(memory)[len(memory) // 2] if memory else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="5,10,20")
    parser.add_argument("--realtime-s", type=float, default=30.0)
    parser.add_argument("--runs", type=int, default=1, help="real-time runs of each size")
    parser.add_argument("--skip-lockstep", action="store_true")
    parser.add_argument("--subscriber", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--seconds", type=float, default=5.0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.subscriber is not None:
        subscriber(args.subscriber, args.seconds)
        return
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        wedge = str(ROOT / "formation_config" / "examples" / "wedge-7.toml")
        report: dict[str, object] = {
            "benchmark": "many-process-simulation",
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "machine": {"python": platform.python_version(), "processor": platform.machine(),
                        "cpus": os.cpu_count(), "system": platform.system()},
            "targets": {"lockstep_paper_straight_rtf": 50, "lockstep_wedge_7_rtf": 10, "realtime_vessels": 40,
                        "missed_fraction": 0.01, "leader_age_p99_ms": 100, "vessel_rss_mb": 60},
            "baseline_delivery": {"zenoh_default_runtime": delivery_cpu(None),
                                  "lean_runtime": delivery_cpu(LEAN_RUNTIME)},
        }
        if not args.skip_lockstep:
            report["lockstep"] = {"paper_straight": lockstep("paper-straight", 120.0, tmp),
                                  "wedge_7": lockstep(wedge, 60.0, tmp)}
        runs = []
        for n in filter(None, args.sizes.split(",")):
            for r in range(args.runs):
                folder = tmp / f"rt-{n}-{r}"
                folder.mkdir()
                runs.append(realtime(int(n), args.realtime_s, folder))
        report["realtime"] = runs
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
