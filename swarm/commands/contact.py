"""`swarm contact`: other craft told to the fleet by the operator, or from an AIS receiver.

    swarm contact add ID --at NORTH,EAST [--course-deg D] [--speed-mps S] [--length-m L] [--beam-m B]
                      [--name TEXT] (--fleet NAME | --formation FILE)
    swarm contact clear ID (--fleet NAME | --formation FILE)
    swarm contact ais --udp HOST:PORT --formation FILE [--every-s 5]

Each puts a `ContactReport` on `swarm/<fleet>/contact/<id>`, which every virtual leader takes (the
fleet gives way to it, `swarm.core.fleet_pilot`) and the live view draws. An operator's contact
is kept until it is cleared (a buoy laid for the day, the crew's launch at anchor) and carried on
at its course and speed; `clear` makes every leader forget it. `ais` reads an AIS receiver's
sentences (`swarm.roles.ais`) about the formation's origin and puts each contact they move, and
every fresh contact again every `--every-s`, so that a leader started later hears them too.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time

import zenoh

from formation_config.fileformat import load_formation
from swarm.commands.hw_common import until_signal
from swarm.commands.nodes import fleet_of
from swarm.core.fleet_watch import report_of
from swarm.runtime.session import add_zenoh_arguments, options_from_args
from swarm.wire import codec, keys
from vessel.errors import InputError


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    ct = sub.add_parser("contact", help="tell the fleet of another craft (or of one gone), or feed it AIS",
                        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    csub = ct.add_subparsers(dest="contact_command", metavar="COMMAND", required=True)
    add = csub.add_parser("add", help="a craft at a place, on a course and speed, until cleared")
    add.add_argument("id", help="the craft's name on the wire (letters, digits, '_', '-', '.')")
    add.add_argument("--at", required=True, metavar="NORTH,EAST", help="where it is [m] in the formation's frame")
    add.add_argument("--course-deg", type=float, default=0.0, help="its course over ground (default 0: North)")
    add.add_argument("--speed-mps", type=float, default=0.0, help="its speed over ground (default 0: at rest)")
    add.add_argument("--length-m", type=float, help="its length (default: unknown, a dinghy's is assumed)")
    add.add_argument("--beam-m", type=float, help="its beam")
    add.add_argument("--name", default="", help="a name for the crew")
    clear = csub.add_parser("clear", help="the craft is gone: every leader forgets it")
    clear.add_argument("id")
    ais = csub.add_parser("ais", help="put the contacts an AIS receiver's sentences over UDP give")
    ais.add_argument("--udp", required=True, metavar="HOST:PORT", help="where the receiver's sentences arrive")
    ais.add_argument("--every-s", type=float, default=5.0, help="put every fresh contact again this often")
    ais.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    for p in (add, clear, ais):
        p.add_argument("--fleet")
        p.add_argument("--formation", metavar="FILE", help="the formation (ais: its [origin] places the craft)")
        add_zenoh_arguments(p)
    add.set_defaults(handler=run_add)
    clear.set_defaults(handler=run_clear)
    ais.set_defaults(handler=run_ais)


def _finite(value: float | None, flag: str, least: float = -math.inf) -> None:
    if value is not None and not (math.isfinite(value) and value >= least):
        raise InputError(f"{flag} must be a finite number{'' if least == -math.inf else f' of at least {least:g}'}, "
                         f"not {value:g}")


def operator_report(args: argparse.Namespace) -> codec.ContactReport:
    """The operator's report that `swarm contact add` puts (checked in one sentence each)."""
    cid = keys.check_chunk(args.id, "contact id")
    try:
        north, east = (float(x) for x in args.at.split(","))
    except ValueError:
        raise InputError(f"--at wants NORTH,EAST in metres such as 40,-12.5, not {args.at!r}") from None
    for value, flag in ((north, "--at"), (east, "--at"), (args.course_deg, "--course-deg")):
        _finite(value, flag)
    _finite(args.speed_mps, "--speed-mps", 0.0)
    for value, flag in ((args.length_m, "--length-m"), (args.beam_m, "--beam-m")):
        _finite(value, flag, 0.1)
    return codec.ContactReport(cid, time.time(), north, east, math.radians(args.course_deg) % (2.0 * math.pi),
                               args.speed_mps, math.nan if args.length_m is None else args.length_m,
                               math.nan if args.beam_m is None else args.beam_m, "operator", args.name[:64])


