"""`swarm gcs --udp 14550`: the fleet on a ground station over MAVLink (`swarm.observe.gcs`)."""

from __future__ import annotations

import argparse
import sys

import zenoh

from swarm.runtime.processes import serve
from swarm.runtime.session import add_zenoh_arguments, options_from_args
from vessel.errors import InputError


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    g = sub.add_parser("gcs", help="show the fleet on a MAVLink ground station (QGroundControl, Mission Planner)")
    g.add_argument("--udp", default="14550", metavar="[HOST:]PORT",
                   help="where the ground station listens (default 127.0.0.1:14550)")
    g.add_argument("--formation", metavar="FILE", help="the formation file (or --fleet to ask the supervisor)")
    g.add_argument("--fleet")
    g.add_argument("--first-system-id", type=int, default=1,
                   help="the MAVLink system id of the file's first vessel; the others follow in order (default 1)")
    add_zenoh_arguments(g)
    g.set_defaults(handler=run_gcs)


def ground_station(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise InputError(f"--udp is '{text}' but must be PORT or HOST:PORT (for example 14550)")
    return host.strip("[]") or "127.0.0.1", int(port)


def run_gcs(args: argparse.Namespace) -> int:
    from formation_config.fileformat import load_formation
    from swarm.commands.nodes import fetch_formation
    from swarm.observe.gcs import GcsBridge

    to = ground_station(args.udp)
    if not args.formation and not args.fleet:
        raise InputError("give --formation FILE, or --fleet NAME to fetch it from the supervisor")
    formation = load_formation(args.formation) if args.formation else None
    if formation is not None and not 1 <= args.first_system_id <= 256 - len(formation.vessels):
        raise InputError(f"--first-system-id {args.first_system_id} leaves no system id up to 255 for each of the "
                         f"{len(formation.vessels)} vessels")

    def make(session: zenoh.Session) -> GcsBridge:
        f = formation if formation is not None else fetch_formation(session, args.fleet)[0]
        print(f"gcs: fleet '{f.fleet}' to {to[0]}:{to[1]}: " + ", ".join(
            f"{v.id} system {args.first_system_id + k}" for k, v in enumerate(f.vessels)), file=sys.stderr)
        return GcsBridge(session, f, to, args.first_system_id)

    return serve(options_from_args(args), make)
