"""`swarm site init FORMATION --out DIR`: the identities, certificates and access rules of a formation
on a real mesh; `swarm site renew ID` and `swarm site revoke ID` over its life (swarm.site; docs/site.md)."""

from __future__ import annotations

import argparse
import json

from formation_config.checks import check_formation, has_errors
from formation_config.fileformat import load_formation
from formation_config.text import table
from swarm import site as sites
from swarm.site import layout
from vessel.errors import InputError

MAX_DAYS = 36500  # --days: past this a certificate's end date nears the year 9999 that X.509 can hold


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    site = sub.add_parser("site", help="identities, certificates and access rules of a formation")
    ssub = site.add_subparsers(dest="site_command", metavar="COMMAND", required=True)
    init = ssub.add_parser(
        "init", help="make a site: an authority, and a key, certificate and zenoh config for every node",
        description="Make a certificate authority and, for every vessel and virtual leader of FORMATION and "
        "for supervisor, recorder, view, operator and router, a key, a certificate (CN = the id) and a zenoh "
        "config that --zenoh-config takes as it is: mutual TLS only, access rules from the graph, deny by default.")
    init.add_argument("formation", metavar="FORMATION")
    init.add_argument("--out", required=True, metavar="DIR", help="a new (or empty) folder for the site")
    init.add_argument("--endpoint", action="append", default=[], metavar="ID=tls/HOST:PORT",
                      help="where ID listens on the mesh (repeatable); others get HOST:PORT from --host and "
                      "--base-port")
    init.add_argument("--host", default=layout.DEFAULT_HOST,
                      help=f"host of the endpoints not given (default {layout.DEFAULT_HOST}: one machine)")
    init.add_argument("--base-port", type=int, default=layout.DEFAULT_BASE_PORT,
                      help=f"first port of the endpoints not given, counted up (default {layout.DEFAULT_BASE_PORT})")
    init.add_argument("--hub", action="append", metavar="ID",
                      help="every node connects to these (repeatable; default: router)")
    init.add_argument("--router-per-boat", action="store_true",
                      help="each boat runs a router of its own (ID-router, on the boat's endpoint) that its node is "
                      "a client of; the boats' routers connect to the hubs and to each other")
    init.add_argument("--simulation", action="store_true",
                      help="add the simulation's world identity and the nav, act and clock keys")
    init.add_argument("--days", type=int, default=365, help="certificates valid this many days (default 365)")
    init.add_argument("--name", help="site name in the certificates (default: the fleet name)")
    init.add_argument("--json", action="store_true", help="print the site as JSON")
    init.set_defaults(handler=run_init)

    renew = ssub.add_parser("renew", help="a new key and certificate for one identity of a site",
                            description="Re-issue ID's key and certificate with the site's authority (its key must be "
                            "in DIR/ca) and write them into ID's files and zenoh config; copy that config to ID.")
    renew.add_argument("id", metavar="ID")
    renew.add_argument("--site", required=True, metavar="DIR")
    renew.add_argument("--days", type=int, default=365, help="valid this many days (default 365)")
    renew.set_defaults(handler=run_renew)
    revoke = ssub.add_parser("revoke", help="take one identity out of the rules of every node",
                             description="Take ID's rules out of every zenoh config of the site: its certificate then "
                             "opens links on which nothing is allowed. Copy every config to its node.")
    revoke.add_argument("id", metavar="ID")
    revoke.add_argument("--site", required=True, metavar="DIR")
    revoke.set_defaults(handler=run_revoke)
    bundle = ssub.add_parser("bundle", help="every file one boat needs, in a folder to copy onto it",
                             description="Write ID's zenoh config, the formation with its parameter files, the "
                             "hardware file, a systemd unit that starts the node at boot, install.sh and the pinned "
                             "requirements into a new folder (with --wheelhouse: the wheels too, for a boat with no "
                             "network; making them needs one).")
    bundle.add_argument("id", metavar="ID")
    bundle.add_argument("--site", required=True, metavar="DIR")
    bundle.add_argument("--formation", required=True, metavar="FILE")
    bundle.add_argument("--out", required=True, metavar="DIR", help="a new (or empty) folder")
    bundle.add_argument("--hw", metavar="FILE", help="the boat's hardware file (without it the node flies a hull "
                        "of its own: a dry run)")
    bundle.add_argument("--wheelhouse", action="store_true", help="download the wheels for an install offline")
    bundle.add_argument("--platform", help="--wheelhouse for another machine, e.g. manylinux2014_aarch64")
    bundle.set_defaults(handler=run_bundle)


