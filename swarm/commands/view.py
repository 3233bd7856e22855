"""`swarm view --fleet NAME`: the fleet live in Foxglove (WebSocket) and in a built-in web page."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import zenoh

from formation_config.fileformat import load_formation
from formation_config.model import Formation
from swarm.commands.nodes import fetch_formation
from swarm.commands.picture import add_picture_arguments, picture_options
from swarm.runtime.processes import Runner, serve
from swarm.runtime.reach import no_answer
from swarm.runtime.session import add_zenoh_arguments, options_from_args
from vessel.errors import InputError

FORMATION_WAIT_S = 10.0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    view = sub.add_parser(
        "view", help="the fleet live: a Foxglove WebSocket server and a built-in web page",
        description="Bridge a fleet's keys to a Foxglove WebSocket server (open ws://HOST:PORT in Foxglove) and "
        "serve a small web page of the fleet (open http://HOST:HTTP-PORT/ in any browser; it needs no internet).")
    view.add_argument("--fleet", help="fleet name: the formation comes from its supervisor")
    view.add_argument("--formation", metavar="FILE", help="or the formation file itself")
    view.add_argument("--host", default="127.0.0.1",
                      help="address to listen on (default 127.0.0.1: this machine only; 0.0.0.0 for the network)")
    view.add_argument("--port", type=int, default=8765, help="Foxglove WebSocket port (default 8765; 0: any free one)")
    view.add_argument("--http-port", type=int, default=8766, help="web page port (default 8766; 0: any free one)")
    view.add_argument("--rate-hz", type=float, default=5.0,
                      help="how often the newest states, telemetry and picture are sent (default 5)")
    add_picture_arguments(view, scene_rate=False)
    add_zenoh_arguments(view)
    view.set_defaults(handler=run_view)


def run_view(args: argparse.Namespace) -> int:
    from swarm.observe.view import View  # the Foxglove SDK is loaded only for the view
    if not args.fleet and not args.formation:
        raise InputError("name the fleet with --fleet NAME (or give --formation FILE)")
    for name in ("port", "http_port"):
        value = getattr(args, name)
        if not 0 <= value <= 65535:
            raise InputError(f"--{name.replace('_', '-')} {value} is not a port (0 to 65535)")
    if not (math.isfinite(args.rate_hz) and 0.0 < args.rate_hz <= 50.0):
        raise InputError(f"--rate-hz {args.rate_hz:g} is not a rate in (0, 50] Hz")
    lockstep, origin, _scene_hz = picture_options(args)
    loaded = None
    if args.formation:
        formation = load_formation(args.formation)
        loaded = formation, Path(args.formation).read_text(encoding="utf-8")

    def make(session: zenoh.Session) -> Runner:
        formation, text = loaded if loaded is not None else _formation(session, args)
        if args.fleet and formation.fleet != args.fleet:
            raise InputError(f"formation '{args.formation}' is of fleet '{formation.fleet}', not '{args.fleet}'")
        return View(session, formation, text, lockstep, args.host, args.port, args.http_port, origin, args.rate_hz)

    try:
        return serve(options_from_args(args), make)
    except OSError as exc:
        raise InputError(str(exc)) from exc


def _formation(session: zenoh.Session, args: argparse.Namespace) -> tuple[Formation, str]:
    """The fleet's formation from its supervisor; when none answers, the sentence says what was tried."""
    try:
        return fetch_formation(session, args.fleet, FORMATION_WAIT_S)
    except InputError as exc:
        if not str(exc).startswith("no formation"):
            raise
        raise InputError(no_answer(f"no formation for fleet '{args.fleet}'", "no supervisor of that fleet answered",
                                   args, session, FORMATION_WAIT_S)) from None
