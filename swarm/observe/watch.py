"""`swarm status --watch`: the fleet as a live table in the terminal (rich's `Live` and `Table`).

Each refresh (every `--interval` seconds, 0.5 by default: 2 Hz) asks the supervisor for its status,
as `swarm status` does (presence, state age, its alerts about each node), and adds what only the
vessels' own messages carry, taken from subscriptions that only decode and store:
- the mode and why (telemetry's reason: "speed and heading in tune", "stop commanded", ...);
- the control point's error [m];
- saturation: the share of the vessel's telemetry of the last `SATURATION_WINDOW_S` seconds that
  had the actuators saturated;
- the last alert, the vessel's own or the supervisor's about it, whichever came last;
- a row for each craft about (a contact on swarm/<fleet>/contact/<id>): where it is, its course
  and speed, how old its report is, and what the fleet does about it (the first leader's
  `colregs.*` alerts name the craft: "gives way", "stands on", "past").
Without an answer from the supervisor the table still shows the telemetry and its caption says what
was tried. The watch ends on Ctrl-C, SIGTERM or SIGHUP (exit 0, the session closed), or after
`--count` refreshes or `--duration` seconds.
On a terminal the table is redrawn in place; written to a file or a pipe, only the last one is.
"""

from __future__ import annotations

import argparse
import math
import signal
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh
from rich.console import Console
from rich.live import Live
from rich.table import Table

from swarm.runtime.processes import STOP_SIGNALS
from swarm.runtime.reach import endpoints_tried, query_status
from swarm.runtime.session import Declared, direct, options_from_args
from swarm.wire import codec, keys
from swarm.wire.keys import SUPERVISOR_ID
from vessel.errors import InputError

SATURATION_WINDOW_S = 5.0
MODE_STYLES = {"formation": "green", "init": "yellow", "rejoin": "yellow", "degraded": "yellow",
               "failsafe": "bold red", "idle": "dim", "manual": "cyan"}
COLUMNS = ("id", "kind", "alive", "mode", "why", "error [m]", "state age [s]", "saturated", "last alert")


@dataclass
class Seen:
    """What the watch has seen of one node (receive times on the watch's monotonic clock)."""

    telemetry: codec.Telemetry | None = None
    saturated: deque[tuple[float, bool]] = field(default_factory=deque)
    alert: tuple[float, str] | None = None
    supervisor_alert: str | None = None


