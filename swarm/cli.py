"""The `swarm` command: one entry point, subcommands contributed by the packages.

`swarm` registers its own subcommands; packages above it in the layers (``sim_harness``) add theirs
through the ``usv_swarm.commands`` entry-point group, each naming a ``register(subparsers)``
callable, so the command never imports upwards. Every subcommand sets ``handler(args) -> int``.

Exit codes: 0 success, 1 a failure while running, 2 bad input (flags, files), 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from importlib.metadata import entry_points

from formation_config import commands as formation_commands
from swarm.commands import analyze, hw, nodes, view
from vessel.errors import SwarmError

ENTRY_POINT_GROUP = "usv_swarm.commands"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm",
        description="Formation control for small unmanned surface vessels (Schoerling et al.).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    analyze.register(sub)
    formation_commands.register(sub)
    nodes.register(sub)
    hw.register(sub)
    view.register(sub)
    for entry in entry_points(group=ENTRY_POINT_GROUP):
        entry.load()(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (tests call this directly)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse has printed the usage error or the help
        return int(exc.code) if isinstance(exc.code, int) else 2
    try:
        return int(args.handler(args))
    except SwarmError as exc:
        print(f"swarm: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("swarm: interrupted", file=sys.stderr)
        return 130


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())
