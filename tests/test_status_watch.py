"""`swarm status --watch` against a small real fleet (a supervisor, a virtual leader and two
vessels over zenoh on loopback): the rendered rows name every node with its mode, the refresh runs
at the interval asked for, and the table draws what only telemetry carries (why, saturation)."""

from __future__ import annotations

import io
import signal
import threading
import time

import pytest
from rich.console import Console

from formation_config.fileformat import formation_from_mapping
from swarm.cli import build_parser, main
from swarm.observe.watch import run_watch
from swarm.roles.leader import LeaderNode
from swarm.roles.supervisor import Supervisor
from swarm.wire import codec, keys
from tests.test_hygiene import table_rows
from tests.test_swarm_nodes import CHAIN, Running, node
from tests.zenoh_helpers import hub, spawn_swarm, stop_process, wait_until
from vessel.control.modes import Mode

TEXT = ""  # the supervisor publishes this text; the watch does not read it
FORMATION = formation_from_mapping({**CHAIN, "vessels": CHAIN["vessels"][:2]}, "two.toml")  # L1 <- F1 <- F2


@pytest.mark.slow
def test_watch_draws_every_node_and_its_mode(capsys):
    with hub() as h:
        run = Running()
        try:
            run.add(Supervisor(h.open(), FORMATION, TEXT))
            run.add(LeaderNode(h.open(), FORMATION, "L1"))
            vessels = [node(h.open(), FORMATION, vid) for vid in ("F1", "F2")]
            for v in vessels:
                run.add(v)
            assert wait_until(lambda: all(v.last is not None and v.last.mode is not Mode.IDLE for v in vessels), 20.0)
            link = ["--fleet", "chain", "--connect", h.endpoint]

            # Through the command line: written to a pipe, the last frame is printed. F2 raises an
            # alert (again every 0.1 s, so that the watch has subscribed to one of them).
            alerting = threading.Event()
            publisher = h.hub.declare_publisher(keys.alert("chain", "F2"))
            alert = codec.encode(codec.Alert("F2", 0.0, "warning", "test.alert", "a test alert"))
            craft = h.hub.declare_publisher(keys.contact("chain", "kayak"))  # and a craft about
            kayak = codec.encode(codec.ContactReport("kayak", time.time(), 40.0, -5.0, 0.0, 1.0, name="red kayak"))

            def raise_alerts() -> None:
                while not alerting.wait(0.1):
                    publisher.put(alert)
                    craft.put(kayak)

            raiser = threading.Thread(target=raise_alerts, daemon=True)
            raiser.start()
            try:
                assert main(["status", "--watch", "--count", "3", "--interval", "0.5", *link]) == 0
            finally:
                alerting.set()
                raiser.join(timeout=5)
                publisher.undeclare()
                craft.undeclare()
            frame = capsys.readouterr().out
            rows = table_rows(frame)
            assert {"L1", "F1", "F2"} <= set(rows), frame
            modes = {v.vessel_id: v.last.mode.value for v in vessels if v.last is not None}
            for vid in ("F1", "F2"):
                assert rows[vid][3] in (modes[vid], "init", "formation"), frame  # the mode it is in (it may move on)
                assert rows[vid][4] != "-", frame  # and why
                assert rows[vid][7].endswith("%"), frame  # saturation share of its telemetry
                assert float(rows[vid][5]) >= 0.0 and 0.0 <= float(rows[vid][6]) < 5.0, frame  # error, state age
                assert rows[vid][2] == "yes", frame
            assert rows["L1"][1] == "leader" and rows["L1"][3] == "formation", frame
            assert rows["F2"][8] == "warning: test.alert: a test alert", frame  # its last alert
            assert rows["kayak"][1] == "contact (operator)" and rows["kayak"][4].startswith("N 40 E -5 m"), frame
            assert "supervisor answering" in frame

            # On a terminal the table is redrawn in place, once per interval.
            out = io.StringIO()
            console = Console(file=out, force_terminal=True, width=200)
            args = build_parser().parse_args(["status", "--watch", "--count", "4", "--interval", "0.5", *link])
            started = time.monotonic()
            assert run_watch(args, "chain", console) == 0
            elapsed = time.monotonic() - started
            assert 1.5 <= elapsed < 6.0, elapsed  # frames at 0, 0.5, 1.0 and 1.5 s: 2 Hz
            assert out.getvalue().count("fleet chain") >= 4  # each frame has the title
            assert not run.errors
        finally:
            run.close()


def test_watch_without_a_supervisor_says_what_it_tried(capsys):
    with hub() as h:
        assert main(["status", "--watch", "--count", "1", "--fleet", "nobody", "--connect", h.endpoint]) == 0
        frame = capsys.readouterr().out
        assert f"no answer from the supervisor of fleet 'nobody' (tried {h.endpoint} (--connect))" in \
            " ".join(frame.split()), frame
        assert main(["status", "--watch", "--count", "0", "--fleet", "nobody", "--connect", h.endpoint]) == 2
        assert "--count must be at least 1" in capsys.readouterr().err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_ctrl_c_or_sigterm_end_the_watch_cleanly(sig):
    with hub() as h:
        p = spawn_swarm("status", "--watch", "--fleet", "chain", "--connect", h.endpoint)
        try:
            probe = h.hub.declare_publisher(keys.telemetry("chain", "F1"))
            assert wait_until(lambda: probe.matching_status.matching or p.poll() is not None, 30.0)  # it watches
            assert p.poll() is None, p.stderr.read()
            p.send_signal(sig)
            out, err = p.communicate(timeout=10)
            assert p.returncode == 0 and b"Traceback" not in err, err
            assert b"fleet chain" in out  # the last table is printed on the way out
            probe.undeclare()
        finally:
            stop_process(p)
