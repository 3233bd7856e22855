"""`swarm formation apply FILE --fleet NAME`: ask the supervisor to fly a new version of the formation.

The file is checked here first (as `swarm formation check` does), then sent; the supervisor checks
it again against the fleet as it is (the transition check needs where the boats are) and answers
with the version and its switch time, or with the findings that refused it (nothing changes). Exit
0 when accepted, 1 when refused, 2 for a file that cannot be sent or no answer.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from formation_config.checks import check_formation, has_errors
from formation_config.fileformat import parse_formation
from swarm.core.versions import APPLY_BUDGET_S
from swarm.roles.versions import ask_apply
from swarm.runtime.reach import no_answer
from swarm.runtime.session import add_zenoh_arguments, options_from_args
from swarm.wire import keys
from vessel.errors import InputError


def register(cmds: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    ap = cmds.add_parser("apply", help="send a new version of the formation to a running fleet's supervisor")
    ap.add_argument("file")
    ap.add_argument("--fleet", required=True, help="the running fleet (the file must be for it)")
    ap.add_argument("--timeout", type=float, default=5.0,
                    help="seconds to wait for the supervisor (default 5); once it says it is checking, its verdict "
                    f"is waited for up to {APPLY_BUDGET_S:g} s more")
    ap.add_argument("--json", action="store_true", help="print the supervisor's answer as JSON")
    add_zenoh_arguments(ap)
    ap.set_defaults(handler=run_apply)


def run_apply(args: argparse.Namespace) -> int:
    fleet = keys.check_chunk(args.fleet, "fleet name")
    path = Path(args.file)
    try:
        text = path.read_text("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read formation file '{path}': {exc}") from None
    formation = parse_formation(text, str(path), path.parent)
    if formation.fleet != fleet:
        raise InputError(f"'{path}' is for fleet '{formation.fleet}', not '{fleet}'")
    errors = [f for f in check_formation(formation) if f.severity == "error"]
    if has_errors(errors):
        for f in errors:
            print(f"{path}: error: {f.subject}: {f.message}", file=sys.stderr)
        return 1
    with options_from_args(args).open() as session:
        answer = ask_apply(session, fleet, text, args.timeout)
        if answer is None:
            print("swarm: error: " + no_answer(f"nobody answered on {keys.formation_apply(fleet)}",
                                               "the supervisor did not answer", args, session, args.timeout),
                  file=sys.stderr)
            return 2
    if args.json:
        print(json.dumps(answer, indent=2))
    elif answer.get("accepted"):
        print(f"version {answer['version']} accepted: switching {_when(float(answer['switch_at']))}")
    else:
        for finding in answer.get("findings", []):
            print(f"refused: {finding}")
    return 0 if answer.get("accepted") else 1


def _when(at: float, now: float | None = None) -> str:
    """A switch time as the operator reads it: a clock time (UTC) and how soon, for a wall-clock
    time; the simulated time of a lockstep run (which starts at 0) as it is."""
    import datetime
    import time

    if at < 1e9:  # a simulated time: a lockstep world's clock starts at 0
        return f"at t = {at:.2f} s (simulated)"
    now = time.time() if now is None else now
    clock = datetime.datetime.fromtimestamp(at, datetime.UTC).strftime("%H:%M:%S.%f")[:10]
    return f"at {clock} UTC (in {at - now:.1f} s)"
