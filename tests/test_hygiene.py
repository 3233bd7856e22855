"""Process hygiene of the launchers (`swarm sim run --engine processes`, `swarm fleet up`, the HIL
bridge among the children of a run): SIGTERM and SIGHUP stop every child (SIGINT:
tests/test_processes.py and tests/test_fleet_up.py); SIGKILL of the launcher alone (not of its
process group) leaves no process of its run 5 s later, the recorder's MCAP finished. Children are
found by pid before the signal, from /proc; nothing is killed by name. Also: how `status` and `cmd`
find a fleet, and what `status` says when they do not.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from swarm.cli import main
from swarm.runtime.processes import children_of, free_port, running
from swarm.runtime.reach import DEFAULT_PORT, choose_port, endpoints_tried
from swarm.runtime.session import SessionOptions
from swarm.wire import codec, keys
from tests.zenoh_helpers import ROOT, hub, wait_until

EXAMPLE = ROOT / "formation_config" / "examples" / "paper-straight.toml"
GONE_WITHIN_S = 5.0  # issue 13: children of a launcher killed outright exit within 5 s


def table_rows(frame: str) -> dict[str, list[str]]:
    """The rows of a table `swarm status --watch` drew, by id: the cells of each row's first line."""
    rows = {}
    for line in frame.splitlines():
        cells = [c.strip() for c in re.split(r"[│┃|]", line)]
        if len(cells) > 9 and cells[1]:
            rows.setdefault(cells[1], cells[1:-1])
    return rows


def launch(*args: str) -> subprocess.Popen[bytes]:
    """`python -m swarm ARGS`; its stdout a pipe, its stderr a file (children started without a log
    share it, and a pipe nobody reads while they run could fill and block them): `err_text`."""
    err = tempfile.TemporaryFile()  # noqa: SIM115 - closed with the test process; read by err_text
    p = subprocess.Popen([sys.executable, "-m", "swarm", *args], cwd=ROOT, stdin=subprocess.DEVNULL,
                         stdout=subprocess.PIPE, stderr=err, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    _ERR[p.pid] = err
    return p


_ERR: dict[int, Any] = {}  # each launched process's stderr file, by pid


def err_text(p: subprocess.Popen[bytes]) -> str:
    """What the launched process `p` (and its children without a log) wrote on stderr so far."""
    err = _ERR[p.pid]
    err.seek(0)
    return err.read().decode(errors="replace")


def end(p: subprocess.Popen[bytes], kids: set[int]) -> None:
    """Clean-up for a failed test: the launcher and the children it started, by pid."""
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
    for pid in kids:
        if running(pid):
            os.kill(pid, signal.SIGKILL)


def _recording_grows(path: Path, p: subprocess.Popen[bytes]) -> bool:
    """The run is under way: its recording holds a few chunks (lockstep: the world is ticking)."""
    return wait_until(lambda: p.poll() is not None or (path.is_file() and path.stat().st_size > 150_000), 90.0, 0.1) \
        and p.poll() is None


def _sigkill_launcher_and_see_children_go(p, kids) -> None:
    """SIGKILL the launcher only (its children are in sessions of their own) and see every child
    it had gone within GONE_WITHIN_S."""
    os.kill(p.pid, signal.SIGKILL)
    killed = time.monotonic()
    p.wait(timeout=5)
    assert wait_until(lambda: not any(running(k) for k in kids), GONE_WITHIN_S + 1.0, 0.05)
    assert time.monotonic() - killed <= GONE_WITHIN_S


@pytest.mark.slow
def test_sigkill_of_sim_run_leaves_no_process_of_its_run(tmp_path):
    out = tmp_path / "run"
    p = launch("sim", "run", "paper-straight", "--engine", "processes", "--out", str(out))
    kids: set[int] = set()
    try:
        assert wait_until(lambda: len(children_of(p.pid)) == 7, 60.0, 0.1)  # router, rec, sup, L1, L2, F1, world
        kids = children_of(p.pid)
        assert _recording_grows(out / "run.mcap", p), err_text(p) if p.poll() is not None else ""
        _sigkill_launcher_and_see_children_go(p, kids)
    finally:
        end(p, kids)
    # They stopped cleanly: the recorder finished its file (summary and index written), and each
    # child said why it stopped.
    with (out / "run.mcap").open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics is not None and summary.statistics.message_count > 0
    for name in ("recorder", "F1", "world", "router"):
        assert "launcher of process" in (out / "logs" / f"{name}.log").read_text(), name


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "hil"), [(signal.SIGTERM, False), (signal.SIGHUP, True)],
                         ids=["SIGTERM-lockstep", "SIGHUP-hil"])
