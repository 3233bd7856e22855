"""The processes of a formation on this machine, planned before any starts: one `ProcessSpec` a
process, with its role, its name, its command line in typed pieces and its environment.

`plan_fleet` turns a formation and `FleetOptions` into the fleet's own processes, in the order they
start: the router, the supervisor, every virtual leader, every vessel. `swarm fleet up`
(swarm.runtime.fleet) starts just these; a simulated run (sim_harness.run_plan) adds its own (the
recorder, the world, link emulators, card bridges) as specs of the same type. `Reach` says how each
node's session reaches the router; `ProcessSpec.child` is the launcher's `Child` of a spec.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Literal

from formation_config.model import Formation
from swarm.runtime.processes import Child
from swarm.runtime.session import SessionOptions, zenoh_arguments
from swarm.site import Site

SWARM = (sys.executable, "-m", "swarm")  # the `swarm` command, in this interpreter
Role = Literal["router", "supervisor", "leader", "vessel", "recorder", "world", "link", "card"]
Clock = Literal["realtime", "lockstep"]


@dataclass(frozen=True, slots=True)
class ProcessSpec:
    """One process to start. Its command line is `command`, then `options`, then the options of
    `session` (`swarm.runtime.session.zenoh_arguments`), then `trailing`."""

    role: Role
    name: str  # among a launcher's children, its own: a node id, or the node's with -link or -card
    command: tuple[str, ...]  # the program and its sub-command
    options: tuple[str, ...] = ()
    session: SessionOptions | None = None  # how it reaches the fleet; None: it opens no session
    trailing: tuple[str, ...] = ()  # options after the session's (what a vessel is told of its links)
    env: Mapping[str, str] = field(default_factory=dict)  # set in its environment, over the launcher's

    def argv(self) -> list[str]:
        session = [] if self.session is None else zenoh_arguments(self.session)
        return [*self.command, *self.options, *session, *self.trailing]

    def child(self) -> Child:
        """The launcher's handle of the process, not started yet."""
        return Child(self.name, self.argv(), env=dict(self.env))


@dataclass(frozen=True, slots=True)
class Reach:
    """How each node's session reaches the fleet's router: with the node's own config of `site`,
    if there is one, else by connecting to `endpoint` (in `mode`: "client" makes the fleet a star
    around the router, None leaves the nodes peers). A node in `behind` reaches it its own way (a
    simulated run's link emulator in between)."""

    endpoint: str  # the router's, tcp/HOST:PORT
    site: Site | None = None
    mode: str | None = None
    behind: Mapping[str, SessionOptions] = field(default_factory=dict)

    def of(self, node_id: str) -> SessionOptions:
        """The session options of `node_id`."""
        if node_id in self.behind:
            return self.behind[node_id]
        if self.site is not None:
            return SessionOptions(config_file=str(self.site.config(node_id)))
        return SessionOptions(connect=(self.endpoint,), mode=self.mode)

    def router(self) -> SessionOptions:
        """The router's own session: its site config, or listening on `endpoint`."""
        if self.site is not None:
            return SessionOptions(config_file=str(self.site.config("router")))
        return SessionOptions(listen=(self.endpoint,))


@dataclass(frozen=True, slots=True)
class FleetOptions:
    """What the fleet's processes are started with (`plan_fleet`). A field left at None is not
    passed: the node keeps its own default."""

    formation_path: str
    reach: Reach
    clock: Clock | None = None  # told to the leaders, the supervisor and the vessels on the world
    epoch: float | None = None  # the leaders' t = 0 on the wall clock [s since 1970]
    vessel_io: str | None = None  # where the vessels' hulls are (--io); None: a local hull each
    side_force_n: float | None = None  # a steady side force on every local hull [N]
    hardware: Mapping[str, str] = field(default_factory=dict)  # vessel id -> its hardware file (--io field)
    hardware_io: str = "field"  # how the vessels of `hardware` reach their boat: field or mavlink
    vessel_trailing: Mapping[str, tuple[str, ...]] = field(default_factory=dict)  # vessel id -> more options
    leader_trailing: tuple[str, ...] = ()  # more options of every leader (a scenario's craft: --contacts FILE)
    router_listen: tuple[str, ...] = ()  # endpoints the router listens on besides `reach`'s
    router_env: Mapping[str, str] = field(default_factory=dict)


def plan_fleet(formation: Formation, options: FleetOptions) -> list[ProcessSpec]:
    """The router, the supervisor, every virtual leader and every vessel of `formation`, in the
    order they start."""
    return [router_spec(options), supervisor_spec(options),
            *(leader_spec(options, leader.id) for leader in formation.leaders),
            *(vessel_spec(options, vessel.id) for vessel in formation.vessels)]


def router_spec(options: FleetOptions) -> ProcessSpec:
    session = options.reach.router()
    if options.router_listen:
        session = replace(session, listen=(*(session.listen or ()), *options.router_listen))
    return ProcessSpec("router", "router", (*SWARM, "router"), session=session, env=options.router_env)


def supervisor_spec(options: FleetOptions) -> ProcessSpec:
    """The supervisor; in lockstep it takes the world's truth and leaves the traffic advisories to
    the world, which gives them tick by tick (sim_harness.world_events)."""
    lockstep = ("--no-traffic", "--clock", "lockstep") if options.clock == "lockstep" else ()
    return ProcessSpec("supervisor", "supervisor", (*SWARM, "supervisor"),
                       ("--formation", options.formation_path, *lockstep), options.reach.of("supervisor"))


def leader_spec(options: FleetOptions, leader_id: str) -> ProcessSpec:
    clock = ("--clock", options.clock) if options.clock is not None else ()
    epoch = ("--epoch", repr(options.epoch)) if options.epoch is not None else ()
    return ProcessSpec("leader", leader_id, (*SWARM, "leader", "run"),
                       ("--formation", options.formation_path, "--id", leader_id, *clock, *epoch,
                        *options.leader_trailing), options.reach.of(leader_id))


def vessel_spec(options: FleetOptions, vessel_id: str) -> ProcessSpec:
    """A vessel's node, started at once (--auto-start). On a hardware file it runs the boat's card
    and navigation (--io field), on the wall clock; else its hull is `vessel_io`'s."""
    hw = options.hardware.get(vessel_id)
    if hw is not None:
        where: tuple[str, ...] = ("--io", options.hardware_io, "--hw", hw)
    else:
        io = ("--io", options.vessel_io) if options.vessel_io is not None else ()
        where = (*io, *(("--clock", options.clock) if options.clock is not None else ()))
    force = ("--side-force-n", repr(options.side_force_n)) if options.side_force_n is not None else ()
    return ProcessSpec("vessel", vessel_id, (*SWARM, "vessel", "run"),
                       ("--formation", options.formation_path, "--id", vessel_id, *where, "--auto-start", *force),
                       options.reach.of(vessel_id), options.vessel_trailing.get(vessel_id, ()))