class FleetWatch:
    """The subscriptions and the status query behind the table; `table()` builds one frame."""

    def __init__(self, session: zenoh.Session, fleet: str, clock: Callable[[], float] = time.monotonic) -> None:
        self.session = session
        self.fleet = fleet
        self.clock = clock
        self.seen: dict[str, Seen] = {}
        self.contacts: dict[str, tuple[float, codec.ContactReport]] = {}  # id -> (when heard, the newest report)
        self.fleet_role: dict[str, str] = {}  # contact id -> what the fleet does about it (its leader's alerts)
        self.frames = 0
        self._lock = threading.Lock()
        self._declared = Declared()  # undeclared together at the end

    def start(self) -> None:
        s, f = self.session, self.fleet
        self._declared.add(s.declare_subscriber(keys.all_telemetry(f), direct(self._on_telemetry)))
        self._declared.add(s.declare_subscriber(keys.all_alerts(f), direct(self._on_alert)))
        self._declared.add(s.declare_subscriber(keys.all_contacts(f), direct(self._on_contact)))

    def _on_contact(self, sample: zenoh.Sample) -> None:
        try:
            msg = codec.decode(sample.payload.to_bytes(), "O")
        except codec.WireError:
            return
        assert isinstance(msg, codec.ContactReport)
        with self._lock:
            if msg.cleared:
                self.contacts.pop(msg.id, None)
            else:
                self.contacts[msg.id] = (self.clock(), msg)

    def close(self) -> None:
        self._declared.close()

    def _on_telemetry(self, sample: zenoh.Sample) -> None:
        node_id = keys.id_from_key(str(sample.key_expr))
        try:
            msg = codec.decode(sample.payload.to_bytes(), "T", node_id)
        except codec.WireError:
            return
        assert isinstance(msg, codec.Telemetry)
        now = self.clock()
        with self._lock:
            seen = self.seen.setdefault(msg.id, Seen())
            seen.telemetry = msg
            seen.saturated.append((now, bool(msg.flags & codec.FLAG_SATURATED)))
            while seen.saturated and seen.saturated[0][0] < now - SATURATION_WINDOW_S:
                seen.saturated.popleft()

    def _on_alert(self, sample: zenoh.Sample) -> None:
        node_id = keys.id_from_key(str(sample.key_expr))
        if node_id == SUPERVISOR_ID:
            return  # the supervisor's alerts come per node with its status
        try:
            msg = codec.decode(sample.payload.to_bytes(), "A", node_id)
        except codec.WireError:
            return
        assert isinstance(msg, codec.Alert)
        with self._lock:
            self.seen.setdefault(msg.id, Seen()).alert = (self.clock(), f"{msg.level}: {msg.code}: {msg.text}")
            craft = msg.text.split(":", 1)[0].split(" ", 1)[0]
            if msg.code == "colregs.encounter":
                self.fleet_role[craft] = "gives way" if "gives way" in msg.text else "stands on"
            elif msg.code == "colregs.clear":
                self.fleet_role[craft] = "past"

    def query_status(self, timeout_s: float) -> dict[str, Any] | None:
        """The supervisor's status report, or None when it does not answer within `timeout_s`."""
        return query_status(self.session, self.fleet, timeout_s)

    def rows(self, status: dict[str, Any] | None) -> list[list[str]]:
        """One row per node: the supervisor's nodes in formation order, then any other telemetry."""
        now = self.clock()
        nodes = {n["id"]: n for n in (status or {}).get("nodes", [])}
        with self._lock:
            for node_id, node in nodes.items():
                alerts = node.get("alerts") or []
                seen = self.seen.setdefault(node_id, Seen())
                if alerts and alerts[-1] != seen.supervisor_alert:
                    # Alerts already there at the first report are older than anything heard since.
                    at = now if self.frames > 0 else -math.inf
                    seen.supervisor_alert = alerts[-1]
                    if seen.alert is None or at >= seen.alert[0]:
                        seen.alert = (at, f"supervisor: {alerts[-1]}")
            ids = list(nodes) + sorted(x for x in self.seen if x not in nodes and self.seen[x].telemetry)
            craft = [self._contact_row(cid, now - heard, report)
                     for cid, (heard, report) in sorted(self.contacts.items())]
            return [self._row(x, nodes.get(x), self.seen.get(x, Seen())) for x in ids] + craft

    def _contact_row(self, cid: str, age_s: float, c: codec.ContactReport) -> list[str]:
        where = f"N {c.x:.0f} E {c.y:.0f} m, {math.degrees(c.course_rad) % 360:.0f} deg, {c.speed_mps:.1f} m/s"
        return [cid, f"contact ({c.source})", "-", self.fleet_role.get(cid, "-"), where, "-", f"{age_s:.1f}", "-",
                c.name or "-"]

    @staticmethod
    def _row(node_id: str, node: dict[str, Any] | None, seen: Seen) -> list[str]:
        tel = seen.telemetry
        mode = tel.mode if tel is not None else (node or {}).get("mode") or "-"
        why = tel.reason if tel is not None and tel.reason else "-"
        error = tel.error_m if tel is not None and math.isfinite(tel.error_m) else (node or {}).get("error_m")
        age = (node or {}).get("state_age_s")
        share = (sum(s for _, s in seen.saturated) / len(seen.saturated)) if seen.saturated else None
        alive = "-" if node is None else ("yes" if node.get("alive") else "no")
        return [node_id, (node or {}).get("kind", "vessel"), alive, mode, why,
                "-" if error is None else f"{error:.2f}", "-" if age is None else f"{age:.2f}",
                "-" if share is None else f"{100 * share:.0f} %", seen.alert[1] if seen.alert else "-"]

    def table(self, status: dict[str, Any] | None, note: str) -> Table:
        """One frame: the table of `rows(status)`, titled with the fleet and the time, `note` below."""
        version = (status or {}).get("version")
        title = f"fleet {self.fleet}{'' if version is None else f', formation version {version}'}  " \
                f"{time.strftime('%H:%M:%S')}"
        table = Table(title=title, caption=note, caption_justify="left")
        for name in COLUMNS:
            table.add_column(name, overflow="fold")
        for row in self.rows(status):
            style = MODE_STYLES.get(row[3], "")
            table.add_row(*row[:3], f"[{style}]{row[3]}[/]" if style else row[3], *row[4:])
        self.frames += 1
        return table


def run_watch(args: argparse.Namespace, fleet: str, console: Console | None = None) -> int:
    """The watch loop of `swarm status --watch` (bounded by Ctrl-C, `--count` or `--duration`)."""
    if getattr(args, "json", False):
        raise InputError("--watch draws a table; for JSON, use --json without --watch")
    if not args.interval > 0.0:
        raise InputError(f"--interval must be a positive number of seconds, not {args.interval:g}")
    if args.count is not None and args.count < 1:
        raise InputError(f"--count must be at least 1, not {args.count}")
    if args.duration is not None and not args.duration > 0.0:
        raise InputError(f"--duration must be a positive number of seconds, not {args.duration:g}")
    if console is None:
        console = Console()
        if not console.is_terminal:  # a file or a pipe: wide enough that rows are not folded
            console = Console(width=200)
    stop = threading.Event()  # set by Ctrl-C, SIGTERM or SIGHUP; between frames the loop waits on it
    previous = {}
    if threading.current_thread() is threading.main_thread():
        previous = {sig: signal.signal(sig, lambda signum, frame: stop.set()) for sig in STOP_SIGNALS}
    try:
        with options_from_args(args).open() as session:
            watch = FleetWatch(session, fleet)
            watch.start()
            started = time.monotonic()
            try:
                with Live(console=console, auto_refresh=False, transient=False) as live:
                    while True:  # at least one frame, so that even an early Ctrl-C leaves a table
                        status = watch.query_status(min(args.timeout, args.interval))
                        note = ("supervisor answering" if status is not None else
                                f"no answer from the supervisor of fleet '{fleet}' (tried {endpoints_tried(args)})")
                        live.update(watch.table(status, f"{note}; Ctrl-C ends the watch"), refresh=True)
                        if stop.is_set() or (args.count is not None and watch.frames >= args.count):
                            break
                        if args.duration is not None and time.monotonic() - started >= args.duration:
                            break
                        stop.wait(max(0.0, started + watch.frames * args.interval - time.monotonic()))
            finally:
                watch.close()
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
    return 0
