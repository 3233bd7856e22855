"""How the operator's tools find a fleet on this machine, and what they say when they do not.

`swarm fleet up` listens on the default endpoint (tcp/127.0.0.1:7447, where `status` and `cmd`
connect without options) when that port is free, and on a free port otherwise; either way it
prints a `SWARM_CONNECT=<endpoint>` line, which `status`, `cmd` and every other subcommand read
from the environment when no `--connect` is given. When nothing answers, `status` and `cmd` say
which endpoints they tried, where those came from, and whether any zenoh node was reached there.
`cmd --all` makes sure that every leader and vessel of the formation answered (`gather_acks`).
"""

from __future__ import annotations

import argparse
import json
import os
import threading
import time
from typing import Any

import zenoh

from swarm.runtime.processes import free_port, port_is_free
from swarm.runtime.session import DEFAULT_ENDPOINT
from swarm.wire import codec, keys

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


def gather_acks(session: zenoh.Session, fleet: str, target: str, payload: bytes,
                expected: list[str] | None, timeout_s: float) -> dict[str, codec.Ack]:
    """Send a command and collect the acks, by node id, within `timeout_s`.

    One node (`target` an id): until it answers. Every node (`target` "*"): the fleet's command
    keys at once, then each node of `expected` that has not answered on its own key, until all have
    (a session just opened may not yet know every queryable: one `cmd/*` query answered by only
    some of the fleet was seen here); without `expected`, the first answers are taken. Commands are
    idempotent (a second start or stop changes nothing), so a repeat to a slow node is harmless."""
    asking = [keys.all_cmds(fleet) if target == "*" else keys.cmd(fleet, target)]
    acks: dict[str, codec.Ack] = {}
    deadline = time.monotonic() + timeout_s
    pause = threading.Event()  # never set: a bounded wait between rounds
    while asking and time.monotonic() < deadline:
        for key in asking:
            for ack in replies(session, key, "K", max(0.1, min(1.0, deadline - time.monotonic())), payload):
                assert isinstance(ack, codec.Ack)
                acks[ack.id] = ack
        if target != "*" or (expected is None and acks):
            asking = [] if acks else asking
        elif expected is not None:
            asking = [keys.cmd(fleet, x) for x in expected if x not in acks]
        if asking:
            pause.wait(min(0.2, max(0.0, deadline - time.monotonic())))
    return acks


def replies(session: zenoh.Session, key: str, tag: str, timeout_s: float, payload: bytes | None = None,
            every: bool = False) -> list[codec.Message]:
    """The messages of kind `tag` that answer one query on `key` within `timeout_s`, each decoded
    and checked; a reply that is an error or does not decode is left out. `every`: each answer, not
    zenoh's consolidated one (a second, different answer must be seen to be refused)."""
    mode = zenoh.ConsolidationMode.NONE if every else zenoh.ConsolidationMode.DEFAULT
    out = []
    for reply in session.get(key, payload=payload, timeout=timeout_s, consolidation=mode):
        if reply.ok is None:
            continue
        try:
            out.append(codec.decode(reply.ok.payload.to_bytes(), tag))
        except codec.WireError:
            continue
    return out


def present(session: zenoh.Session, fleet: str, timeout_s: float = 1.0) -> set[str]:
    """The ids whose liveliness tokens are up now."""
    ids = set()
    for reply in session.liveliness().get(keys.all_alive(fleet), timeout=timeout_s):
        if reply.ok is not None and (node_id := keys.id_from_key(str(reply.ok.key_expr))):
            ids.add(node_id)
    return ids


def query_status(session: zenoh.Session, fleet: str, timeout_s: float) -> dict[str, Any] | None:
    """The supervisor's status report of `fleet` (a dict with a list of nodes), or None when no
    supervisor answers with one within `timeout_s`."""
    for reply in session.get(keys.status(fleet), timeout=timeout_s):
        if reply.ok is None:
            continue
        try:
            report = json.loads(reply.ok.payload.to_bytes())
        except ValueError:
            continue
        if isinstance(report, dict) and isinstance(report.get("nodes"), list):
            return report
    return None
