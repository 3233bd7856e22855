"""`swarm sim run SCENARIO --engine processes`: the whole fleet as processes over Zenoh.

The launcher starts, as `sim_harness.run_plan` plans them, a router on a free loopback port (printed
on stderr as a `SWARM_CONNECT=...` line, for `swarm view`, `swarm status` and `swarm cmd` to attach
to the run), the recorder, the supervisor, every virtual leader, every vessel (`--io world`) and the
world, with the link emulators and card bridges the options ask for; shows progress; when
the world is done it stops the rest and reads the world's metrics. If any process dies first it
says which and how, tears the others down and exits non-zero. Children are ended by pid (SIGTERM,
then SIGKILL after a grace period); none is left behind. SIGINT, SIGTERM and SIGHUP stop the run
the same way; if the launcher itself is killed outright, every child notices through its lifeline
(`swarm.runtime.processes.Lifeline`) and stops by itself, the recorder closing its MCAP.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from collections.abc import Callable
from contextlib import ExitStack, suppress
from pathlib import Path
from typing import Any

from sim_harness.run_plan import Launch, parse_links
from sim_harness.scenarios import load_scenario
from sim_harness.world import PROGRESS
from sim_harness.world_events import RESTART
from swarm.runtime.plan import Clock
from swarm.runtime.processes import STOP_SIGNALS, Child, Lifeline, free_port, wait_for_port
from swarm.runtime.reach import connect_line
from swarm.site import load as load_site
from vessel.errors import InputError

INFRASTRUCTURE = ("router", "recorder", "supervisor")  # the roles without which a run cannot go on


def emulator_ready(child: Child, timeout_s: float) -> bool:
    """Whether a link emulator printed 'ready' (it listens) within `timeout_s`, polled from its log;
    False as soon as it has ended."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and child.exit_code() is None:
        if child.log is None or "ready" in child.tail(1).split():
            return True
        time.sleep(0.02)
    return False


