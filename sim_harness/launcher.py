"""`swarm sim run SCENARIO --engine processes`: the whole fleet as processes over Zenoh.

The launcher starts a router on a free loopback port (printed on stderr as a `SWARM_CONNECT=...`
line, for `swarm view`, `swarm status` and `swarm cmd` to attach to the run), the recorder, the
supervisor, every virtual leader, every vessel (`--io world`) and the world; shows progress; when
the world is done it stops the rest and reads the world's metrics. If any process dies first it
says which and how, tears the others down and exits non-zero. Children are ended by pid (SIGTERM,
then SIGKILL after a grace period); none is left behind. SIGINT, SIGTERM and SIGHUP stop the run
the same way; if the launcher itself is killed outright, every child notices through its lifeline
(`swarm.runtime.processes.Lifeline`) and stops by itself, the recorder closing its MCAP.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from contextlib import ExitStack, suppress
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from sim_harness.linkemu import LinkSpec, parse_link
from sim_harness.scenarios import BUILT_INS, load_scenario
from sim_harness.world import PROGRESS
from sim_harness.world_events import RESTART
from swarm.runtime.processes import STOP_SIGNALS, Child, Lifeline, free_port, free_udp_port, terminate, wait_for_port
from swarm.runtime.reach import connect_line
from swarm.site import Site
from swarm.site import load as load_site
from vessel.errors import InputError
from vessel.hw.config import load_hardware

HIL_ORIGIN = (47.0, 8.0)  # where a formation without [origin] is put for NMEA in a hardware-in-the-loop run
LINK_SUFFIX = "-link"  # the emulator child of node X is "X-link"
START_S_PER_PROCESS = 0.6  # real time: the epoch lies this much per process ahead of the launch (at least 8 s)


def parse_links(items: list[str], vessels: list[str], leaders: list[str]) -> dict[str, LinkSpec]:
    """`--link SPEC` (every virtual leader: the links that carry leader states to the fleet) and
    `--link ID:SPEC` (one vessel or leader; it wins over the general one) as a link per node.

    A vessel behind a link has its simulated navigation and actuators behind it too (they share
    its session), which a boat's own wiring is not: name a vessel only to cut it off."""
    general: LinkSpec | None = None
    own: dict[str, LinkSpec] = {}
    for item in items:
        head, colon, rest = item.partition(":")
        if colon and "=" not in head:
            if head not in vessels + leaders:
                raise InputError(f"--link names '{head}', which is not a vessel or leader of the formation")
            own[head] = parse_link(rest)
        else:
            general = parse_link(item)
    return ({} if general is None else dict.fromkeys(leaders, general)) | own


def link_options(*paths: tuple[LinkSpec, ...]) -> list[str]:
    """What a vessel is told of the links its leaders' states cross, one path a leader (the
    leader's own link, then the vessel's, where each has one): the latency bound a path adds (the
    sum over its links of delay, jitter and, when a loss on TCP is a retransmission, one `rto`; the
    largest path), and enough periods that losses in a row are rare (for the lossiest path, its
    links' losses combined)."""
    from swarm.core.leaders import stale_periods_for_loss

    def bound(x: LinkSpec) -> float:
        return x.delay_s + x.jitter_s + (x.rto_s if x.loss > 0.0 and x.over == "tcp" else 0.0)

    latency = max(sum(bound(x) for x in path) for path in paths)
    loss = max(1.0 - math.prod(1.0 - x.loss for x in path) for path in paths)
    periods = stale_periods_for_loss(loss)
    return ["--link-latency", f"{latency:.6f}".rstrip("0").rstrip("."), "--stale-periods", repr(periods)]


def write_hil_hardware(folder: Path, vessel_id: str, origin: tuple[float, float] | None) -> Path:
    """The hardware file of a boat in the loop: the paper's card on the emulator's pty link,
    NMEA on a free loopback UDP port, the switch read from the card's input channel."""
    folder.mkdir(parents=True, exist_ok=True)
    lat, lon = origin or HIL_ORIGIN
    path = folder / f"{vessel_id}-boat.toml"
    path.write_text(f"""# Written by 'swarm sim run --hil {vessel_id}': the paper's boat file with the card on a pty.
name = {json.dumps(vessel_id + "-in-the-loop")}

[card]
port = {json.dumps(str(folder.resolve() / (vessel_id + '.tty')))}
protocol = "maestro"

[card.switch]
source = "maestro-input"
channel = 5

[nav]
source = "nmea-udp"
udp = "127.0.0.1:{free_udp_port()}"
origin = {{ lat = {lat!r}, lon = {lon!r}, alt = 0.0 }}
""", encoding="utf-8")
    return path


