"""The kit's parts: a Zenoh hub on loopback, a node core on the loopback bus, a fleet in lockstep."""

from __future__ import annotations

import contextlib
import json
import math
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from formation_config.fileformat import load_formation
from formation_config.instant import body_state
from formation_config.model import Formation
from formation_config.steady import steady_at
from swarm.core.boat import LocalHull
from swarm.core.bus import LoopbackBus
from swarm.core.node import NodeCore
from swarm.runtime.processes import free_port
from swarm.runtime.session import SessionOptions
from swarm.wire import codec
from vessel.errors import InputError
from vessel.model.dynamics import HullState


def wait_until(predicate: Callable[[], bool], timeout_s: float, step_s: float = 0.02) -> bool:
    """Poll `predicate` until it holds or `timeout_s` passes; whether it held (every wait bounded)."""
    deadline = time.monotonic() + timeout_s
    pause = threading.Event()
    while time.monotonic() < deadline:
        if predicate():
            return True
        pause.wait(step_s)
    return predicate()


class ZenohHub:
    """One session listening on a free loopback port, and sessions that connect to it (`open`);
    multicast scouting off, so nothing leaves the machine. `close` closes them all."""

    def __init__(self) -> None:
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.sessions: list[Any] = []
        self.hub = self.open(listen=(self.endpoint,), connect=())

    def open(self, listen: tuple[str, ...] = ("tcp/127.0.0.1:0",), connect: tuple[str, ...] | None = None) -> Any:
        """A new zenoh session, connected to the hub unless `connect` says otherwise."""
        session = SessionOptions(listen=listen, connect=(self.endpoint,) if connect is None else connect).open()
        self.sessions.append(session)
        return session

    def arguments(self) -> list[str]:
        """The command-line options that connect a `swarm` process to the hub."""
        return ["--connect", self.endpoint, "--listen", "tcp/127.0.0.1:0"]

    def close(self) -> None:
        for session in reversed(self.sessions):
            with contextlib.suppress(Exception):
                session.close()
        self.sessions.clear()


class CoreHarness:
    """Vessel `vessel_id` of `formation` as its node core on the loopback bus (no Zenoh), its hull
    integrated in the process from `start` (default: its slot at t = 0, 1 m behind, 0.3 m/s). The
    clock is the harness's: each `tick` moves it one control period, delivers the virtual leaders'
    states from their plan (those in `silent` say nothing) and runs the node once."""

    def __init__(self, formation: Formation, vessel_id: str, start: HullState | None = None) -> None:
        if vessel_id not in {v.id for v in formation.vessels}:
            raise InputError(f"'{vessel_id}' is not a vessel of fleet '{formation.fleet}'")
        self.formation, self.vessel_id = formation, vessel_id
        if start is None:
            slot = steady_at(formation, 0.0)[vessel_id]
            c, s = math.cos(slot.heading), math.sin(slot.heading)
            start = HullState(slot.cg[0] - c, slot.cg[1] - s, slot.heading, 0.3, 0.0, 0.0)
        self.hull = LocalHull(formation.vessel(vessel_id).settings.params, start)
        self.bus = LoopbackBus()
        self.t = 0.0
        self.core = NodeCore(formation, vessel_id, self.hull, self.bus, clock=lambda: self.t,
                             wall_clock=lambda: self.t)
        self.period = self.core.period
        self.silent: set[str] = set()
        self._seq = 0
        self.core.start()

    def command(self, name: str) -> codec.Ack:
        """Send the operator's command (start, hold, stop, abort) to the node; its acknowledgement."""
        ack = codec.decode(self.bus.command(codec.encode(codec.CommandMessage(name, self.vessel_id, self.t))), "K")
        assert isinstance(ack, codec.Ack)
        return ack

    def tick(self, count: int = 1) -> str:
        """Run `count` control periods; the mode after the last."""
        mode = ""
        for _ in range(count):
            self._seq += 1
            for leader in self.formation.leaders:
                if leader.id not in self.silent:
                    state = codec.VesselState(leader.id, self._seq, self.t, *body_state(leader.trajectory, self.t))
                    self.bus.deliver_state(leader.id, codec.encode(state))
            mode = self.core.tick().mode.value
            self.hull.advance(self.period)
            self.t += self.period
        return mode

    def run_until(self, mode: str, limit_s: float) -> bool:
        """Tick until the node is in `mode`, for at most `limit_s` of the harness's time."""
        return any(self.tick() == mode for _ in range(max(1, round(limit_s / self.period))))

    def telemetry(self) -> list[codec.Telemetry]:
        return [x for x in (codec.decode(p, "T") for p in self.bus.telemetry) if isinstance(x, codec.Telemetry)]

    def alerts(self) -> list[codec.Alert]:
        return [x for x in (codec.decode(p, "A") for p in self.bus.alerts) if isinstance(x, codec.Alert)]

    def close(self) -> None:
        self.core.shutdown()


@dataclass
class FleetRun:
    """A fleet flown in lockstep: its folder, the metrics (`metrics.json`) and the true states of
    every vessel (`series[id][channel]`, numpy arrays, from `series.npz`)."""

    folder: Path
    metrics: dict[str, Any]
    series: dict[str, dict[str, Any]] = field(default_factory=dict)


def lockstep_fleet(path: str | Path, out: str | Path, duration_s: float | None = None,
                   extra: tuple[str, ...] = (), timeout_s: float = 600.0) -> FleetRun:
    """Fly the formation or scenario file `path` as the fleet's processes in lockstep (on loopback,
    each process on a free port) into the folder `out`; raise AssertionError, with the run's last
    output, if it fails. The run equals the in-process engine's bit for bit."""
    import numpy as np

    if Path(path).suffix == ".toml" and "leaders" in Path(path).read_text("utf-8"):
        load_formation(path)  # a formation file: a bad one is named here in one sentence
    argv = [sys.executable, "-m", "swarm", "sim", "run", str(path), "--engine", "processes", "--clock",
            "lockstep", "--out", str(out), "--json", *(["--duration", f"{duration_s:g}"] if duration_s else []), *extra]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s, check=False,
                          env=dict(os.environ, PYTHONUNBUFFERED="1"))
    if done.returncode != 0:
        tail = "\n".join((done.stderr or done.stdout).strip().splitlines()[-15:])
        raise AssertionError(f"the lockstep fleet of '{path}' failed (exit {done.returncode}):\n{tail}")
    folder = Path(out)
    metrics = json.loads((folder / "metrics.json").read_text("utf-8"))
    series: dict[str, dict[str, Any]] = {}
    with np.load(folder / "series.npz") as data:
        for name in data.files:
            vessel, channel = name.split("/", 1)
            series.setdefault(vessel, {})[channel] = data[name]
    return FleetRun(folder, metrics, series)
