"""How the operator's tools find a fleet on this machine, and what they say when they do not.

`swarm fleet up` listens on the default endpoint (tcp/127.0.0.1:7447, where `status` and `cmd`
connect without options) when that port is free, and on a free port otherwise; either way it
prints a `SWARM_CONNECT=<endpoint>` line, which `status`, `cmd` and every other subcommand read
from the environment when no `--connect` is given. When nothing answers, `status` and `cmd` say
which endpoints they tried, where those came from, and whether any zenoh node was reached there.
"""

from __future__ import annotations

import argparse
import os

import zenoh

from swarm.processes import free_port, port_is_free
from swarm.session import DEFAULT_ENDPOINT

DEFAULT_PORT = int(DEFAULT_ENDPOINT.rsplit(":", 1)[1])
CONNECT_ENV = "SWARM_CONNECT"


def choose_port(preferred: int = DEFAULT_PORT) -> int:
    """`preferred` when nobody listens there, else a free loopback port."""
    return preferred if port_is_free(preferred) else free_port()


def connect_line(endpoint: str) -> str:
    """The line a launcher prints for the operator's shell (`export` it, or `eval` it)."""
    return f"{CONNECT_ENV}={endpoint}"


def endpoints_tried(args: argparse.Namespace) -> str:
    """The endpoints a command connected to and where they came from, as words."""
    if getattr(args, "zenoh_config", None) and not args.connect:
        return f"the endpoints of zenoh config file '{args.zenoh_config}'"
    if args.connect:
        return f"{', '.join(args.connect)} (--connect)"
    env = os.environ.get(CONNECT_ENV)
    if env:
        return f"{env} (${CONNECT_ENV})"
    return (f"{DEFAULT_ENDPOINT} (the default: no --connect and no ${CONNECT_ENV}; "
            "'swarm fleet up' prints the line to set)")


def nodes_reached(session: zenoh.Session) -> int:
    """How many zenoh routers and peers this session is linked to now."""
    return len(list(session.info.routers_zid())) + len(list(session.info.peers_zid()))


def no_answer(what: str, nobody: str, args: argparse.Namespace, session: zenoh.Session,
              timeout_s: float) -> str:
    """One sentence: `what` went unanswered within `timeout_s`, which endpoints were tried, and
    whether a zenoh node was reached there (then `nobody` says who did not answer)."""
    tried = endpoints_tried(args)
    reached = nodes_reached(session)
    if reached == 0:
        return f"{what} within {timeout_s:g} s: tried {tried} and reached no zenoh node there"
    return (f"{what} within {timeout_s:g} s: tried {tried} and reached {reached} zenoh "
            f"node{'s' if reached != 1 else ''} there, but {nobody}")