@dataclass
class Launch:
    scenario: str
    out: Path
    clock: str = "lockstep"
    run_args: list[str] = field(default_factory=list)
    children: list[Child] = field(default_factory=list)
    hil: tuple[str, ...] = ()
    site: Site | None = None  # every process with its identity and rules from this site
    links: dict[str, LinkSpec] = field(default_factory=dict)  # node id -> its link to the router
    vessel_args: list[str] = field(default_factory=list)  # passed to every vessel (e.g. --age-from)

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
        site = self.site
        if site is not None:
            site.check_formation(f, need_world=True)
            if self.hil:
                raise InputError("--hil and --site do not go together yet: the card bridges have no identity")

        # In real time every node is a client of the router: a star, not a mesh. On one host a mesh
        # buys nothing (every message crosses loopback either way) and costs each of N peers N - 1
        # links: their memory, their upkeep, and a send on each for every subscriber of a state, where
        # a client sends once and the router fans out. 40 vessels: 4.2 % of a core a vessel and 79 %
        # of ticks missed as peers, 2.8 % and 0.3 % as clients (docs/performance.md). Lockstep keeps
        # the mesh: its ticks wait on each hop, and the router's would be one more on the way.
        mode = ["--zenoh-mode", "client"] if self.clock == "realtime" else []

        def link(node_id: str) -> list[str]:
            return ["--zenoh-config", str(site.config(node_id))] if site else ["--connect", f"tcp/127.0.0.1:{port}",
                                                                               *mode]

        fp = str(formation_path)
        lockstep = ["--clock", self.clock]
        # A router, not a peer hub: with a hub the peers mesh directly, but a link that is not up yet
        # loses a first state and stalls lockstep at tick 0 (seen with the 7-vessel wedge).
        router = ["--zenoh-config", str(site.config("router"))] if site else ["--listen", f"tcp/127.0.0.1:{port}"]
        udp_port = free_udp_port() if any(x.over == "udp" for x in self.links.values()) else 0
        given = {port, udp_port}  # the ports handed out so far: each emulator gets one of its own
        if udp_port:  # the nodes behind a link that can lose states reach the router over UDP
            router += ["--listen", f"udp/127.0.0.1:{udp_port}"]
        # The router of a real-time star carries every message of the run and runs no Python
        # callback: zenoh's own runtime, several threads, not the one-thread pool of every other process
        # (swarm.runtime.session.LEAN_RUNTIME), so that it keeps up when the fleet has the cores busy.
        hub = {"ZENOH_RUNTIME": os.environ.get("ZENOH_RUNTIME", "()")} if mode else {}
        self.children = [Child("router", [*exe, "router", *router], env=hub),
                         Child("recorder", [*exe, "record", "-o", str(self.out / "run.mcap"), "--formation", fp,
                                            *lockstep, *link("recorder")]),
                         Child("supervisor", [*exe, "supervisor", "--formation", fp,
                                              *(["--no-traffic", "--clock", "lockstep"]
                                                if self.clock == "lockstep" else []),
                                              *link("supervisor")])]
        # Real time starts at a common epoch far enough ahead that every process is up by then (on
        # two cores a process takes about half a second of the machine to start).
        lead_s = max(8.0, START_S_PER_PROCESS * (len(f.vessels) + len(f.leaders) + 4))
        epoch = ["--epoch", repr(time.time() + lead_s)] if self.clock == "realtime" else []
        linked = {x for e in scenario.events for x in (e.cut, e.heal) if x is not None}
        if linked - set(self.links):
            node = sorted(linked - set(self.links))[0]
            raise InputError(f"the scenario cuts or heals the link of {node}: run it with --clock realtime and "
                             f"--link '{node}:...' (or --link SPEC for every virtual leader), which gives {node} "
                             "a link to cut")
        if self.links and self.clock != "realtime":
            raise InputError("--link needs --clock realtime: a link that delays and loses has no place in lockstep")

        def via(node: str) -> list[str]:
            """A node behind an emulated link connects to its emulator, in client mode, so that
            all its traffic goes through the link (a peer would also mesh directly with others)."""
            spec = self.links.get(node)
            if spec is None:
                return link(node)
            seed = 1 + sum(c.name.endswith(LINK_SUFFIX) for c in self.children)  # each emulator its own
            emulator = [sys.executable, "-m", "sim_harness.linkemu", "--link", spec.describe(), "--seed",
                        str(seed), *epoch]
            if site is not None:  # the site's links are TLS only: its bytes cross the emulator as they are
                if spec.over != "tcp":
                    raise InputError(f"with --site the link of {node} carries TLS, which runs over TCP only: "
                                     "add over=tcp to its --link")
                emu_port = free_port(given)
                given.add(emu_port)
                host, router_port = site.host_port("router")
                emulator += ["--tcp", f"127.0.0.1:{emu_port}={host}:{router_port}"]
                self.children.insert(1, Child(node + LINK_SUFFIX, emulator))
                return [*link(node), "--connect", f"tls/{host}:{emu_port}", "--zenoh-mode", "client"]
            if spec.over == "tcp":
                emu_port = free_port(given)
                emulator += ["--tcp", f"127.0.0.1:{emu_port}=127.0.0.1:{port}"]
            else:  # zenoh over UDP, where a state can be lost (sim_harness.linkemu: --zenoh-udp)
                emu_port = free_udp_port(given)
                emulator += ["--udp", f"127.0.0.1:{emu_port}=127.0.0.1:{udp_port}", "--zenoh-udp"]
            given.add(emu_port)
            self.children.insert(1, Child(node + LINK_SUFFIX, emulator))
            return ["--connect", f"{spec.over}/127.0.0.1:{emu_port}", "--zenoh-mode", "client"]

        def told(vessel_id: str) -> list[str]:
            """What a vessel is told of the links its leaders' states come over: each leader's state
            crosses the leader's link and then the vessel's own (the worst path of them)."""
            own = self.links.get(vessel_id)
            paths = [tuple(x for x in (self.links.get(leader), own) if x is not None)
                     for leader in f.vessel(vessel_id).follow.leaders]
            paths = [path for path in paths if path]
            return link_options(*paths) if paths else []

        for leader in f.leaders:
            self.children.append(Child(leader.id, [*exe, "leader", "run", "--formation", fp, "--id", leader.id,
                                                   *lockstep, *epoch, *via(leader.id)]))
        unknown = sorted(set(self.hil) - {v.id for v in f.vessels})
        if unknown:
            raise InputError(f"--hil names '{unknown[0]}', which is not a vessel of fleet '{f.fleet}'")
        if self.hil and self.clock != "realtime":
            raise InputError("--hil needs --clock realtime: a boat on a serial card and NMEA keeps wall time")
        wait_for = ["recorder", "supervisor"]
        for vessel in f.vessels:
            if vessel.id in self.hil:
                hw_file = write_hil_hardware(self.out / "hil", vessel.id, f.origin)
                udp = load_hardware(hw_file).nav.udp
                self.children.append(Child(f"{vessel.id}-card", [*exe, "sim", "hil-bridge", "--formation", fp,
                                                                  "--id", vessel.id, "--hw", str(hw_file),
                                                                  "--nmea-to", udp, *link(vessel.id)]))
                self.children.append(Child(vessel.id, [*exe, "vessel", "run", "--formation", fp, "--id", vessel.id,
                                                       "--io", "field", "--hw", str(hw_file), "--auto-start",
                                                       *link(vessel.id)]))
                wait_for.append(f"{vessel.id}-card")
                continue
            self.children.append(Child(vessel.id, [*exe, "vessel", "run", "--formation", fp, "--id", vessel.id,
                                                   "--io", "world", *lockstep, "--auto-start", *via(vessel.id),
                                                   *told(vessel.id), *self.vessel_args]))
        self.children.append(Child("world", [*exe, "sim", "world", self.scenario, *lockstep, *epoch, *self.run_args,
                                             "--out", str(self.out), "--wait-for", ",".join(wait_for),
                                             *link("world")]))

    def stop(self, grace_s: float = 3.0) -> list[str]:
        return terminate(self.children, grace_s)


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


