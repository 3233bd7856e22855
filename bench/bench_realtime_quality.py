"""Real-time control quality, each figure beside a baseline of the same run; prints JSON.

The test suite asserts what holds on any machine of a real-time run (modes reached, messages
flowing, fresh leaders, teardown); how well a real-time fleet flies depends on the CPU the machine
has left, so it is measured here instead:

- `fleet_up`: `swarm fleet up` of paper-straight with a 2 N side force (local hulls, wall clock):
  F1's rms error from 20 s after its entry into formation over 15 s of telemetry, and the share of
  that window out of formation. Baseline: the in-process engine on paper-straight under the same
  steady force (exact, no clock; no gusts, waves or noise, as the local hulls have none) over the
  same window after its own entry: the figure the real-time run would reach with no lost time.
- `hil`: paper-straight in real time with F1 through the card emulator and NMEA over UDP against
  the same run with `--io world`, side by side (issue 7's figure: the difference of their rms
  errors and the rms gap between F1's two tracks after 11 s; target 0.05 m).
- `huge_put`: three 100 MiB puts straight onto a follower's port on its leader's state key: its
  peak resident memory, and the seconds of its telemetry out of formation during and after the
  puts. Baseline: the CPU a bare zenoh subscriber spends per delivered sample at that moment
  (`bench_processes.delivery_cpu`), which says how loaded the machine was.

Run: python bench/bench_realtime_quality.py [--only fleet_up,hil,huge_put] [--hil-s 45]
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from formation_config.fileformat import load_formation  # noqa: E402
from sim_harness.engine import MODES, RunSettings, run  # noqa: E402
from sim_harness.environment import EnvironmentSpec  # noqa: E402
from sim_harness.launcher import run_processes  # noqa: E402
from sim_harness.ticks import load_run  # noqa: E402
from swarm.runtime.processes import free_port, wait_for_port  # noqa: E402
from swarm.runtime.session import SessionOptions  # noqa: E402
from swarm.wire import codec, keys  # noqa: E402
from vessel.control.modes import Mode  # noqa: E402

STRAIGHT = ROOT / "formation_config" / "examples" / "paper-straight.toml"
SIDE_FORCE_N = 2.0
HUGE_B = 100 * 2**20


def wait(cond: Any, timeout_s: float, step_s: float = 0.1) -> bool:
    from swarm.testing import wait_until

    return wait_until(cond, timeout_s, step_s)


def rms(values: list[float]) -> float:
    return math.sqrt(sum(e * e for e in values) / len(values)) if values else math.nan


def fleet_up() -> dict[str, Any]:
    """F1's error in a real-time `swarm fleet up`, and the in-process engine's under the same force."""
    port = free_port()
    launcher = subprocess.Popen([sys.executable, "-m", "swarm", "fleet", "up", str(STRAIGHT), "--port", str(port),
                                 "--side-force-n", str(SIDE_FORCE_N), "--duration", "120"], cwd=ROOT,
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    samples: list[codec.Telemetry] = []
    try:
        with SessionOptions(connect=(f"tcp/127.0.0.1:{port}",)).open() as session:
            sub = session.declare_subscriber(keys.telemetry("paper-straight", "F1"), lambda s: samples.append(
                codec.decode(s.payload.to_bytes(), "T", "F1")))
            entered = wait(lambda: any(s.mode == "formation" for s in samples), 90.0)
            entry = next((s.t for s in samples if s.mode == "formation"), math.nan)
            wait(lambda: bool(samples) and samples[-1].t > entry + 35.0, 90.0)
            sub.undeclare()
    finally:
        launcher.send_signal(signal.SIGINT)
        launcher.wait(timeout=30)
    window = [s for s in samples if entry + 20.0 < s.t <= entry + 35.0]
    errors = [s.error_m for s in window if math.isfinite(s.error_m)]
    # The same boats with no lost time: the in-process engine, a steady force as the local hulls
    # have (no gusts, no waves, no sensor noise), over the same window after its own entry.
    steady = EnvironmentSpec(SIDE_FORCE_N, gust_fraction=0.0, wave_fraction=0.0)
    f1 = run(load_formation(STRAIGHT), RunSettings(duration_s=60.0, environment=steady, noise=False)).series["F1"]
    flying = np.isin(f1["mode"], [MODES.index(Mode.FORMATION)])
    start = float(f1["t"][np.argmax(flying)])
    same = (f1["t"] > start + 20.0) & (f1["t"] <= start + 35.0)
    return {"entered_formation": entered, "window_samples": len(window), "rms_error_m": rms(errors),
            "out_of_formation_share": (sum(s.mode != "formation" for s in window) / len(window)) if window else None,
            "baseline_inprocess_rms_error_m": rms([float(e) for e in f1["error"][same]]),
            "baseline_inprocess_entry_s": start, "target_rms_m": 0.15}


def hil(seconds: float) -> dict[str, Any]:
    """paper-straight with F1 through the card emulator beside the same run with --io world."""
    from concurrent.futures import ThreadPoolExecutor

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        args = ["--duration", f"{seconds:g}"]
        with ThreadPoolExecutor(max_workers=1) as pool:
            beside = pool.submit(run_processes, "paper-straight", folder / "world", "realtime", args, quiet=True)
            card = run_processes("paper-straight", folder / "hil", "realtime", args, quiet=True, hil=("F1",))
            world = beside.result(timeout=300)
        a, b = load_run(folder / "hil").result.series["F1"], load_run(folder / "world").result.series["F1"]
    n = min(len(a["t"]), len(b["t"]))
    after = a["t"][:n] >= 11.0
    gap = np.hypot(a["px"][:n] - b["px"][:n], a["py"][:n] - b["py"][:n])[after]
    w, h = world["followers"]["F1"], card["followers"]["F1"]
    return {"duration_s": seconds, "hil_rms_error_m": h["rms_error_m"], "world_rms_error_m": w["rms_error_m"],
            "rms_difference_m": abs(h["rms_error_m"] - w["rms_error_m"]),
            "track_gap_rms_m": float(np.sqrt(np.mean(gap**2))), "target_m": 0.05}


ONE = ('fleet = "chain"\nrate_hz = 20.0\n[[leaders]]\nid = "L1"\ntrajectory = "line"\nspeed_mps = 0.5\n'
       'start = { x_m = 0.0, y_m = 0.0 }\n[[vessels]]\nid = "F1"\n'
       'follow = { scheme = "l-psi", leader = "L1", l_m = 3.0, psi_deg = 180.0 }\n')


def rss_bytes(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    return 0


def huge_put() -> dict[str, Any]:
    """Three 100 MiB puts onto F1's port: F1's peak memory and its seconds out of formation."""
    import zenoh
    from bench_processes import delivery_cpu

    machine = delivery_cpu(None, seconds=3.0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "one.toml"
        path.write_text(ONE)
        hub_port, f1_port = free_port(), free_port()
        hub_port = hub_port if hub_port != f1_port else free_port((f1_port,))
        endpoint = f"tcp/127.0.0.1:{hub_port}"
        procs: list[subprocess.Popen[bytes]] = []
        telemetry: list[codec.Telemetry] = []
        with SessionOptions(listen=(endpoint,), connect=()).open() as hub:
            def spawn(*args: str) -> None:
                procs.append(subprocess.Popen([sys.executable, "-m", "swarm", *args, "--connect", endpoint], cwd=ROOT,
                                              stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                              stderr=subprocess.DEVNULL))
            try:
                spawn("leader", "run", "--formation", str(path), "--id", "L1")
                spawn("vessel", "run", "--formation", str(path), "--id", "F1", "--auto-start", "--listen",
                      f"tcp/127.0.0.1:{f1_port}")
                sub = hub.declare_subscriber(keys.telemetry("chain", "F1"), lambda s: telemetry.append(
                    codec.decode(s.payload.to_bytes(), "T", "F1")))
                ready = wait_for_port(f1_port, 30.0) and wait(
                    lambda: bool(telemetry) and telemetry[-1].mode == "formation", 90.0)
                before, peak = rss_bytes(procs[1].pid), [0]
                stop = threading.Event()

                def sample() -> None:
                    while not stop.is_set():
                        peak[0] = max(peak[0], rss_bytes(procs[1].pid))
                        stop.wait(0.005)

                sampler = threading.Thread(target=sample, daemon=True)
                sampler.start()
                conf = zenoh.Config()
                for key, value in (("mode", "peer"), ("scouting/multicast/enabled", False),
                                   ("listen/endpoints", []), ("connect/endpoints", [f"tcp/127.0.0.1:{f1_port}"])):
                    conf.insert_json5(key, json.dumps(value))
                with zenoh.open(conf) as intruder:
                    publisher = intruder.declare_publisher(keys.state("chain", "L1"),
                                                           congestion_control=zenoh.CongestionControl.BLOCK)
                    wait(lambda: publisher.matching_status.matching, 10.0, 0.02)
                    mark = len(telemetry)
                    started = time.monotonic()
                    for _ in range(3):
                        publisher.put(b"\x93" * HUGE_B)
                    put_s = time.monotonic() - started
                    wait(lambda: len(telemetry) >= mark + 25, 30.0)  # 5 s of telemetry at 5 Hz after the puts
                    publisher.undeclare()
                stop.set()
                sampler.join(timeout=5)
                sub.undeclare()
            finally:
                for p in procs:
                    p.terminate()
                    p.wait(timeout=10)
    after = telemetry[mark:]
    period = 1.0 / 5.0
    return {"ready": ready, "puts_wall_s": put_s, "rss_before_mb": before / 1e6, "rss_peak_mb": peak[0] / 1e6,
            "out_of_formation_s": sum(t.mode != "formation" for t in after) * period,
            "modes_after": sorted({t.mode for t in after}), "baseline_bare_delivery_cpu_us": machine}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="fleet_up,hil,huge_put", help="which measurements, comma-separated")
    parser.add_argument("--hil-s", type=float, default=45.0, help="each hardware-in-the-loop run's duration [s]")
    args = parser.parse_args()
    chosen = [x.strip() for x in args.only.split(",") if x.strip()]
    unknown = sorted(set(chosen) - {"fleet_up", "hil", "huge_put"})
    if unknown:
        print(f"bench_realtime_quality: --only names no measurement {unknown[0]!r} (fleet_up, hil, huge_put)",
              file=sys.stderr)
        raise SystemExit(2)
    report: dict[str, Any] = {"date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                              "machine": platform.platform(), "cpus": os.cpu_count(), "load": os.getloadavg()}
    for name in chosen:
        report[name] = {"fleet_up": fleet_up, "hil": lambda: hil(args.hil_s), "huge_put": huge_put}[name]()
    print(json.dumps(report, indent=1, default=float))


if __name__ == "__main__":
    main()
