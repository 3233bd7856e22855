"""A node that cannot fly says what it waits for: once when it starts waiting, every few seconds
while it does, and once when it has it all (swarm.core.waiting); and a real node says so on stderr
within its first second of ticking, naming the router, its leaders and the operator's start."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading

from swarm.core.waiting import Waiting, missing
from tests.zenoh_helpers import ROOT


def test_what_is_missing_is_named_in_the_order_a_crew_fixes_it():
    assert missing(True, [("L1", True, False)], None, None, 2) == []
    assert missing(False, [("L1", False, True), ("L2", True, True)], "no fix yet", "not answering", 0) == [
        "a router or peer on the network (no link yet)", "the states of L1 (none yet)",
        "fresh states of L2 (stale)", "navigation (no fix yet)", "the servo card (not answering)",
        "the operator's start ('swarm cmd start')"]
    assert missing(True, [], None, None, None) == []  # a bus that cannot tell its links says nothing of them


def test_a_waiting_node_says_so_at_once_again_every_five_seconds_and_once_when_done():
    said: list[str] = []
    w = Waiting("F1", said.append)
    w.look(0.0, ["the states of L1 (none yet)"])
    w.look(1.0, ["the states of L1 (none yet)"])
    w.look(4.9, ["the states of L1 (none yet)"])
    assert said == ["F1: waiting for the states of L1 (none yet)"]
    w.look(5.0, ["the states of L1 (none yet)"])
    w.look(5.5, ["the operator's start ('swarm cmd start')"])  # something else: said at once
    w.look(6.0, [])
    w.look(7.0, [])
    assert said[1:] == ["F1: waiting for the states of L1 (none yet)",
                        "F1: waiting for the operator's start ('swarm cmd start')", "F1: has what it waited for"]


def test_a_vessel_node_alone_says_what_it_waits_for_on_stderr():
    argv = [sys.executable, "-m", "swarm", "vessel", "run", "--formation",
            str(ROOT / "formation_config" / "examples" / "paper-straight.toml"), "--id", "F1",
            "--connect", "tcp/127.0.0.1:1", "--listen", "tcp/127.0.0.1:0"]
    p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    lines: list[str] = []
    said = threading.Event()

    def read() -> None:
        for line in p.stderr or []:
            lines.append(line)
            if "waiting for" in line:
                said.set()

    threading.Thread(target=read, daemon=True).start()
    try:
        assert said.wait(60.0), lines
    finally:
        p.send_signal(signal.SIGINT)
        p.wait(timeout=30)
    line = next(x for x in lines if "waiting for" in x)
    assert line.startswith("F1: waiting for a router or peer on the network (no link yet); the states of L1, L2 "
                           "(none yet)"), line
    assert "the operator's start ('swarm cmd start')" in line
