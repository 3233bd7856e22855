"""`swarm.processes.serve`: a session that zenoh cannot close does not turn a finished process into a failure."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from tests.zenoh_helpers import ROOT

CHILD = textwrap.dedent("""
    import sys, threading, zenoh
    from swarm.processes import serve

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
