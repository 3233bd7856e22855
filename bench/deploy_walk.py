"""docs/deploy.md walked on this machine, network namespaces standing in for four boats; prints JSON.

As root: a bridge in the root namespace is the mesh, the laptop at 10.0.0.10 on it; four namespaces
usv-F1..usv-F4 are the boats, each with a veth on the bridge at 10.0.0.11-14. Then the commands of
docs/deploy.md, as the page gives them: `swarm formation new`, `check`, `swarm site init` with the
four endpoints, `swarm site bundle` for each boat (no `--hw`: a dry run, each node flying a hull of
its own, as no boat has a servo card here); on each boat the node its unit would start, run in the
boat's namespace from its bundle folder; on the laptop the router, the supervisor, the two virtual
leaders, the recorder and the operator's `swarm cmd start --all`; then `swarm status --watch` from
the laptop, and the recording's size once every process has ended.
Every process is ended by its pid, the namespaces and the bridge deleted.
With `--router-per-boat` the site gives each boat a router of its own, started in its namespace
before its node from the bundle's second unit.
Run: sudo python bench/deploy_walk.py [--fly-s 40] [--keep DIR] [--router-per-boat]
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

BIN = Path(sys.executable).parent
SWARM = str(BIN / "swarm")
BOATS = ("F1", "F2", "F3", "F4")
BRIDGE = "usvwalk0"


def sh(*argv: str, cwd: Path | None = None, check: bool = True) -> subprocess.CompletedProcess[str]:
    done = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, check=False, timeout=120)
    if check and done.returncode != 0:
        raise SystemExit(f"deploy_walk: {shlex.join(argv)} failed: {(done.stderr or done.stdout).strip()[-400:]}")
    return done


def mesh_up() -> None:
    sh("ip", "link", "add", BRIDGE, "type", "bridge")
    sh("ip", "addr", "add", "10.0.0.10/24", "dev", BRIDGE)
    sh("ip", "link", "set", BRIDGE, "up")
    for k, boat in enumerate(BOATS, start=1):
        ns, host = f"usv-{boat}", f"vw{boat}"
        sh("ip", "netns", "add", ns)
        sh("ip", "link", "add", host, "type", "veth", "peer", "name", "eth0", "netns", ns)
        sh("ip", "link", "set", host, "master", BRIDGE, "up")
        sh("ip", "netns", "exec", ns, "ip", "addr", "add", f"10.0.0.1{k}/24", "dev", "eth0")
        sh("ip", "netns", "exec", ns, "ip", "link", "set", "eth0", "up")
        sh("ip", "netns", "exec", ns, "ip", "link", "set", "lo", "up")


def mesh_down() -> None:
    for boat in BOATS:
        sh("ip", "netns", "del", f"usv-{boat}", check=False)
        sh("ip", "link", "del", f"vw{boat}", check=False)
    sh("ip", "link", "del", BRIDGE, check=False)


class Processes:
    """The walk's processes, each with its output kept; ended by pid, SIGINT first."""

    def __init__(self) -> None:
        self.started: list[tuple[str, subprocess.Popen[str], list[str]]] = []
        self.argv: dict[str, tuple[list[str], Path, str]] = {}  # the boats' processes, restarted as units are
        self.ended: dict[str, float] = {}

    def start(self, name: str, argv: list[str], cwd: Path, netns: str | None = None) -> None:
        if netns is not None:
            self.argv[name] = (argv, cwd, netns)
        self.started.append(self._spawn(name, argv, cwd, netns))

    @staticmethod
    def _spawn(name: str, argv: list[str], cwd: Path, netns: str | None
               ) -> tuple[str, subprocess.Popen[str], list[str]]:
        full = ["ip", "netns", "exec", netns, *argv] if netns else argv
        p = subprocess.Popen(full, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             env=dict(os.environ, PYTHONUNBUFFERED="1"), start_new_session=True)
        lines: list[str] = []
        threading.Thread(target=lambda: lines.extend(p.stdout or []), daemon=True).start()
        return name, p, lines

    def restart_ended(self) -> list[str]:
        """Start again, in place, each boat process that ended on its own 2 s ago or more (its
        unit's Restart=always, RestartSec=2: a node up before its boat's router has no link yet)."""
        again = []
        now = time.monotonic()
        for k, (name, p, _) in enumerate(self.started):
            if p.poll() is None or name not in self.argv:
                continue
            if now - self.ended.setdefault(name, now) >= 2.0:
                argv, cwd, netns = self.argv[name]
                self.started[k] = self._spawn(name, argv, cwd, netns)
                self.ended.pop(name)
                again.append(name)
        return again

    def alive(self) -> dict[str, bool]:
        return {name: p.poll() is None for name, p, _ in self.started}

    def stop(self) -> dict[str, int | None]:
        for _, p, _ in self.started:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        codes: dict[str, int | None] = {}
        for name, p, _ in self.started:
            try:
                codes[name] = p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                codes[name] = p.wait(timeout=5)
        return codes


