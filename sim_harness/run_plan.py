"""The processes of a simulated run (`swarm sim run --engine processes`), planned before any starts.

The fleet's own come from `swarm.runtime.plan.plan_fleet`: the router, the supervisor, every
virtual leader and every vessel, on the world's hulls. The run adds its own as specs of the same
type: the recorder, the world, a link emulator in front of each node given a `--link`
(`sim_harness.linkemu`), and a card bridge beside each boat in the loop (`--hil`), whose node runs
on a hardware file written for it. `sim_harness.launcher` starts them in the planned order.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from formation_config.model import Formation
from sim_harness.linkspec import LinkSpec, parse_link
from sim_harness.scenarios import BUILT_INS, Scenario, load_scenario
from swarm.runtime.plan import SWARM, Clock, FleetOptions, ProcessSpec, Reach, plan_fleet
from swarm.runtime.processes import Child, free_port, free_udp_port, terminate
from swarm.runtime.session import SessionOptions
from swarm.site import Site
from vessel.errors import InputError
from vessel.hw.config import load_hardware

HIL_ORIGIN = (47.0, 8.0)  # where a formation without [origin] is put for NMEA in a hardware-in-the-loop run
LINK_SUFFIX = "-link"  # the emulator child of node X is "X-link"
CARD_SUFFIX = "-card"  # the card bridge of a boat X in the loop is "X-card"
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


def write_hil_hardware(folder: Path, vessel_id: str, origin: tuple[float, float] | None, io: str = "ssc") -> Path:
    """The hardware file of a boat in the loop: the paper's card on the emulator's pty link,
    NMEA on a free loopback UDP port, the switch read from the card's input channel; with `io`
    mavlink, the paper's pulse maps sent as RC override to an autopilot emulator on loopback UDP."""
    folder.mkdir(parents=True, exist_ok=True)
    lat, lon = origin or HIL_ORIGIN
    path = folder / f"{vessel_id}-boat.toml"
    if io == "mavlink":
        path.write_text(f"""# Written by 'swarm sim run --hil {vessel_id} --hil-io mavlink': RC override by eq 1-2.
name = {json.dumps(vessel_id + "-in-the-loop")}

[mavlink]
endpoint = "udpin:127.0.0.1:{free_udp_port()}"

[nav]
origin = {{ lat = {lat!r}, lon = {lon!r}, alt = 0.0 }}
""", encoding="utf-8")
        return path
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
    """The processes of one run: `plan` checks the run's options against its scenario and fills
    `specs`, and `children` to start them with, in the order they start."""

    scenario: str
    out: Path
    clock: Clock = "lockstep"
    run_args: list[str] = field(default_factory=list)  # passed to the world (--seed, --duration ...)
    children: list[Child] = field(default_factory=list)
    hil: tuple[str, ...] = ()
    hil_io: str = "ssc"  # how a boat in the loop is driven: the servo card and NMEA, or MAVLink
    site: Site | None = None  # every process with its identity and rules from this site
    links: dict[str, LinkSpec] = field(default_factory=dict)  # node id -> its link to the router
    vessel_args: list[str] = field(default_factory=list)  # passed to every vessel (e.g. --age-from)
    specs: list[ProcessSpec] = field(default_factory=list)  # the plan of `children`

    def formation_path(self, stack: ExitStack) -> Path:
        """The scenario's formation file (a built-in's as a file until `stack` closes)."""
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
        """The run's processes with the router on 127.0.0.1:`port` (a site's router: where the site
        says): the router, the link emulators, the recorder, the supervisor, the leaders, the
        vessels (a boat in the loop after its card bridge) and the world."""
        scenario = load_scenario(self.scenario)  # validates before anything starts
        self.check(scenario)
        f = scenario.formation
        realtime = self.clock == "realtime"
        udp_port = free_udp_port() if any(x.over == "udp" for x in self.links.values()) else 0
        # Real time starts at a common epoch far enough ahead that every process is up by then (on
        # two cores a process takes about half a second of the machine to start).
        lead_s = max(8.0, START_S_PER_PROCESS * (len(f.vessels) + len(f.leaders) + 4))
        epoch = time.time() + lead_s if realtime else None
        emulators, behind, hardware = self._links_and_cards(f, port, udp_port, epoch)
        # In real time every node is a client of the router: a star, not a mesh. On one host a mesh
        # buys nothing (every message crosses loopback either way) and costs each of N peers N - 1
        # links: their memory, their upkeep, and a send on each for every subscriber of a state, where
        # a client sends once and the router fans out. 40 vessels: 4.2 % of a core a vessel and 79 %
        # of ticks missed as peers, 2.8 % and 0.3 % as clients (docs/performance.md). Lockstep keeps
        # the mesh: its ticks wait on each hop, and the router's would be one more on the way.
        # A router, not a peer hub: with a hub the peers mesh directly, but a link that is not up yet
        # loses a first state and stalls lockstep at tick 0 (seen with the 7-vessel wedge).
        reach = Reach(f"tcp/127.0.0.1:{port}", self.site, "client" if realtime else None, behind)
        # The router of a real-time star carries every message of the run and runs no Python
        # callback: zenoh's own runtime, several threads, not the one-thread pool of every other process
        # (swarm.runtime.session.LEAN_RUNTIME), so that it keeps up when the fleet has the cores busy.
        hub = {"ZENOH_RUNTIME": os.environ.get("ZENOH_RUNTIME", "()")} if realtime else {}
        craft = ("--contacts", self.scenario) if scenario.contacts else ()  # the scenario's scripted craft
        told = {v.id: (*self.told(f, v.id), *self.vessel_args, *craft) for v in f.vessels if v.id not in hardware}
        options = FleetOptions(str(formation_path), reach, self.clock, epoch, vessel_io="world", hardware=hardware,
                               hardware_io="mavlink" if self.hil_io == "mavlink" else "field",
                               vessel_trailing=told, router_env=hub,
                               leader_trailing=craft,
                               router_listen=(f"udp/127.0.0.1:{udp_port}",) if udp_port else ())
        fleet = plan_fleet(f, options)
        # The emulators start right after the router, the last planned first.
        self.specs = [fleet[0], *reversed(emulators), self._recorder(options)]
        for spec in fleet[1:]:
            if spec.name in hardware:
                self.specs.append(self._card(options, spec.name))
            self.specs.append(spec)
        self.specs.append(self._world(options, ["recorder", "supervisor", *(x + CARD_SUFFIX for x in hardware)]))
        self.children = [spec.child() for spec in self.specs]

    def check(self, scenario: Scenario) -> None:
        """Refuse options that do not go together, or with the scenario, before anything starts."""
        f = scenario.formation
        if self.site is not None:
            self.site.check_formation(f, need_world=True)
            if self.hil:
                raise InputError("--hil and --site do not go together yet: the card bridges have no identity")
        linked = {x for e in scenario.events for x in (e.cut, e.heal) if x is not None}
        if linked - set(self.links):
            node = sorted(linked - set(self.links))[0]
            raise InputError(f"the scenario cuts or heals the link of {node}: run it with --clock realtime and "
                             f"--link '{node}:...' (or --link SPEC for every virtual leader), which gives {node} "
                             "a link to cut")
        if self.links and self.clock != "realtime":
            raise InputError("--link needs --clock realtime: a link that delays and loses has no place in lockstep")
        for node in [*(x.id for x in f.leaders), *(v.id for v in f.vessels)]:
            if self.site is not None and node in self.links and self.links[node].over != "tcp":
                raise InputError(f"with --site the link of {node} carries TLS, which runs over TCP only: "
                                 "add over=tcp to its --link")
        unknown = sorted(set(self.hil) - {v.id for v in f.vessels})
        if unknown:
            raise InputError(f"--hil names '{unknown[0]}', which is not a vessel of fleet '{f.fleet}'")
        if self.hil and self.clock != "realtime":
            raise InputError("--hil needs --clock realtime: a boat on a serial card and NMEA keeps wall time")

    def _links_and_cards(self, f: Formation, port: int, udp_port: int, epoch: float | None,
                         ) -> tuple[list[ProcessSpec], dict[str, SessionOptions], dict[str, str]]:
        """The link emulators of the nodes given a link, in the order of the nodes (leaders first),
        with each node's session through its emulator; and the hardware file of each boat in the
        loop (whose own link, if given one, is left out)."""
        emulators: list[ProcessSpec] = []
        behind: dict[str, SessionOptions] = {}
        hardware: dict[str, str] = {}
        given = {port, udp_port}  # the ports handed out so far: each emulator gets one of its own
        for node in [*(x.id for x in f.leaders), *(v.id for v in f.vessels)]:
            if node in self.hil:
                hardware[node] = str(write_hil_hardware(self.out / "hil", node, f.origin, self.hil_io))
            elif node in self.links:
                emulator, behind[node], emulator_port = self._emulator(node, len(emulators) + 1, port, udp_port,
                                                                       epoch, given)
                given.add(emulator_port)
                emulators.append(emulator)
        return emulators, behind, hardware

    def _emulator(self, node: str, seed: int, port: int, udp_port: int, epoch: float | None,
                  given: set[int]) -> tuple[ProcessSpec, SessionOptions, int]:
        """The link emulator of `node` (each with a seed of its own), the node's session through it
        and the emulator's port. The node connects to its emulator in client mode, so that all its
        traffic goes through the link (a peer would also mesh directly with others)."""
        spec = self.links[node]
        options = ["--link", spec.describe(), "--seed", str(seed)]
        options += ["--epoch", repr(epoch)] if epoch is not None else []
        if self.site is not None:  # the site's links are TLS only: its bytes cross the emulator as they are
            emulator_port = free_port(given)
            host, router_port = self.site.host_port("router")
            options += ["--tcp", f"127.0.0.1:{emulator_port}={host}:{router_port}"]
            session = SessionOptions(config_file=str(self.site.config(node)), connect=(f"tls/{host}:{emulator_port}",),
                                     mode="client")
        elif spec.over == "tcp":
            emulator_port = free_port(given)
            options += ["--tcp", f"127.0.0.1:{emulator_port}=127.0.0.1:{port}"]
            session = SessionOptions(connect=(f"tcp/127.0.0.1:{emulator_port}",), mode="client")
        else:  # zenoh over UDP, where a state can be lost (sim_harness.linkemu: --zenoh-udp)
            emulator_port = free_udp_port(given)
            options += ["--udp", f"127.0.0.1:{emulator_port}=127.0.0.1:{udp_port}", "--zenoh-udp"]
            session = SessionOptions(connect=(f"udp/127.0.0.1:{emulator_port}",), mode="client")
        command = (sys.executable, "-m", "sim_harness.linkemu")
        return ProcessSpec("link", node + LINK_SUFFIX, command, tuple(options)), session, emulator_port

    def told(self, f: Formation, vessel_id: str) -> list[str]:
        """What a vessel is told of the links its leaders' states come over: each leader's state
        crosses the leader's link and then the vessel's own (the worst path of them)."""
        own = self.links.get(vessel_id)
        paths = [tuple(x for x in (self.links.get(leader), own) if x is not None)
                 for leader in f.vessel(vessel_id).follow.leaders]
        paths = [path for path in paths if path]
        return link_options(*paths) if paths else []

    def _recorder(self, options: FleetOptions) -> ProcessSpec:
        return ProcessSpec("recorder", "recorder", (*SWARM, "record"),
                           ("-o", str(self.out / "run.mcap"), "--formation", options.formation_path,
                            "--clock", self.clock), options.reach.of("recorder"))

    def _card(self, options: FleetOptions, vessel_id: str) -> ProcessSpec:
        """The card bridge of a boat in the loop: the servo-card emulator on its pty, NMEA to its node."""
        hw = options.hardware[vessel_id]
        to = ("--io", "mavlink") if self.hil_io == "mavlink" else ("--nmea-to", load_hardware(hw).nav.udp)
        return ProcessSpec("card", vessel_id + CARD_SUFFIX, (*SWARM, "sim", "hil-bridge"),
                           ("--formation", options.formation_path, "--id", vessel_id, "--hw", hw, *to),
                           options.reach.of(vessel_id))

    def _world(self, options: FleetOptions, wait_for: list[str]) -> ProcessSpec:
        epoch = ("--epoch", repr(options.epoch)) if options.epoch is not None else ()
        return ProcessSpec("world", "world", (*SWARM, "sim", "world", self.scenario),
                           ("--clock", self.clock, *epoch, *self.run_args, "--out", str(self.out),
                            "--wait-for", ",".join(wait_for)), options.reach.of("world"))

    def stop(self, grace_s: float = 3.0) -> list[str]:
        return terminate(self.children, grace_s)
