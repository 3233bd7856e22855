"""`swarm.runtime.processes.serve`: a session that zenoh cannot close does not turn a finished process into a
failure."""

from __future__ import annotations

import socket
import subprocess
import sys
import textwrap

from tests.zenoh_helpers import ROOT

CHILD = textwrap.dedent("""
    import sys, threading, zenoh
    from swarm.runtime.processes import serve

    class Session:
        def close(self):
            raise zenoh.ZError("close operation timed out!")

    class Options:
        def open(self):
            return Session()

    class Runner:
        def start(self):
            pass
        def run(self, stop):
            open(sys.argv[1], "w").write("done")

    print("exit", serve(Options(), lambda session: Runner()))  # not reached: serve ends the process
""")


def test_a_session_that_does_not_close_ends_the_process_with_its_work_done(tmp_path):
    out = tmp_path / "done.txt"
    proc = subprocess.run([sys.executable, "-c", CHILD, str(out)], cwd=ROOT, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert out.read_text() == "done"
    assert "did not close cleanly (close operation timed out!)" in proc.stderr
    assert "exit" not in proc.stdout and "Traceback" not in proc.stderr


def test_a_free_port_already_given_out_is_not_given_again(monkeypatch):
    """The system can hand the same free port out twice in a row (a site of the test suite once got
    F3 and L1 on one port): `free_port` skips the ones it is told are taken."""
    import swarm.runtime.processes as processes

    monkeypatch.delenv(processes.PORT_SHARE_ENV, raising=False)  # the system's choice, as outside the tests
    offered = iter([5100, 5100, 5100, 5101, 5100])

    class Socket:  # binds to "port 0" and is given the next of `offered`
        def __init__(self, *args: object) -> None:
            self.port = 0

        def __enter__(self) -> Socket:
            return self

        def __exit__(self, *args: object) -> None:
            pass

        def bind(self, address: tuple[str, int]) -> None:
            self.port = next(offered)

        def getsockname(self) -> tuple[str, int]:
            return ("127.0.0.1", self.port)

    import socket
    import types

    fake = types.SimpleNamespace(socket=Socket, AF_INET=socket.AF_INET, SOCK_STREAM=socket.SOCK_STREAM,
                                 SOCK_DGRAM=socket.SOCK_DGRAM)
    monkeypatch.setattr(processes, "socket", fake)  # this module's sockets only, not the interpreter's
    assert processes.free_port() == 5100
    assert processes.free_port({5100}) == 5101  # two offers of 5100 skipped
    assert processes.free_udp_port({5101}) == 5100


def test_a_port_share_gives_each_worker_its_own_ports(monkeypatch):
    """`pytest -n N` worker K (and what it starts) takes only ports p % N == K (tests/conftest.py)."""
    import swarm.runtime.processes as processes

    assert processes.port_share("1/3") == (1, 3)
    for text in ("", "3/3", "a/2", "1", "-1/2", "1/0"):
        assert processes.port_share(text) == (0, 1), text
    monkeypatch.setenv(processes.PORT_SHARE_ENV, "1/3")
    ports = [processes.free_port() for _ in range(20)] + [processes.free_udp_port() for _ in range(20)]
    assert {p % 3 for p in ports} == {1} and all(p in processes.SHARED_PORTS for p in ports)
    assert len(set(ports)) > 30  # drawn at random across the share
    with socket.socket() as taken:  # a port of the share someone listens on is not handed out
        busy = ports[0]
        taken.bind(("127.0.0.1", busy))
        taken.listen()
        offers = iter([busy, busy, ports[1]])
        monkeypatch.setattr(processes.random, "randrange", lambda *args: next(offers))
        assert processes.free_port() == ports[1]
