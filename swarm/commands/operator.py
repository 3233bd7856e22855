"""`swarm cmd`: the operator's commands to the nodes of a fleet.

A mode's command (start, hold, stop, abort; return: home, and keep station there) goes to one
node's command key (`--id`) or to every node's (`--all`, sent as `operator`: a node takes a
wildcard command from the operator alone, `swarm.core.commands`). `clear ID` tells every node and
the supervisor that a lost boat's hull is out of the way (`swarm.core.lost`); each answers what it
did.
"""

from __future__ import annotations

import argparse
import sys
import time

from formation_config.fileformat import load_formation
from swarm.commands.nodes import fetch_formation, fleet_of
from swarm.core.commands import OPERATOR
from swarm.runtime.reach import gather_acks, no_answer, present
from swarm.runtime.session import add_zenoh_arguments, options_from_args
from swarm.wire import codec, keys
from vessel.errors import InputError

COMMANDS = ("start", "hold", "stop", "abort", "return", codec.CLEAR)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    cm = sub.add_parser("cmd", help="send start, hold, stop, abort or return (home); or clear a lost boat's hull")
    cm.add_argument("command", choices=COMMANDS)
    cm.add_argument("subject", nargs="?", metavar="ID",
                    help="clear: the lost boat whose hull is out of the way (every node and the supervisor forget it)")
    cm.add_argument("--fleet")
    cm.add_argument("--formation", metavar="FILE")
    target = cm.add_mutually_exclusive_group()
    target.add_argument("--id", help="one vessel or leader")
    target.add_argument("--all", action="store_true", help="every vessel and leader")
    cm.add_argument("--timeout", type=float, default=3.0)
    add_zenoh_arguments(cm)
    cm.set_defaults(handler=run_cmd)



def run_cmd(args: argparse.Namespace) -> int:
    fleet = fleet_of(args)
    clear = args.command == codec.CLEAR
    if clear and (args.subject is None or args.id):
        raise InputError("clear needs the lost boat's id, and goes to every node: swarm cmd clear ID")
    if not clear and (args.subject is not None or not (args.id or args.all)):
        raise InputError(f"'{args.command}' takes no id of its own: give --id ID or --all")
    every = args.all or clear
    target = "*" if every else keys.check_chunk(args.id, "id")
    key = keys.all_cmds(fleet) if every else keys.cmd(fleet, target)
    subject = keys.check_chunk(args.subject, "id") if clear else ""
    payload = codec.encode(codec.CommandMessage(args.command, target, time.time(), OPERATOR, subject))
    with options_from_args(args).open() as session:
        expected = None
        if every:  # every leader and vessel of the formation must answer
            try:
                f = load_formation(args.formation) if args.formation else fetch_formation(
                    session, fleet, min(2.0, args.timeout))[0]
                expected = [x.id for x in f.leaders] + [v.id for v in f.vessels]
                if clear:  # the lost boat is not asked; the supervisor keeps lost hulls too
                    expected = [x for x in expected if x != subject] + [keys.SUPERVISOR_ID]
            except InputError:
                expected = None  # no file and no supervisor: whoever answers
        acks = gather_acks(session, fleet, target, payload, expected, args.timeout)
        if not acks:
            print("swarm: error: " + no_answer(f"nobody answered '{args.command}' on {key}",
                                               f"no node of fleet '{fleet}' answered", args, session,
                                               args.timeout), file=sys.stderr)
            return 1
        missing = [x for x in expected or () if x not in acks]
        alive = present(session, fleet) if missing else set()
    absent = [x for x in missing if x not in alive]
    silent = [x for x in missing if x in alive]
    if absent:
        print(f"swarm: not running (no liveliness token), so not commanded: {', '.join(absent)}", file=sys.stderr)
    if silent:
        print(f"swarm: error: {', '.join(silent)} did not answer '{args.command}' within {args.timeout:g} s",
              file=sys.stderr)
    for ack in sorted(acks.values(), key=lambda a: a.id):
        print(f"{ack.id}: {'accepted' if ack.accepted else 'refused'} {ack.command} ({ack.mode}; {ack.text})")
    return 0 if all(a.accepted for a in acks.values()) and not silent else 1
