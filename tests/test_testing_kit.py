"""The test kit (swarm.testing) through its pytest fixtures, as a user's test meets them: found by the
plugin's entry point, not imported; and a user's test in a fresh folder, written as docs/testing.md has
it, passes under pytest there."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from swarm.testing import assert_formation_held, assert_no_alert, assert_separation, wait_until

ROOT = Path(__file__).resolve().parents[1]
STRAIGHT = ROOT / "formation_config" / "examples" / "paper-straight.toml"


def test_a_node_core_walks_to_formation_and_raises_a_stale_leader(core_harness):
    node = core_harness(STRAIGHT, "F1")
    assert node.tick(10) == "idle"
    assert node.command("start").accepted
    assert node.run_until("formation", limit_s=60.0)
    assert_no_alert(node, "leader.stale")
    node.silent.add("L2")
    node.tick(20)
    assert node.tick() == "degraded"
    assert [a.code for a in node.alerts()].count("leader.stale") == 1
    assert {t.mode for t in node.telemetry()} >= {"idle", "init", "formation", "degraded"}


def test_sessions_of_the_hub_meet_on_loopback(zenoh_hub):
    got: list[bytes] = []
    a, b = zenoh_hub.open(), zenoh_hub.open()
    sub = b.declare_subscriber("kit/test", lambda sample: got.append(sample.payload.to_bytes()))
    publisher = a.declare_publisher("kit/test")
    assert wait_until(lambda: (publisher.put(b"hello"), bool(got))[1], 10.0)
    assert got[0] == b"hello" and zenoh_hub.endpoint.startswith("tcp/127.0.0.1:")
    sub.undeclare()
    publisher.undeclare()


def test_a_fleet_flown_in_lockstep_holds_its_formation(lockstep_fleet):
    run = lockstep_fleet(STRAIGHT, duration_s=40.0)
    rms = assert_formation_held(run, rms_m=0.10, after_s=30.0)
    assert set(rms) == {"F1"}
    assert assert_separation(run, 1.6) > 1.6


def test_a_users_test_from_the_docs_passes_in_a_fresh_folder(tmp_path):
    """The example of docs/testing.md, as it is there, against a copy of the user's own formation."""
    text = (ROOT / "docs" / "testing.md").read_text()
    example = text.split("```python\n", 1)[1].split("```", 1)[0]
    (tmp_path / "fleet.toml").write_text(STRAIGHT.read_text())
    (tmp_path / "test_my_fleet.py").write_text(example)
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_my_fleet.py"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "2 passed" in done.stdout