def run_processes(scenario: str, out: Path, clock: str, run_args: list[str], quiet: bool = False,
                  stop: threading.Event | None = None, hil: tuple[str, ...] = (),
                  site: str | None = None, progress: Callable[[float], None] | None = None,
                  links: list[str] | None = None, vessel_args: list[str] | None = None) -> dict[str, Any]:
    """Run the scenario as processes (with the identities of `site`, a folder, if given); returns the
    world's metrics (raises InputError on failure). `progress` is told the world's simulated time as
    the run goes."""
    out.mkdir(parents=True, exist_ok=True)
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    launch = Launch(scenario, out, clock, run_args, hil=hil, site=load_site(site) if site else None,
                    vessel_args=list(vessel_args or []))
    if links:
        f = load_scenario(scenario).formation
        launch.links = parse_links(links, [v.id for v in f.vessels], [x.id for x in f.leaders])
    stop = stop or threading.Event()
    failure = None
    caught: list[str] = []
    with ExitStack() as stack:
        # Stop signals only set `stop`: a KeyboardInterrupt raised at an arbitrary point (inside the
        # Popen of a child, say) could leave that child started but unknown, and never stopped.
        if threading.current_thread() is threading.main_thread():
            def on_signal(signum: int, frame: Any) -> None:
                caught.append(signal.Signals(signum).name)
                stop.set()

            for sig in STOP_SIGNALS:
                stack.callback(signal.signal, sig, signal.signal(sig, on_signal))
        lifeline = Lifeline()  # closed after every child is stopped (the stack unwinds after `finally`)
        stack.callback(lifeline.close)
        host, port = launch.site.host_port("router") if launch.site else ("127.0.0.1", free_port())
        launch.plan(launch.formation_path(stack), port)
        try:
            launch.children[0].start(logs, lifeline)
            if not wait_for_port(port, 15.0, host):
                raise InputError(f"the router did not open port {host}:{port}")
            if not quiet and launch.site is None:  # for `swarm view`, `status --watch` and `cmd` to attach
                print(connect_line(f"tcp/{host}:{port}"), file=sys.stderr, flush=True)
            emulators = [c for c in launch.children if c.name.endswith(LINK_SUFFIX)]
            for child in emulators:
                child.start(logs, lifeline)
            for child in emulators:  # each prints 'ready' once it listens
                if not emulator_ready(child, 15.0):
                    raise InputError(f"the link emulator {child.name} did not start ({child.tail(3) or 'no output'})")
            for child in launch.children[1:-1]:
                if stop.is_set():
                    break
                if child not in emulators:
                    child.start(logs, lifeline)
            vessels = [c for c in launch.children if c.argv[3:5] == ["vessel", "run"] or c in emulators
                       or c.name == "supervisor"]
            pids = ",".join(f"{c.name}={c.process.pid}" for c in vessels if c.process is not None)
            launch.children[-1].argv += ["--pids", pids]  # the world carries out kill, cut and heal events
            if not stop.is_set():
                launch.children[-1].start(logs, lifeline)
            expected = {e.kill for e in load_scenario(scenario).events if e.kill}
            world = launch.children[-1]
            world_log = WorldLog(Path(world.log.name) if world.log is not None else None)
            reported: dict[str, str] = {}
            while not stop.wait(0.1):
                if world.process is None:
                    break
                if world.process.poll() is not None:
                    if world.process.returncode != 0:
                        failure = f"the world exited with code {world.process.returncode}: {world.tail()}"
                    break
                dead = [c for c in launch.children[:-1] if c.exit_code() is not None
                        and c.name not in reported and c.name not in expected]
                for c in dead:
                    reported[c.name] = f"{c.name} died with code {c.exit_code()} ({c.tail(3) or 'no output'})"
                    if not quiet:
                        print(f"  {reported[c.name]}", file=sys.stderr)
                # A boat lost in real time is the fleet's problem, not the run's: it goes on (its followers
                # degrade) and is reported at the end. Without the hub, recorder or supervisor it cannot.
                infrastructure = [c for c in dead if c.name in ("router", "recorder", "supervisor")]
                if infrastructure or (dead and clock == "lockstep"):
                    failure = "; ".join(reported.values())
                    break
                simulated = world_log.simulated_s()
                if progress is not None and simulated is not None:
                    progress(simulated)
                for name in world_log.restarts:  # a scenario's restart: the same vessel, taking a free slot
                    child = next(c for c in launch.children if c.name == name)
                    if child.process is not None:
                        child.process.wait()
                    child.argv = [*child.argv, *(["--rejoin"] if "--rejoin" not in child.argv else [])]
                    child.start(logs, lifeline, append=True)
                world_log.restarts.clear()
            if stop.is_set() and failure is None:
                failure = f"interrupted ({caught[0]})" if caught else "interrupted"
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
