"""`swarm fleet up F`: a router, the supervisor, every virtual leader and every vessel (with a local
hull) as processes on this machine; the quickest way to watch a formation move. Ctrl-C, SIGTERM or
SIGHUP stops them all; if one dies the rest are torn down and the launcher says which and why; if
the launcher is killed outright, each child sees its lifeline break and stops by itself.

The router listens on tcp/127.0.0.1:7447, where `swarm status` and `swarm cmd` look by default,
when that port is free, and on a free port otherwise (`--port` chooses). The launcher prints the
endpoint as a `SWARM_CONNECT=...` line, which those commands read from the environment.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from formation_config.checks import check_formation, has_errors
from formation_config.fileformat import load_formation
from swarm.runtime.plan import FleetOptions, ProcessSpec, Reach, plan_fleet
from swarm.runtime.processes import STOP_SIGNALS, Child, Lifeline, port_is_free, terminate, wait_for_port
from swarm.runtime.reach import DEFAULT_PORT, choose_port, connect_line
from swarm.runtime.session import Declared, SessionOptions
from swarm.site import Site
from swarm.site import load as load_site
from swarm.wire import codec, keys
from vessel.errors import InputError


@dataclass
class Fleet:
    """The processes of one formation on this machine."""

    formation_path: str
    port: int
    side_force_n: float = 0.0
    children: list[Child] = field(default_factory=list)
    site: Site | None = None  # run every process with its identity and rules from this site
    host: str = "127.0.0.1"  # of the router
    specs: list[ProcessSpec] = field(default_factory=list)  # the plan of `children`

    def plan(self) -> None:
        """Check the formation (and the site) and plan its processes (`swarm.runtime.plan`)."""
        f = load_formation(self.formation_path)
        findings = check_formation(f)
        if has_errors(findings):
            raise InputError(f"formation '{self.formation_path}' has errors; run "
                             f"'swarm formation check {self.formation_path}'")
        self.formation = f
        if self.site is not None:
            self.site.check_formation(f)
            self.host, self.port = self.site.host_port("router")
        self.reach = Reach(f"tcp/127.0.0.1:{self.port}", self.site)
        epoch = time.time() + 3.0  # every leader shares t = 0, once the vessels are up
        self.specs = plan_fleet(f, FleetOptions(self.formation_path, self.reach, epoch=epoch,
                                                side_force_n=self.side_force_n))
        self.children = [spec.child() for spec in self.specs]

    def watcher(self) -> SessionOptions:
        """The launcher's own session (it reads telemetry): the site's view identity, or the router."""
        return self.reach.of("view")

    def start(self, lifeline: Lifeline | None = None, stop: threading.Event | None = None,
              log_dir: Path | None = None) -> None:
        """Start the router, wait for its port, then the rest (not after `stop` is set); each
        process's output to `log_dir`/NAME.log where given."""
        self.children[0].start(log_dir, lifeline=lifeline)
        if not wait_for_port(self.port, 10.0, self.host):
            raise InputError(f"the router did not open port {self.host}:{self.port} within 10 s")
        for child in self.children[1:]:
            if stop is not None and stop.is_set():
                return
            child.start(log_dir, lifeline=lifeline)

    def dead(self) -> list[tuple[str, int]]:
        return [(c.name, code) for c in self.children if (code := c.exit_code()) is not None]

    def stop(self, grace_s: float = 3.0) -> list[str]:
        """SIGTERM every child (by pid, routers last), then SIGKILL what is left; returns those killed."""
        return terminate(self.children, grace_s)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    fleet = sub.add_parser("fleet", help="every process of a formation on this machine")
    fsub = fleet.add_subparsers(dest="fleet_command", metavar="COMMAND", required=True)
    up = fsub.add_parser("up", help="router, supervisor, leaders and vessels with local hulls")
    up.add_argument("formation")
    up.add_argument("--port", type=int,
                    help=f"router port on 127.0.0.1 (default: {DEFAULT_PORT} when free, else a free one)")
    up.add_argument("--side-force-n", type=float, default=0.0, help="steady side force on each hull [N]")
    up.add_argument("--duration", type=float, help="stop by itself after this many seconds")
    up.add_argument("--site", metavar="DIR", help="run every process with its identity, mutual TLS and access "
                    "rules from this site ('swarm site init'); the router's port is the site's")
    up.add_argument("--logs", metavar="DIR", help="where each process writes its output, DIR/NAME.log (default: a "
                    "new folder under the system's temporary folder, printed at the start)")
    up.set_defaults(handler=run_fleet_up)


