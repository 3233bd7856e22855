"""A whole fleet on a site: `swarm fleet up --site` reaches formation mode over mutual TLS, and no
process it started listens on anything but its TLS endpoint from the site (read from /proc by pid)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from formation_config.fileformat import load_formation
from swarm.runtime.processes import wait_for_port
from swarm.runtime.session import SessionOptions
from swarm.site import load as load_site
from swarm.wire import codec, keys
from tests.site_helpers import STRAIGHT, make_site
from tests.zenoh_helpers import ROOT, wait_until
from vessel.errors import InputError


def _children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    return [int(x) for x in out.stdout.split()]


def open_ports(pid: int) -> dict[str, set[int]]:
    """The TCP ports `pid` listens on and the UDP ports it has bound, from its sockets' inodes in
    /proc/<pid>/fd matched against /proc/<pid>/net/{tcp,tcp6,udp,udp6}."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = fd.readlink().name
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports: dict[str, set[int]] = {"tcp": set(), "udp": set()}
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        for line in Path(f"/proc/{pid}/net/{proto}").read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if inode in inodes and (proto.startswith("udp") or state == "0A"):  # 0A: LISTEN
                ports[proto[:3]].add(int(local.rsplit(":", 1)[1], 16))
    return ports


@pytest.mark.slow
def test_fleet_up_on_a_site_flies_over_mutual_tls_with_no_plaintext_port(tmp_path):
    site = make_site(tmp_path / "site", STRAIGHT)
    launcher = subprocess.Popen([sys.executable, "-m", "swarm", "fleet", "up", str(STRAIGHT), "--site",
                                 str(site.folder), "--duration", "60"], cwd=ROOT, stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    modes: list[str] = []
    try:
        assert wait_for_port(site.host_port("router")[1], 20.0)  # the view is a client: the router first
        with SessionOptions(config_file=str(site.config("view"))).open() as session:
            def on_telemetry(sample) -> None:
                modes.append(codec.decode(sample.payload.to_bytes(), "T", "F1").mode)

            sub = session.declare_subscriber(keys.telemetry("paper-straight", "F1"), on_telemetry)
            assert wait_until(lambda: "formation" in modes, 45.0, 0.1), modes[-5:]
            sub.undeclare()
        children = _children_of(launcher.pid)
        assert len(children) == 5  # router, supervisor, L1, L2, F1
        names = {}
        for pid in children:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            config = Path(argv[argv.index(b"--zenoh-config") + 1].decode())
            names[pid] = config.parent.name
        assert sorted(names.values()) == ["F1", "L1", "L2", "router", "supervisor"]
        for pid, node_id in [*names.items(), (launcher.pid, "view")]:
            endpoint = site.nodes[node_id].endpoint
            expected = {site.host_port(node_id)[1]} if endpoint else set()
            assert open_ports(pid) == {"tcp": expected, "udp": set()}, node_id
    finally:
        launcher.send_signal(signal.SIGINT)
        launcher.wait(timeout=20)
    assert launcher.returncode == 0, launcher.stderr.read().decode()


@pytest.mark.slow
def test_lockstep_simulation_on_a_site_reaches_formation_mode(tmp_path, capsys):
    from swarm.cli import main

    site = make_site(tmp_path / "site", STRAIGHT, simulation=True)
    out = tmp_path / "run"
    assert main(["sim", "run", "paper-straight", "--engine", "processes", "--site", str(site.folder),
                 "--duration", "10", "--out", str(out), "--json"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["followers"]["F1"]["formation_entry_s"] is not None
    assert metrics["world"]["missed_ticks"] == 0
    made = load_site(site.folder)
    with pytest.raises(InputError, match="no simulation identities"):
        made_plain = make_site(tmp_path / "plain", STRAIGHT)
        made_plain.check_formation(load_formation(STRAIGHT), need_world=True)
    assert made.simulation
