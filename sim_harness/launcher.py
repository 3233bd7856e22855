"""`swarm sim run SCENARIO --engine processes`: the whole fleet as processes over Zenoh.

The launcher starts a router on a free loopback port, the recorder, the supervisor, every virtual
leader, every vessel (`--io world`) and the world; shows progress; when the world is done it stops
the rest and reads the world's metrics. If any process dies first it says which and how, tears the
others down and exits non-zero. Children are ended by pid (SIGTERM, then SIGKILL after a grace
period); none is left behind.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from contextlib import ExitStack
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from sim_harness.scenarios import BUILT_INS, load_scenario
from swarm.fleet import free_port, terminate, wait_for_port
from vessel.errors import InputError


@dataclass
class Child:
    name: str
    argv: list[str]
    process: subprocess.Popen[bytes] | None = None
    log: Any = None

    def start(self, log_dir: Path) -> None:
        self.log = (log_dir / f"{self.name}.log").open("wb")
        self.process = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=self.log,
                                        stderr=subprocess.STDOUT, start_new_session=True)

    def tail(self, lines: int = 5) -> str:
        if self.log is None:
            return ""
        self.log.flush()
        text = Path(self.log.name).read_text(errors="replace").strip().splitlines()
        return " | ".join(text[-lines:])


@dataclass
class Launch:
    scenario: str
    out: Path
    clock: str = "lockstep"
    run_args: list[str] = field(default_factory=list)
    children: list[Child] = field(default_factory=list)

    def formation_path(self, stack: ExitStack) -> Path:
        if self.scenario in BUILT_INS:
            ref = resources.files("formation_config").joinpath(f"examples/{BUILT_INS[self.scenario][0]}")
            return Path(stack.enter_context(resources.as_file(ref)))
        import tomllib

        path = Path(self.scenario)
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        if "formation" in data:
            inner = Path(str(data["formation"]))
            return inner if inner.is_absolute() else path.parent / inner
        return path

    def plan(self, formation_path: Path, port: int) -> None:
        scenario = load_scenario(self.scenario)  # validates before anything starts
        f = scenario.formation
        exe = [sys.executable, "-m", "swarm"]
        link = ["--connect", f"tcp/127.0.0.1:{port}"]
        fp = str(formation_path)
        lockstep = ["--clock", self.clock]
        # A router, not a peer hub: with a hub the peers mesh directly, but a link that is not up yet
        # loses a first state and stalls lockstep at tick 0 (seen with the 7-vessel wedge).
        self.children = [Child("router", [*exe, "router", "--listen", f"tcp/127.0.0.1:{port}"]),
                         Child("recorder", [*exe, "record", "-o", str(self.out / "run.mcap"), "--formation", fp,
                                            *link]),
                         Child("supervisor", [*exe, "supervisor", "--formation", fp, *link])]
        epoch = ["--epoch", repr(time.time() + 8.0)] if self.clock == "realtime" else []
        for leader in f.leaders:
            self.children.append(Child(leader.id, [*exe, "leader", "run", "--formation", fp, "--id", leader.id,
                                                   *lockstep, *epoch, *link]))
        for vessel in f.vessels:
            self.children.append(Child(vessel.id, [*exe, "vessel", "run", "--formation", fp, "--id", vessel.id,
                                                   "--io", "world", *lockstep, "--auto-start", *link]))
        self.children.append(Child("world", [*exe, "sim", "world", self.scenario, *lockstep, *epoch, *self.run_args,
                                             "--out", str(self.out), "--wait-for", "recorder,supervisor",
                                             *link]))

    def stop(self, grace_s: float = 3.0) -> list[str]:
        killed = terminate([(c.name, c.process) for c in self.children], grace_s)
        for child in self.children:
            if child.log is not None:
                child.log.close()
        return killed


def run_processes(scenario: str, out: Path, clock: str, run_args: list[str], quiet: bool = False,
                  stop: threading.Event | None = None) -> dict[str, Any]:
    """Run the scenario as processes; returns the world's metrics (raises InputError on failure)."""
    out.mkdir(parents=True, exist_ok=True)
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    launch = Launch(scenario, out, clock, run_args)
    stop = stop or threading.Event()
    failure = None
    with ExitStack() as stack:
        port = free_port()
        launch.plan(launch.formation_path(stack), port)
        try:
            launch.children[0].start(logs)
            if not wait_for_port(port, 15.0):
                raise InputError(f"the router did not open port {port}")
            for child in launch.children[1:-1]:
                child.start(logs)
            vessels = [c for c in launch.children if c.argv[3:5] == ["vessel", "run"]]
            pids = ",".join(f"{c.name}={c.process.pid}" for c in vessels if c.process is not None)
            launch.children[-1].argv += ["--pids", pids]  # the world carries out kill events
            launch.children[-1].start(logs)
            expected = {e.kill for e in load_scenario(scenario).events if e.kill}
            world = launch.children[-1]
            started = time.monotonic()
            last_note = started
            reported: dict[str, str] = {}
            while not stop.wait(0.1):
                assert world.process is not None
                if world.process.poll() is not None:
                    if world.process.returncode != 0:
                        failure = f"the world exited with code {world.process.returncode}: {world.tail()}"
                    break
                dead = [c for c in launch.children[:-1] if c.process is not None and c.process.poll() is not None
                        and c.name not in reported and c.name not in expected]
                for c in dead:
                    assert c.process is not None
                    reported[c.name] = f"{c.name} died with code {c.process.returncode} ({c.tail(3) or 'no output'})"
                    if not quiet:
                        print(f"  {reported[c.name]}", file=sys.stderr)
                # A boat lost in real time is the fleet's problem, not the run's: it goes on (its followers
                # degrade) and is reported at the end. Without the hub, recorder or supervisor it cannot.
                infrastructure = [c for c in dead if c.name in ("router", "recorder", "supervisor")]
                if infrastructure or (dead and clock == "lockstep"):
                    failure = "; ".join(reported.values())
                    break
                if not quiet and time.monotonic() - last_note > 2.0:
                    last_note = time.monotonic()
                    print(f"  ... {last_note - started:.0f} s, {world.tail(1)}", file=sys.stderr)
            if stop.is_set() and failure is None:
                failure = "interrupted"
            if failure is None and reported:
                failure = "; ".join(reported.values())
        finally:
            killed = launch.stop()
    if killed and not quiet:
        print(f"killed after the grace period: {', '.join(killed)}", file=sys.stderr)
    if failure is not None:
        raise InputError(f"the {scenario} run failed: {failure}")
    metrics_path = out / "metrics.json"
    if not metrics_path.is_file():
        raise InputError(f"the world wrote no metrics to {metrics_path}")
    return dict(json.loads(metrics_path.read_text()))