def _days(days: int) -> int:
    if not 1 <= days <= MAX_DAYS:
        raise InputError(f"--days must be between 1 and {MAX_DAYS} (100 years), not {days}")
    return days


def run_renew(args: argparse.Namespace) -> int:
    from swarm.site import renewal

    ends = renewal.renew(args.site, args.id, _days(args.days))
    print(f"{args.id}: a new key and certificate, valid until {ends:%Y-%m-%d %H:%M} UTC; copy "
          f"{layout.load(args.site).config(args.id)} to {args.id}")
    return 0


def run_revoke(args: argparse.Namespace) -> int:
    from swarm.site import renewal

    written = renewal.revoke(args.site, args.id)
    print(f"{args.id} is out of the rules of {len(written)} configs: copy each to its node "
          f"(until then a node with its old config still lets {args.id} in)")
    return 0


def _endpoints(items: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        node_id, sep, endpoint = item.partition("=")
        if not sep or not node_id or not endpoint:
            raise InputError(f"--endpoint must be ID=tls/HOST:PORT, not '{item}'")
        if node_id in out:
            raise InputError(f"--endpoint gives '{node_id}' twice")
        out[node_id] = endpoint
    return out


def run_init(args: argparse.Namespace) -> int:
    formation = load_formation(args.formation)
    findings = check_formation(formation)
    if has_errors(findings):
        first = next(f for f in findings if f.severity == "error")
        raise InputError(f"formation '{args.formation}' has errors, the first: {first.subject}: {first.message} "
                         f"(run 'swarm formation check {args.formation}' for all of them)")
    if not 0 < args.base_port < 65536:
        raise InputError(f"--base-port must be a port number, not {args.base_port}")
    _days(args.days)
    planned = sites.plan(formation, _endpoints(args.endpoint), tuple(args.hub or ("router",)), args.simulation,
                         args.base_port, args.host, args.name, router_per_boat=args.router_per_boat)
    site = sites.write(planned, formation, args.out, args.days)
    if args.json:
        print(json.dumps({"site": site.name, "folder": str(site.folder), "hubs": list(site.hubs),
                          "nodes": {n.id: {"kind": n.kind, "mode": n.mode, "endpoint": n.endpoint,
                                           "config": str(site.config(n.id))} for n in site.nodes.values()}},
                         indent=2))
        return 0
    print(f"site '{site.name}' for fleet '{site.fleet}' in {site.folder}: every node connects to "
          f"{', '.join(site.hubs)}")
    print(table(["id", "kind", "mode", "listens on", "config"],
                [[n.id, n.kind, n.mode, n.endpoint or "-", str(site.config(n.id))] for n in site.nodes.values()]))
    print(f"keep {site.folder / 'ca' / 'ca.key'} off the boats; each node needs only its own zenoh.json5")
    return 0


def run_bundle(args: argparse.Namespace) -> int:
    from pathlib import Path

    from swarm.site.bundle import bundle

    if args.platform and not args.wheelhouse:
        raise InputError("--platform is for --wheelhouse")
    names = bundle(Path(args.site), args.id, Path(args.formation), Path(args.out),
                   Path(args.hw) if args.hw else None, args.wheelhouse, args.platform)
    print(f"wrote {args.out}: {', '.join(names)}; copy it onto {args.id} and run install.sh there as root")
    return 0