def test_sim_run_stops_every_child_on_sigterm_and_sighup(tmp_path, sig, hil):
    """A lockstep run on SIGTERM; a real-time run with F1's card bridge (the HIL bridge) on SIGHUP
    (SIGINT: tests/test_processes.py). The launcher exits 2 saying why, every child gone."""
    out = tmp_path / "run"
    more = ["--clock", "realtime", "--hil", "F1"] if hil else []
    p = launch("sim", "run", "paper-straight", "--engine", "processes", *more, "--out", str(out))
    kids: set[int] = set()
    try:
        assert wait_until(lambda: len(children_of(p.pid)) == 7 + hil, 60.0, 0.1)  # the bridge: F1-card
        kids = children_of(p.pid)
        if hil:  # the bridge has opened the card emulator's pty, and F1 flies through it
            assert wait_until(lambda: p.poll() is not None or (out / "hil" / "F1.tty").exists(), 60.0, 0.1)
        assert _recording_grows(out / "run.mcap", p)
        p.send_signal(sig)
        p.wait(timeout=20)
        err = err_text(p)
        assert p.returncode == 2 and f"interrupted ({sig.name})" in err and "Traceback" not in err, err
        assert not any(running(k) for k in kids)  # the launcher waited for every one
    finally:
        end(p, kids)
    with (out / "run.mcap").open("rb") as fh:
        assert make_reader(fh).get_summary() is not None
    assert not (out / "hil" / "F1.tty").exists()  # the bridge closed its card


@pytest.mark.slow
def test_sigkill_of_a_run_with_a_boat_in_the_loop_stops_its_bridge(tmp_path):
    out = tmp_path / "hil"
    p = launch("sim", "run", "paper-straight", "--engine", "processes", "--clock", "realtime", "--hil", "F1",
               "--out", str(out))
    kids: set[int] = set()
    try:
        # router, recorder, supervisor, L1, L2, the bridge (F1-card), F1 on the field adapters, world
        assert wait_until(lambda: len(children_of(p.pid)) == 8, 60.0, 0.1)
        kids = children_of(p.pid)
        bridge = out / "hil" / "F1.tty"  # the card emulator's pty, made by the bridge once it runs
        assert wait_until(lambda: bridge.exists() or p.poll() is not None, 60.0, 0.1) and p.poll() is None
        _sigkill_launcher_and_see_children_go(p, kids)
    finally:
        end(p, kids)
    assert "launcher of process" in (out / "logs" / "F1-card.log").read_text()
    assert not bridge.exists()  # the bridge closed its card (the link to the pty is gone)


def _telemetry_seen(port: int, stop: threading.Event, seen: list[codec.Telemetry],
                    states: list[codec.VesselState] | None = None) -> threading.Thread:
    """F1's telemetry (and states) into the lists, on a thread, until `stop`."""
    def body() -> None:
        with SessionOptions(connect=(f"tcp/127.0.0.1:{port}",)).open() as session:
            subs = [session.declare_subscriber(keys.telemetry("paper-straight", "F1"), lambda s: seen.append(
                codec.decode(s.payload.to_bytes(), "T", "F1")))]
            if states is not None:
                subs.append(session.declare_subscriber(keys.state("paper-straight", "F1"), lambda s: states.append(
                    codec.decode(s.payload.to_bytes(), "S", "F1"))))
            stop.wait(180.0)
            for sub in subs:
                sub.undeclare()

    thread = threading.Thread(target=body, daemon=True)
    thread.start()
    return thread