def walk(work: Path, fly_s: float, router_per_boat: bool = False) -> dict[str, Any]:
    report: dict[str, Any] = {"steps": []}

    def step(argv: list[str], cwd: Path = work) -> str:
        done = sh(*argv, cwd=cwd)
        report["steps"].append(shlex.join(["swarm", *argv[1:]]))
        return done.stdout

    step([SWARM, "formation", "new", "fleet.toml", "--fleet", "lake", "--shape", "wedge", "--count", "4",
          "--spacing", "3"])
    step([SWARM, "formation", "check", "fleet.toml"])
    step([SWARM, "site", "init", "fleet.toml", "--out", "site/", "--host", "10.0.0.10",
          *[x for k, b in enumerate(BOATS, start=1) for x in ("--endpoint", f"{b}=tls/10.0.0.1{k}:7447")],
          *(["--router-per-boat"] if router_per_boat else [])])
    for boat in BOATS:
        step([SWARM, "site", "bundle", boat, "--site", "site/", "--formation", "fleet.toml",
              "--out", f"bundles/{boat}"])
    procs = Processes()
    try:
        laptop = [("router", ["router", "--zenoh-config", "site/nodes/router/zenoh.json5"]),
                  ("supervisor", ["supervisor", "--formation", "fleet.toml", "--zenoh-config",
                                  "site/nodes/supervisor/zenoh.json5"]),
                  ("L1", ["leader", "run", "--formation", "fleet.toml", "--id", "L1", "--zenoh-config",
                          "site/nodes/L1/zenoh.json5"]),
                  ("L2", ["leader", "run", "--formation", "fleet.toml", "--id", "L2", "--zenoh-config",
                          "site/nodes/L2/zenoh.json5"]),
                  ("recorder", ["record", "-o", "run.mcap", "--formation", "fleet.toml", "--zenoh-config",
                                "site/nodes/recorder/zenoh.json5"])]
        for name, argv in laptop:
            procs.start(name, [SWARM, *argv], work)
            report["steps"].append(shlex.join(["swarm", *argv]))
        for boat in BOATS:  # the commands the boat's units start, in the boat's namespace, from its folder
            folder = work / "bundles" / boat
            for name, unit_file in ((f"{boat}-router", f"usv-swarm-{boat}-router.service"),
                                    (boat, f"usv-swarm-{boat}.service")):
                if not (folder / unit_file).is_file():
                    continue  # no router of its own
                unit = (folder / unit_file).read_text()
                command = shlex.split(re.search(r"^ExecStart=(.*)$", unit, re.M).group(1))  # type: ignore[union-attr]
                command[0] = SWARM  # the unit's /opt/usv-swarm/venv/bin/swarm is this environment's here
                procs.start(name, command, folder, netns=f"usv-{boat}")
                report["steps"].append(f"[{boat}] " + shlex.join(["swarm", *command[1:]]))
        operator = ["--formation", "fleet.toml", "--zenoh-config", "site/nodes/operator/zenoh.json5"]
        started = time.monotonic()
        accepted = ""
        restarted: list[str] = []
        while time.monotonic() - started < 60.0 and accepted.count("accepted start") < 6:
            restarted += procs.restart_ended()
            accepted = sh(SWARM, "cmd", "start", "--all", *operator, cwd=work, check=False).stdout
        report["restarted_as_units_do"] = restarted
        report["steps"].append(shlex.join(["swarm", "cmd", "start", "--all", *operator]))
        report["start_accepted_by"] = accepted.count("accepted start")
        threading.Event().wait(fly_s)  # the fleet flies for a while before the laptop looks
        watch = sh(SWARM, "status", "--watch", "--count", "3", *operator, cwd=work, check=False)
        report["steps"].append(shlex.join(["swarm", "status", "--watch", "--count", "3", *operator]))
        frame = watch.stdout.splitlines()[-16:]  # the last refresh: a table of cells between bars
        cells = [[c.strip() for c in line.strip().strip("│").split("│")] for line in frame if line.count("│") > 2]
        rows = {c[0]: c for c in cells if c and c[0] in ("L1", "L2", *BOATS)}
        report["status_rows"] = {k: " ".join(v) for k, v in rows.items()}
        report["status_output_tail"] = (watch.stdout + watch.stderr).splitlines()[-14:]
        report["boats_seen"] = sorted(k for k in rows if k in BOATS)
        report["boats_in_formation"] = sorted(k for k, v in rows.items() if k in BOATS and "formation" in v)
        report["alive_before_stop"] = procs.alive()
    finally:
        report["exit_codes"] = procs.stop()
        recording = work / "run.mcap"
        report["recording_bytes"] = recording.stat().st_size if recording.exists() else 0
        report["outputs_tail"] = {name: lines[-3:] for name, _, lines in procs.started}
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fly-s", type=float, default=40.0, help="how long the fleet flies before the laptop looks")
    parser.add_argument("--keep", metavar="DIR", help="walk in DIR (new) and keep it")
    parser.add_argument("--router-per-boat", action="store_true", help="each boat runs a router of its own")
    args = parser.parse_args()
    if os.geteuid() != 0:
        print("deploy_walk: run as root (network namespaces and a bridge)", file=sys.stderr)
        raise SystemExit(2)
    started = time.monotonic()
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="deploy-walk-"))
    work.mkdir(parents=True, exist_ok=True)
    mesh_down()  # what a walk killed mid-way may have left
    try:
        mesh_up()
        report = walk(work, args.fly_s, args.router_per_boat)
    finally:
        mesh_down()
        if not args.keep:
            with contextlib.suppress(OSError):
                subprocess.run(["rm", "-rf", str(work)], check=False)
    report = {"benchmark": "deploy-walk", "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
              "load_average_1_5_15_min": [round(x, 2) for x in os.getloadavg()],
              "elapsed_s": round(time.monotonic() - started, 1), **report}
    report["pass"] = report["boats_in_formation"] == list(BOATS) and report["recording_bytes"] > 0
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