def _log_dir(given: str | None, fleet: str) -> Path:
    """The folder of the processes' logs: `given` (made if need be), else a new one in the temporary folder."""
    if given is None:
        return Path(tempfile.mkdtemp(prefix=f"swarm-fleet-{fleet}-{time.strftime('%Y%m%d-%H%M%S')}-"))
    folder = Path(given)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--logs {given}: the folder cannot be made ({exc.strerror})") from exc
    return folder


def run_fleet_up(args: argparse.Namespace) -> int:
    if args.site and args.port:
        raise InputError("--port is for a fleet without --site: a site's router listens where the site says")
    if args.port is not None and not 1 <= args.port <= 65535:
        raise InputError(f"--port {args.port} is not a port (1 to 65535)")
    if args.duration is not None and not 0.0 < args.duration < math.inf:
        raise InputError(f"--duration must be a positive number of seconds, not {args.duration:g}")
    if not math.isfinite(args.side_force_n):
        raise InputError(f"--side-force-n must be a finite number, not {args.side_force_n:g}")
    if args.port is not None and not port_is_free(args.port):
        raise InputError(f"--port {args.port}: something already listens on 127.0.0.1:{args.port}")
    port = args.port or (0 if args.site else choose_port(DEFAULT_PORT))
    site = load_site(args.site).on_one_machine() if args.site else None
    fleet = Fleet(args.formation, port, args.side_force_n, site=site)
    fleet.plan()
    stop = threading.Event()

    def handle(signum: int, frame: Any) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, handle) for sig in STOP_SIGNALS}
    lifeline = Lifeline()
    latest: dict[str, codec.Telemetry] = {}
    code = 0
    try:
        endpoint = f"tcp/127.0.0.1:{fleet.port}"
        if fleet.site is None:
            print(connect_line(endpoint), flush=True)
            if args.port is None and fleet.port != DEFAULT_PORT:
                print(f"port {DEFAULT_PORT} is taken, so this fleet listens on {fleet.port}: in the shell of "
                      f"'swarm status' and 'swarm cmd', run 'export {connect_line(endpoint)}' first "
                      f"(or give them --connect {endpoint})", file=sys.stderr, flush=True)
        logs = _log_dir(args.logs, fleet.formation.fleet)
        print(f"logs: {logs} (one per process: {', '.join(c.name + '.log' for c in fleet.children)})", flush=True)
        fleet.start(lifeline, stop, logs)
        with fleet.watcher().open() as session:

            def on_telemetry(sample: zenoh.Sample) -> None:
                try:
                    msg = codec.decode(sample.payload.to_bytes(), "T", keys.id_from_key(str(sample.key_expr)))
                except codec.WireError:
                    return
                assert isinstance(msg, codec.Telemetry)
                latest[msg.id] = msg

            declared = Declared()
            declared.add(session.declare_subscriber(keys.all_telemetry(fleet.formation.fleet), on_telemetry))
            where = f"the site {args.site}" if args.site else endpoint
            print(f"fleet '{fleet.formation.fleet}' up on {where}: "
                  f"{', '.join(c.name for c in fleet.children)}; Ctrl-C stops", flush=True)
            started = time.monotonic()
            while not stop.wait(2.0):
                dead = fleet.dead()
                if dead:
                    for name, rc in dead:
                        print(f"{name} exited with code {rc}; stopping the fleet (its log: {logs / (name + '.log')})",
                              file=sys.stderr)
                    code = 1
                    break
                parts = []
                for vid in sorted(latest):
                    tel = latest[vid]
                    err = "-" if not math.isfinite(tel.error_m) else f"{tel.error_m:.2f} m"
                    parts.append(f"{vid} {tel.mode} {err}")
                elapsed = time.monotonic() - started
                print(f"t+{elapsed:5.0f} s  " + ("; ".join(parts) or "waiting"), flush=True)
                if args.duration is not None and time.monotonic() - started >= args.duration:
                    break
            declared.close()
    finally:
        killed = fleet.stop()
        lifeline.close()
        for sig, old in previous.items():
            signal.signal(sig, old)
        if killed:
            print(f"killed after the grace period: {', '.join(killed)}", file=sys.stderr)
    print("fleet down", flush=True)
    return code