@pytest.mark.slow
def test_sigkill_of_fleet_up_leaves_no_process():
    port = free_port()
    p = launch("fleet", "up", str(EXAMPLE), "--port", str(port))
    kids: set[int] = set()
    seen: list[codec.Telemetry] = []
    done = threading.Event()
    watcher = _telemetry_seen(port, done, seen)
    try:
        assert wait_until(lambda: len(children_of(p.pid)) == 5, 60.0, 0.1)  # router, supervisor, L1, L2, F1
        kids = children_of(p.pid)
        assert wait_until(lambda: len(seen) > 20, 60.0, 0.1)  # F1 is flying
        _sigkill_launcher_and_see_children_go(p, kids)
        assert wait_until(lambda: seen[-1].reason == "shut down", 2.0)  # F1 stopped cleanly: thrust zero
        assert seen[-1].n_rps == 0.0
    finally:
        done.set()
        watcher.join(timeout=10)
        end(p, kids)


def test_fleet_up_takes_the_default_port_only_when_it_is_free(capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        other = choose_port(port)
        assert other != port and other > 0
        assert main(["fleet", "up", str(EXAMPLE), "--port", str(port)]) == 2
        err = capsys.readouterr().err
        assert f"--port {port}: something already listens on 127.0.0.1:{port}" in err and "Traceback" not in err
    assert choose_port(port) == port  # free again


@pytest.mark.slow
def test_fleet_up_elsewhere_when_the_default_port_is_taken_and_sighup_stops_it(capsys, monkeypatch):
    """Port 7447 taken (held here, or by someone else: either way): `fleet up` without --port
    listens on another, says so, prints the SWARM_CONNECT line, and `status` finds the fleet
    through it. SIGHUP (the terminal or ssh session gone) stops every child."""
    holder = socket.socket()
    try:
        holder.bind(("127.0.0.1", DEFAULT_PORT))
        holder.listen()
    except OSError:
        pass  # taken already
    p = launch("fleet", "up", str(EXAMPLE))
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(x.decode() for x in p.stdout), daemon=True)  # type: ignore[union-attr]
    reader.start()
    kids: set[int] = set()
    try:
        assert wait_until(lambda: any(x.startswith("SWARM_CONNECT=") for x in lines), 30.0, 0.1), lines
        endpoint = next(x for x in lines if x.startswith("SWARM_CONNECT=")).strip().split("=", 1)[1]
        assert endpoint.startswith("tcp/127.0.0.1:") and endpoint != f"tcp/127.0.0.1:{DEFAULT_PORT}"
        assert wait_until(lambda: len(children_of(p.pid)) == 5, 60.0, 0.1)
        kids = children_of(p.pid)
        monkeypatch.setenv("SWARM_CONNECT", endpoint)
        assert main(["status", "--fleet", "paper-straight", "--timeout", "20", "--json"]) == 0
        assert {n["id"] for n in json.loads(capsys.readouterr().out)["nodes"]} == {"L1", "L2", "F1"}
        p.send_signal(signal.SIGHUP)
        p.wait(timeout=20)
        err = err_text(p)
        assert p.returncode == 0, err
        assert f"port {DEFAULT_PORT} is taken, so this fleet listens on {endpoint.rsplit(':', 1)[1]}: " \
               f"in the shell of 'swarm status' and 'swarm cmd', run 'export SWARM_CONNECT={endpoint}' first" in err
        assert not any(running(k) for k in kids)
        reader.join(timeout=5)
        assert "fleet down" in "".join(lines)
    finally:
        holder.close()
        end(p, kids)


def test_status_says_what_it_tried(capsys, monkeypatch):
    nobody = f"tcp/127.0.0.1:{free_port()}"
    monkeypatch.delenv("SWARM_CONNECT", raising=False)
    assert endpoints_tried(argparse.Namespace(connect=None, zenoh_config=None)) == (
        f"tcp/127.0.0.1:{DEFAULT_PORT} (the default: no --connect and no $SWARM_CONNECT; 'swarm fleet up' "
        "prints the line to set)")  # where a fleet up on this machine listens, when the port was free
    assert main(["status", "--fleet", "paper-straight", "--timeout", "0.5", "--connect", nobody]) == 1
    err = capsys.readouterr().err
    assert f"tried {nobody} (--connect) and reached no zenoh node there" in err, err
    assert "supervisor running" not in err
    monkeypatch.setenv("SWARM_CONNECT", nobody)
    assert main(["cmd", "stop", "--all", "--fleet", "paper-straight", "--timeout", "0.5"]) == 1
    assert f"tried {nobody} ($SWARM_CONNECT)" in capsys.readouterr().err
    with hub() as h:  # a zenoh node there, but no supervisor of this fleet
        monkeypatch.setenv("SWARM_CONNECT", h.endpoint)
        assert main(["status", "--fleet", "paper-straight", "--timeout", "0.5"]) == 1
        err = capsys.readouterr().err
        assert f"tried {h.endpoint} ($SWARM_CONNECT) and reached 1 zenoh node there, but no supervisor " \
               "of fleet 'paper-straight' answered" in err, err