MATCH_WAIT_S = 3.0  # how long a one-off report waits for a subscriber of it (a leader, the view) to be reachable


def _matching(publisher: zenoh.Publisher) -> bool:
    """Whether a subscriber takes the publisher's key (zenoh 1.10 gives a status with `matching`;
    its type stubs say a bool)."""
    status: object = publisher.matching_status
    return bool(getattr(status, "matching", status))


def _put(args: argparse.Namespace, report: codec.ContactReport) -> bool:
    """Put the report once something takes it (a put before the routes are up is lost), or after
    `MATCH_WAIT_S` anyway; whether something took it."""
    fleet = fleet_of(args)
    with options_from_args(args).open() as session:
        publisher = session.declare_publisher(keys.contact(fleet, report.id),
                                              congestion_control=zenoh.CongestionControl.BLOCK)
        deadline = time.monotonic() + MATCH_WAIT_S
        pause = threading.Event()
        while not _matching(publisher) and time.monotonic() < deadline:
            pause.wait(0.02)
        matched = _matching(publisher)
        publisher.put(codec.encode(report))
        publisher.undeclare()
        return bool(matched)


def run_add(args: argparse.Namespace) -> int:
    report = operator_report(args)
    heard = _put(args, report)
    print(f"contact {report.id}: N {report.x:g} E {report.y:g} m, course {args.course_deg:g} deg, "
          f"{report.speed_mps:g} m/s, told to fleet '{fleet_of(args)}'"
          + ("" if heard else " (nothing of the fleet is listening: a leader started later will not know of it)"))
    return 0


def run_clear(args: argparse.Namespace) -> int:
    cid = keys.check_chunk(args.id, "contact id")
    heard = _put(args, codec.ContactReport(cid, time.time(), 0.0, 0.0, 0.0, 0.0, source="operator", cleared=True))
    print(f"contact {cid}: cleared for fleet '{fleet_of(args)}'" + ("" if heard else " (nothing of it is listening)"))
    return 0


def run_ais(args: argparse.Namespace) -> int:
    from swarm.roles.ais import AisReceiver
    from vessel.hw.config import parse_host_port

    if not args.formation:
        raise InputError("swarm contact ais needs --formation FILE: its [origin] places the craft")
    formation = load_formation(args.formation)
    if formation.origin is None:
        raise InputError(f"formation '{formation.fleet}' has no [origin] (lat, lon): AIS positions cannot be placed")
    _finite(args.every_s, "--every-s", 0.1)
    host, port = parse_host_port(args.udp, "--udp")
    fleet = formation.fleet
    with options_from_args(args).open() as session:
        try:
            rx = AisReceiver(host, port, (*formation.origin, 0.0), alert=lambda level, code, text: print(
                f"{level}: {code}: {text}", file=sys.stderr, flush=True))
        except OSError as exc:
            raise InputError(f"--udp {args.udp}: cannot listen there ({exc.strerror})") from exc
        print(f"AIS: listening on UDP {host}:{rx.port} for fleet '{fleet}'", file=sys.stderr, flush=True)
        sent: dict[str, tuple[float, float]] = {}  # id -> (the report's time, when it was put)
        with until_signal() as stop:
            try:
                end = math.inf if args.seconds is None else time.monotonic() + args.seconds
                while not stop.is_set() and time.monotonic() < end:
                    now = time.monotonic()
                    fresh = rx.contacts()
                    for c in fresh:
                        last = sent.get(c.id)
                        if last is None or last[0] != c.t or now - last[1] >= args.every_s:
                            session.put(keys.contact(fleet, c.id), codec.encode(report_of(c)))
                            sent[c.id] = (c.t, now)
                    sent = {k: v for k, v in sent.items() if k in {c.id for c in fresh}}
                    rx.received.wait(0.2)
                    rx.received.clear()
            finally:
                rx.close()
    return 0