class WorldLog:
    """The world's progress from its log: the newest 'simulated T of TOTAL s' line, and the vessels
    it asks to restart ('restart ID'), read on from where the last look stopped."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.offset = 0
        self.latest: float | None = None
        self.restarts: list[str] = []  # asked for and not yet taken
        self._partial = b""

    def simulated_s(self) -> float | None:
        if self.path is None or not self.path.is_file():
            return self.latest
        with self.path.open("rb") as fh:
            fh.seek(self.offset)
            data = self._partial + fh.read()
            self.offset = fh.tell()
        *lines, self._partial = data.split(b"\n")
        for line in lines:
            words = line.decode(errors="replace").split()
            if len(words) == 5 and words[0] == PROGRESS and words[2] == "of":
                with suppress(ValueError):
                    self.latest = float(words[1])
            elif len(words) == 2 and words[0] == RESTART:
                self.restarts.append(words[1])
        return self.latest


def run_processes(scenario: str, out: Path, clock: Clock, run_args: list[str], quiet: bool = False,
                  stop: threading.Event | None = None, hil: tuple[str, ...] = (), hil_io: str = "ssc",
                  site: str | None = None, progress: Callable[[float], None] | None = None,
                  links: list[str] | None = None, vessel_args: list[str] | None = None) -> dict[str, Any]:
    """Run the scenario as processes (with the identities of `site`, a folder, if given); returns the
    world's metrics (raises InputError on failure). `progress` is told the world's simulated time as
    the run goes."""
    out.mkdir(parents=True, exist_ok=True)
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    launch = Launch(scenario, out, clock, run_args, hil=hil, hil_io=hil_io,
                    site=load_site(site).on_one_machine() if site else None,
                    vessel_args=list(vessel_args or []))
    if links:
        f = load_scenario(scenario).formation
        launch.links = parse_links(links, [v.id for v in f.vessels], [x.id for x in f.leaders])
    stop = stop or threading.Event()
    caught: list[str] = []  # the stop signals received
    with ExitStack() as stack:
        if threading.current_thread() is threading.main_thread():
            stop_on_signals(stack, stop, caught)
        lifeline = Lifeline()  # closed after every child is stopped (the stack unwinds after `finally`)
        stack.callback(lifeline.close)
        host, port = launch.site.host_port("router") if launch.site else ("127.0.0.1", free_port())
        launch.plan(launch.formation_path(stack), port)
        try:
            start_run(launch, logs, lifeline, stop, (host, port), quiet)
            failure = watch_run(launch, logs, lifeline, stop, quiet, progress)
            if stop.is_set() and failure is None:
                failure = f"interrupted ({caught[0]})" if caught else "interrupted"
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


def stop_on_signals(stack: ExitStack, stop: threading.Event, caught: list[str]) -> None:
    """Until `stack` unwinds, a stop signal only sets `stop` (and its name goes into `caught`): a
    KeyboardInterrupt raised at an arbitrary point (inside the Popen of a child, say) could leave
    that child started but unknown, and never stopped. In the main thread only."""
    def on_signal(signum: int, frame: Any) -> None:
        caught.append(signal.Signals(signum).name)
        stop.set()

    for sig in STOP_SIGNALS:
        stack.callback(signal.signal, sig, signal.signal(sig, on_signal))


def start_run(launch: Launch, logs: Path, lifeline: Lifeline, stop: threading.Event,
              router: tuple[str, int], quiet: bool) -> None:
    """Start the router and wait for its port (`router`, host and port), then the link emulators
    and wait until each listens, then the rest in order, none once `stop` is set; the world last,
    told the pids of the processes its kill, cut and heal events act on."""
    roles = {spec.name: spec.role for spec in launch.specs}
    launch.children[0].start(logs, lifeline)
    host, port = router
    if not wait_for_port(port, 15.0, host):
        raise InputError(f"the router did not open port {host}:{port}")
    if not quiet and launch.site is None:  # for `swarm view`, `status --watch` and `cmd` to attach
        print(connect_line(f"tcp/{host}:{port}"), file=sys.stderr, flush=True)
    emulators = [c for c in launch.children if roles[c.name] == "link"]
    for child in emulators:
        child.start(logs, lifeline)
    for child in emulators:  # each prints 'ready' once it listens
        if not emulator_ready(child, 15.0):
            raise InputError(f"the link emulator {child.name} did not start ({child.tail(3) or 'no output'})")
    *others, world = launch.children[1:]
    for child in others:
        if stop.is_set():
            break
        if child not in emulators:
            child.start(logs, lifeline)
    targets = [c for c in launch.children if roles[c.name] in ("vessel", "link", "supervisor")]
    world.argv += ["--pids", ",".join(f"{c.name}={c.process.pid}" for c in targets if c.process is not None)]
    if not stop.is_set():
        world.start(logs, lifeline)


def watch_run(launch: Launch, logs: Path, lifeline: Lifeline, stop: threading.Event, quiet: bool,
              progress: Callable[[float], None] | None) -> str | None:
    """Look at the run every 0.1 s until the world ends or `stop` is set: tell `progress` the
    world's simulated time, start again the vessels it asks to restart, and report each process
    that dies (but those the scenario kills). Returns what failed the run, None if nothing did:
    the world's own failure; at once, the loss of the router, recorder or supervisor, or in
    lockstep of any process; else, at the end, every process lost on the way. A boat lost in real
    time is the fleet's problem, not the run's: it goes on (its followers degrade)."""
    roles = {spec.name: spec.role for spec in launch.specs}
    expected = {e.kill for e in load_scenario(launch.scenario).events if e.kill}
    *others, world = launch.children
    world_log = WorldLog(Path(world.log.name) if world.log is not None else None)
    reported: dict[str, str] = {}
    while not stop.wait(0.1):
        if world.process is None:
            break
        if world.process.poll() is not None:
            if world.process.returncode != 0:
                return f"the world exited with code {world.process.returncode}: {world.tail()}"
            break
        dead = [c for c in others if c.exit_code() is not None and c.name not in reported and c.name not in expected]
        for c in dead:
            reported[c.name] = f"{c.name} died with code {c.exit_code()} ({c.tail(3) or 'no output'})"
            if not quiet:
                print(f"  {reported[c.name]}", file=sys.stderr)
        if any(roles[c.name] in INFRASTRUCTURE for c in dead) or (dead and launch.clock == "lockstep"):
            return "; ".join(reported.values())
        simulated = world_log.simulated_s()
        if progress is not None and simulated is not None:
            progress(simulated)
        for name in world_log.restarts:  # a scenario's restart: the same vessel, taking a free slot
            restart(next(c for c in others if c.name == name), logs, lifeline)
        world_log.restarts.clear()
    return "; ".join(reported.values()) if reported and not stop.is_set() else None


def restart(child: Child, logs: Path, lifeline: Lifeline) -> None:
    """Start a vessel's process again once the last one has ended, to rejoin (its log goes on)."""
    if child.process is not None:
        child.process.wait()
    child.argv = [*child.argv, *(["--rejoin"] if "--rejoin" not in child.argv else [])]
    child.start(logs, lifeline, append=True)
