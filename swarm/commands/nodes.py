"""`swarm vessel run`, `swarm leader run`, `swarm supervisor`, `swarm status`, `swarm record`,
`swarm router`: the processes of a fleet and the operator's tools (`swarm cmd`: `swarm.commands.operator`).

Every process closes its Zenoh session on the way out, on SIGINT and SIGTERM too (a vessel commands thrust to zero
first). Defaults keep everything on this machine: peers connect to tcp/127.0.0.1:7447 (where `swarm router` and,
when the port is free, `swarm fleet up` listen) or to $SWARM_CONNECT, multicast scouting is off.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import zenoh

from formation_config.checks import check_formation, has_errors
from formation_config.fileformat import load_formation, parse_formation
from formation_config.model import Formation
from formation_config.steady import start_pose
from formation_config.text import table
from swarm.commands.picture import add_picture_arguments, picture_options
from swarm.core.boat import LocalHull
from swarm.core.contact_tracks import ScriptedContact, read_tracks
from swarm.core.leaders import Freshness
from swarm.core.versions import too_large
from swarm.roles.leader import LeaderNode
from swarm.roles.node import VesselNode
from swarm.roles.supervisor import Supervisor, sampling
from swarm.roles.world_link import WorldLink
from swarm.runtime.processes import Runner, serve
from swarm.runtime.reach import no_answer, query_status, replies
from swarm.runtime.session import add_zenoh_arguments, options_from_args, router_options
from swarm.wire import codec, keys
from vessel.errors import InputError
from vessel.userfile import TomlReader, parse_user_toml, read_user_file


def fetch_formation(session: zenoh.Session, fleet: str, timeout_s: float = 10.0) -> tuple[Formation, str]:
    """The formation from the supervisor (a late joiner's way in), checked exactly as a file given
    with --formation is; bounded retries. Every reply of one query is read: when they differ, or the
    formation is not for `fleet` or has errors, nothing is used (without a site, any peer can answer)."""
    key = keys.formation(fleet)
    where = f"zenoh:{key}"
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        texts = {msg.toml for msg in replies(session, key, "F", min(1.0, max(0.1, deadline - time.monotonic())),
                                              every=True) if isinstance(msg, codec.FormationMessage)}
        if len(texts) > 1:
            raise InputError(f"{len(texts)} different formations answered on {key}: refusing them all "
                             "(is a second supervisor or an impostor on the network?)")
        if texts:
            text = texts.pop()
            formation = _checked(parse_formation(text, where, Path.cwd()), where)
            if formation.fleet != fleet:
                raise InputError(f"the formation from {key} is for fleet '{formation.fleet}', not '{fleet}'")
            return formation, text
        time.sleep(0.2)  # nobody answered yet: the queryable may not have reached us
    raise InputError(f"no formation for fleet '{fleet}' within {timeout_s:g} s: is the supervisor running?")


def _checked(formation: Formation, where: str) -> Formation:
    """The formation if `swarm formation check` finds no error in it; otherwise an InputError."""
    findings = check_formation(formation)
    if has_errors(findings):
        lines = "; ".join(f"{f.code} [{f.subject}] {f.message}" for f in findings if f.severity == "error")
        raise InputError(f"formation '{where}' has errors, so nothing will move: {lines}")
    return formation


def _load_checked(path: str) -> tuple[Formation, str]:
    return _checked(load_formation(path), path), Path(path).read_text(encoding="utf-8")


def _freshness(args: argparse.Namespace, formation: Formation) -> Freshness:
    """The file's staleness rule, with what the command line overrides."""
    if (args.stale_periods is not None and args.stale_periods <= 0) or (args.link_latency or 0.0) < 0:
        raise InputError("--stale-periods must be above 0 and --link-latency at least 0")
    return Freshness.of_formation(formation, args.stale_periods, args.link_latency, age_from=args.age_from)


def fleet_of(args: argparse.Namespace) -> str:
    if getattr(args, "fleet", None):
        return keys.check_chunk(args.fleet, "fleet name")
    if getattr(args, "formation", None):
        return load_formation(args.formation).fleet
    raise InputError("name the fleet with --fleet NAME or --formation FILE")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The node processes' commands: vessel, leader, supervisor, status, record, router and fleet."""
    _register_vessel(sub)
    _register_watchers(sub)
    from swarm.runtime.fleet import register as register_fleet

    register_fleet(sub)


def _register_vessel(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    vessel = sub.add_parser("vessel", help="a vessel process")
    vsub = vessel.add_subparsers(dest="vessel_command", metavar="COMMAND", required=True)
    vrun = vsub.add_parser("run", help="run one vessel's node")
    vrun.add_argument("--formation", metavar="FILE", help="formation file (or --fleet to ask the supervisor)")
    vrun.add_argument("--fleet", help="fleet name, to fetch the formation from the supervisor")
    vrun.add_argument("--id", required=True)
    vrun.add_argument("--io", choices=("local", "world", "field", "mavlink"),
                      help="local: a hull integrated in this process (the default); world: the simulation "
                      "world; field: the servo card and navigation of --hw (the default with --hw); mavlink: "
                      "an ArduPilot autopilot, the [mavlink] table of --hw (RC override in MANUAL)")
    vrun.add_argument("--hw", metavar="FILE",
                      help="hardware file for --io field or mavlink (see vessel/data/boat.toml)")
    vrun.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime",
                      help="lockstep: tick when the world's navigation and the leaders' states are in")
    vrun.add_argument("--side-force-n", type=float, default=0.0, help="local hull: steady side force [N]")
    vrun.add_argument("--from-deg", type=float, default=270.0, help="local hull: where the force comes from")
    vrun.add_argument("--auto-start", action="store_true", help="start without waiting for 'swarm cmd start'")
    vrun.add_argument("--contacts", metavar="FILE", help="lockstep: a scenario file whose [[contacts]] (scripted "
                      "craft) the boat keeps clear of (in real time it takes the fleet's contact keys)")
    vrun.add_argument("--no-colregs", action="store_true", help="take no notice of other craft")
    vrun.add_argument("--rejoin", action="store_true",
                      help="the boat's computer came back: take the free slot the join rule gives")
    links = vrun.add_argument_group("leader links")
    links.add_argument("--stale-periods", type=float,
                       help="a leader is stale after this many periods with no news (default: the file's "
                       "stale_periods, 3 unless it says; on a lossy link enough that so many losses in a row are "
                       "rare: 6 for 20 %% loss)")
    links.add_argument("--link-latency", type=float, metavar="S",
                       help="the one-way latency bound of the mesh [s], added to the staleness bound (default: the "
                       "file's link_latency_s, 0 unless it says)")
    links.add_argument("--age-from", choices=("sender", "arrival"), default="sender",
                       help="age leader states from their sender time (default) or, uncompensated, "
                       "from their arrival")
    add_zenoh_arguments(vrun)
    vrun.set_defaults(handler=run_vessel)


def _register_watchers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The leader, the supervisor, and what watches or serves the fleet (status, record, router)."""
    leader = sub.add_parser("leader", help="a virtual leader process")
    lsub = leader.add_subparsers(dest="leader_command", metavar="COMMAND", required=True)
    lrun = lsub.add_parser("run", help="publish a virtual leader's trajectory")
    lrun.add_argument("--formation", required=True, metavar="FILE")
    lrun.add_argument("--id", required=True)
    lrun.add_argument("--hold", action="store_true", help="stay at t = 0 until 'swarm cmd start'")
    lrun.add_argument("--epoch", type=float, help="wall-clock time [s since 1970] of t = 0 (else the fleet's, or now)")
    lrun.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime",
                      help="lockstep: publish tick k when the world's clock says k")
    lrun.add_argument("--contacts", metavar="FILE", help="a scenario file whose [[contacts]] (scripted craft) the "
                      "leader knows of, besides those on the fleet's contact keys (simulation)")
    lrun.add_argument("--no-colregs", action="store_true", help="fly the plan whatever craft are about")
    add_zenoh_arguments(lrun)
    lrun.set_defaults(handler=run_leader)

    sup = sub.add_parser("supervisor", help="check and publish the formation, watch the fleet")
    sup.add_argument("--formation", required=True, metavar="FILE")
    sup.add_argument("--no-traffic", action="store_true", help="no traffic advisories (a lockstep world gives them)")
    sup.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime", help="lockstep: take the truth")
    add_zenoh_arguments(sup)
    sup.set_defaults(handler=run_supervisor)

    st = sub.add_parser("status", help="the fleet as the supervisor sees it")
    st.add_argument("--fleet")
    st.add_argument("--formation", metavar="FILE")
    st.add_argument("--json", action="store_true")
    st.add_argument("--timeout", type=float, default=3.0)
    st.add_argument("--watch", action="store_true",
                    help="a live table (mode and why, error, state age, saturation, last alert) until Ctrl-C")
    st.add_argument("--interval", type=float, default=0.5, help="--watch: seconds between refreshes (default 0.5)")
    st.add_argument("--count", type=int, help="--watch: stop after this many refreshes")
    st.add_argument("--duration", type=float, help="--watch: stop after this many seconds")
    add_zenoh_arguments(st)
    st.set_defaults(handler=run_status)

    rec = sub.add_parser("record", help="record a fleet into an MCAP file")
    rec.add_argument("-o", "--output", required=True, metavar="RUN.mcap")
    rec.add_argument("--fleet")
    rec.add_argument("--formation", metavar="FILE")
    add_picture_arguments(rec)
    add_zenoh_arguments(rec)
    rec.set_defaults(handler=run_record)

    rt = sub.add_parser("router", help="a Zenoh router for sites that want one")
    add_zenoh_arguments(rt, listen_default=("tcp/127.0.0.1:7447",))
    rt.add_argument("--as-peer", action="store_true",
                    help="a peer hub instead: peers that connect to it then link to each other directly")
    rt.set_defaults(handler=run_router, zenoh_mode_router=True)


def run_vessel(args: argparse.Namespace) -> int:
    options = options_from_args(args)
    keys.check_chunk(args.id, "id")
    if args.formation:
        formation, _ = _load_checked(args.formation)
    elif not args.fleet:
        raise InputError("give --formation FILE, or --fleet NAME to fetch it from the supervisor")
    else:
        formation = None

    hw = None
    if args.io is None:
        args.io = "field" if args.hw else "local"
    if args.io in ("field", "mavlink"):
        if not args.hw:
            raise InputError(f"--io {args.io} needs --hw FILE (a hardware file such as vessel/data/boat.toml)")
        from vessel.hw.config import load_hardware

        hw = load_hardware(args.hw)
    elif args.hw:
        raise InputError("--hw is for --io field or --io mavlink")

    def make(session: zenoh.Session) -> Runner:
        f = formation if formation is not None else fetch_formation(session, args.fleet)[0]
        if args.id not in [v.id for v in f.vessels]:
            raise InputError(f"'{args.id}' is not a vessel of fleet '{f.fleet}'")
        vessel = f.vessel(args.id)
        tracks = scripted_contacts(args.contacts, f) if args.contacts else ()
        if args.io == "world":
            link = WorldLink(session, f.fleet, args.id)
            node = VesselNode(session, f, args.id, link, auto_start=args.auto_start, freshness=_freshness(args, f),
                              rejoin=args.rejoin)
            node.traffic.craft.tracks, node.traffic.craft.colregs = tracks, not args.no_colregs
            if args.clock == "lockstep":
                return _Lockstep(node, link)
            return node
        if args.clock == "lockstep":
            raise InputError("--clock lockstep needs --io world")
        if args.io in ("field", "mavlink"):
            from swarm.roles.field import FieldHardware, field_origin
            from swarm.roles.mavlink_hw import MavlinkHardware

            assert hw is not None
            kind = FieldHardware if args.io == "field" else MavlinkHardware
            field = kind(hw, vessel.settings.params, field_origin(f, hw))
            field.start()
            return VesselNode(session, f, args.id, field, auto_start=args.auto_start, freshness=_freshness(args, f),
                              rejoin=args.rejoin)
        hull = LocalHull(vessel.settings.params, start_pose(f, args.id), args.side_force_n, args.from_deg)
        return VesselNode(session, f, args.id, hull, auto_start=args.auto_start, freshness=_freshness(args, f),
                          rejoin=args.rejoin)

    return serve(options, make)


class _Lockstep:
    def __init__(self, node: VesselNode, link: WorldLink) -> None:
        self.node, self.link = node, link

    def start(self) -> None:
        self.node.zenoh_bus.lockstep = True
        self.node.start()

    def run(self, stop: threading.Event) -> None:
        self.node.run_lockstep(stop, self.link)


class _LockstepLeader:
    def __init__(self, leader: LeaderNode) -> None:
        self.leader = leader

    def start(self) -> None:
        self.leader.start(lockstep=True)

    def run(self, stop: threading.Event) -> None:
        self.leader.run_lockstep(stop)


def run_leader(args: argparse.Namespace) -> int:
    formation, _ = _load_checked(args.formation)
    options = options_from_args(args)
    tracks = scripted_contacts(args.contacts, formation) if args.contacts else ()
    rule = not args.no_colregs
    if args.clock == "lockstep":
        return serve(options, lambda s: _LockstepLeader(LeaderNode(s, formation, args.id, 0.0, contacts=tracks,
                                                                   colregs=rule)))
    return serve(options, lambda s: LeaderNode.started(s, formation, args.id, args.epoch, args.hold, tracks, rule))


def scripted_contacts(path: str, formation: Formation) -> tuple[ScriptedContact, ...]:
    """The [[contacts]] of a scenario file (`swarm.core.contact_tracks.read_tracks`)."""
    source = Path(path)
    reader = TomlReader(str(source))
    data = parse_user_toml(read_user_file(source), str(source))
    nodes = frozenset([x.id for x in formation.leaders] + [v.id for v in formation.vessels])
    tracks: tuple[ScriptedContact, ...] = reader.gathered(lambda: read_tracks(reader, data, nodes), ())
    reader.finish()
    return tracks


def run_supervisor(args: argparse.Namespace) -> int:
    formation = load_formation(args.formation)
    findings = check_formation(formation)
    for f in findings:
        print(f"{f.severity}: {f.code} [{f.subject}] {f.message}", file=sys.stderr)
    if has_errors(findings):
        print(f"swarm: supervisor refuses '{args.formation}': "
              f"{sum(f.severity == 'error' for f in findings)} errors (see above)", file=sys.stderr)
        return 1
    text = Path(args.formation).read_text(encoding="utf-8")
    if too_large(text):  # the formation it serves must fit one message
        raise InputError(f"the supervisor refuses '{args.formation}': {too_large(text)}")
    print(f"supervising fleet '{formation.fleet}': {len(formation.vessels)} vessels, "
          f"{len(formation.leaders)} leaders", file=sys.stderr)
    options, lockstep = options_from_args(args), args.clock == "lockstep"  # sampled states (lockstep: the truth)
    options = replace(options, extra={**sampling(formation, lockstep=lockstep), **options.extra})
    return serve(options, lambda s: Supervisor(s, formation, text, traffic_advice=not args.no_traffic,
                                                lockstep=lockstep))


def run_status(args: argparse.Namespace) -> int:
    fleet = fleet_of(args)
    if getattr(args, "zenoh_config", None):  # a site's config: its certificates seen coming to their end
        from swarm.site.renewal import WARN_DAYS, expiring

        for text in expiring(args.zenoh_config):
            print(f"swarm: warning: {text} (a warning {WARN_DAYS} days ahead)", file=sys.stderr)
    if args.watch:
        from swarm.observe.watch import run_watch

        return run_watch(args, fleet)
    with options_from_args(args).open() as session:
        deadline = time.monotonic() + args.timeout
        report = None
        while report is None and time.monotonic() < deadline:
            report = query_status(session, fleet, 1.0)
            if report is None:
                time.sleep(0.2)
        if report is None:
            print("swarm: error: " + no_answer(f"no status for fleet '{fleet}'",
                                               f"no supervisor of fleet '{fleet}' answered (is the name right?)",
                                               args, session, args.timeout), file=sys.stderr)
            return 1
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    rows = []
    for node in report["nodes"]:
        age = node["state_age_s"]
        err = node["error_m"]
        rows.append([node["id"], node["kind"], "yes" if node["alive"] else "no", node["mode"] or "-",
                     ",".join(node["leaders"]) or "-", "-" if age is None else f"{age:.2f}",
                     "-" if err is None else f"{err:.3f}", (node["alerts"] or ["-"])[-1]])
    version = report.get("version")
    print(f"fleet {report['fleet']}" + (f", formation version {version}" if version is not None else ""))
    print(table(["id", "kind", "alive", "mode", "leaders", "state age [s]", "error [m]", "last alert"], rows))
    return 0


def run_record(args: argparse.Namespace) -> int:
    from swarm.observe.recorder import Recorder

    fleet = fleet_of(args)
    out = Path(args.output)
    if not out.parent.is_dir():
        raise InputError(f"cannot record to '{out}': the directory '{out.parent}' does not exist")
    lockstep, origin, scene_hz = picture_options(args)
    formation = load_formation(args.formation) if args.formation else None

    def make(session: zenoh.Session) -> Recorder:
        f = formation if formation is not None or not lockstep else fetch_formation(session, fleet)[0]
        return Recorder(session, fleet, out, lockstep=lockstep, formation=f, origin=origin, scene_hz=scene_hz)

    return serve(options_from_args(args), make)


class _Router:
    def start(self) -> None:
        pass

    def run(self, stop: threading.Event) -> None:
        while not stop.is_set():
            stop.wait(0.5)


def run_router(args: argparse.Namespace) -> int:
    print(f"zenoh router: {(options := router_options(args)).describe()}", file=sys.stderr)
    return serve(options, lambda s: _Router())