@pytest.mark.slow
def test_fleet_up_watch_stop_start_and_sigterm(capsys, monkeypatch):
    """A real-time fleet: `status --watch` and `cmd` find it through the SWARM_CONNECT line it
    prints; after `cmd stop --all` and `cmd start --all` F1 re-enters formation from init, as at its
    first start; SIGTERM brings the fleet down with every child gone."""
    port = free_port()
    p = launch("fleet", "up", str(EXAMPLE), "--port", str(port))
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(x.decode() for x in p.stdout), daemon=True)  # type: ignore[union-attr]
    reader.start()
    kids: set[int] = set()
    seen: list[codec.Telemetry] = []
    states: list[codec.VesselState] = []
    done = threading.Event()
    watcher = _telemetry_seen(port, done, seen, states)
    try:
        assert wait_until(lambda: any(x.startswith("SWARM_CONNECT=") for x in lines), 30.0, 0.1), lines
        line = next(x for x in lines if x.startswith("SWARM_CONNECT="))
        assert line.strip() == f"SWARM_CONNECT=tcp/127.0.0.1:{port}"
        monkeypatch.setenv("SWARM_CONNECT", line.strip().split("=", 1)[1])
        assert wait_until(lambda: len(children_of(p.pid)) == 5, 60.0, 0.1)
        kids = children_of(p.pid)
        assert wait_until(lambda: any(m.mode == "formation" for m in seen), 60.0, 0.1)

        assert main(["status", "--watch", "--count", "3", "--fleet", "paper-straight"]) == 0
        frame = capsys.readouterr().out
        rows = table_rows(frame)
        assert {"L1", "L2", "F1"} <= set(rows), frame
        assert rows["F1"][3] == "formation" and rows["F1"][4].startswith("speed and"), frame
        assert all(rows[x][2] == "yes" for x in ("L1", "L2", "F1")), frame  # alive, by the supervisor

        assert main(["cmd", "stop", "--all", "--fleet", "paper-straight"]) == 0
        assert capsys.readouterr().out.count("accepted stop") == 3
        assert wait_until(lambda: seen[-1].mode == "idle" and seen[-1].reason == "stop commanded", 10.0, 0.1)
        assert wait_until(lambda: states[-1].state.u < 0.02, 30.0, 0.1)  # the boat has come to rest
        stopped = len(seen)
        assert main(["cmd", "start", "--all", "--fleet", "paper-straight"]) == 0
        started = capsys.readouterr().out
        assert started.count("accepted start") == 3, started
        assert wait_until(lambda: any(m.mode == "formation" for m in seen[stopped:]), 30.0, 0.1), \
            sorted({(m.mode, m.reason) for m in seen[stopped:]})
        after = seen[stopped:]
        entry = next(i for i, m in enumerate(after) if m.mode == "formation")
        assert {m.mode for m in after[:entry]} <= {"idle", "init"}, [m.mode for m in after[:entry]]
        assert after[entry].reason == "speed and heading in tune"
        # How well it settles after the start is control quality on a real-time clock, which a busy
        # machine decides: tests/test_reentry.py checks it on the node's own clock (through course
        # keeping, never a rejoin, under 0.05 m 15 s after the entry); bench/bench_realtime_quality.py
        # measures real-time quality.
        p.send_signal(signal.SIGTERM)
        p.wait(timeout=20)
        assert p.returncode == 0
        assert not any(running(k) for k in kids)
        reader.join(timeout=5)
        assert "fleet down" in "".join(lines)
        # Where each process wrote its output, said at the start.
        logs = Path(next(x for x in lines if x.startswith("logs: ")).split()[1])
        assert sorted(p.name for p in logs.iterdir()) == ["F1.log", "L1.log", "L2.log", "router.log", "supervisor.log"]
        assert "supervising fleet 'paper-straight'" in (logs / "supervisor.log").read_text()
    finally:
        done.set()
        watcher.join(timeout=10)
        end(p, kids)
