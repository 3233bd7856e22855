"""Scenario events that cut and heal a node's link: read from the file, flown by both engines.

In-process the cut node's followers hear nothing from it (and it nothing from its leaders); in the
many-process run the world signals the node's link emulator (SIGUSR1 cuts, SIGUSR2 heals)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim_harness.engine import MODES, run
from sim_harness.linkspec import parse_link
from sim_harness.scenarios import load_scenario, scenario_settings
from swarm.cli import main
from tests.zenoh_helpers import ROOT
from vessel.control.modes import Mode
from vessel.errors import InputError

STRAIGHT = ROOT / "formation_config" / "examples" / "paper-straight.toml"
DEGRADED, FORMATION = MODES.index(Mode.DEGRADED), MODES.index(Mode.FORMATION)


def _scenario(tmp_path, events: str, duration: float = 30.0):
    path = tmp_path / "cut.toml"
    path.write_text(f'formation = "{STRAIGHT}"\nduration_s = {duration}\n' + events)
    return path


def _cut_and_heal(s, cut_s: float, heal_s: float) -> tuple[set[int], float | None]:
    t, mode = s["t"], s["mode"]
    during = set(np.unique(mode[(t >= cut_s + 0.5) & (t < heal_s)]).astype(int).tolist())
    back = t[(t >= heal_s) & (mode == FORMATION)]
    return during, (float(back[0]) - heal_s) if back.size else None


def test_a_cut_leader_degrades_its_follower_and_the_heal_brings_it_back_in_process(tmp_path):
    path = _scenario(tmp_path, '[[events]]\nat_s = 15.0\ncut = "L1"\n[[events]]\nat_s = 20.0\nheal = "L1"\n')
    scenario = load_scenario(str(path))
    assert [(e.cut, e.heal) for e in scenario.events] == [("L1", None), (None, "L1")]
    s = run(scenario.formation, scenario_settings(scenario)).series["F1"]
    during, back = _cut_and_heal(s, 15.0, 20.0)
    assert during == {DEGRADED}  # l-psi on L2 while L1 is cut off
    assert back is not None and back <= 3.0


@pytest.mark.parametrize(("events", "words"), [
    ('[[events]]\nat_s = 5.0\ncut = "L9"\n', "not a node"),
    ('[[events]]\nat_s = 5.0\ncut = "L1"\nheal = "L1"\n', "exactly one"),
    ('[[events]]\nat_s = 5.0\ncut = "L1"\nkill = "F1"\n', "exactly one"),
])
def test_a_bad_link_event_is_one_sentence(tmp_path, capsys, events, words):
    assert main(["sim", "run", str(_scenario(tmp_path, events)), "--engine", "inprocess"]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_processes_need_a_link_to_cut(tmp_path, capsys):
    path = _scenario(tmp_path, '[[events]]\nat_s = 5.0\ncut = "L1"\n')
    assert main(["sim", "run", str(path), "--engine", "processes", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "--link" in err and "L1" in err and "Traceback" not in err, err


@pytest.mark.slow
def test_the_world_cuts_and_heals_a_leaders_link_emulator(tmp_path, capsys):
    """Real time, L1 behind the link emulator: cut at 12 s, healed at 17 s. F1 degrades on L2 while
    L1 is cut and is back in formation within 3 s of the heal."""
    path = _scenario(tmp_path, '[[events]]\nat_s = 12.0\ncut = "L1"\n[[events]]\nat_s = 17.0\nheal = "L1"\n', 24.0)
    out = tmp_path / "run"
    assert main(["sim", "run", str(path), "--engine", "processes", "--clock", "realtime", "--link", "L1:delay=0ms",
                 "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    data = np.load(out / "series.npz")
    s = {k.split("/", 1)[1]: data[k] for k in data.files if k.startswith("F1/")}
    during, back = _cut_and_heal(s, 12.0, 17.0)
    assert DEGRADED in during and FORMATION not in during, during
    assert back is not None and back <= 3.0, back
    assert json.loads((out / "metrics.json").read_text())["followers"]["F1"]["formation_entry_s"] is not None


def test_links_per_leader_or_vessel_become_emulators_between_each_node_and_the_router(tmp_path):
    """`--link SPEC` puts every virtual leader behind a link, `--link ID:SPEC` one node (it wins):
    each gets an emulator child; over UDP (the default) the node's session runs over UDP to the
    router's UDP endpoint, where states can be lost; each vessel is told the worst of its leaders' links."""
    from sim_harness.run_plan import Launch, link_options, parse_links

    links = parse_links(["delay=100ms,jitter=50ms,loss=20%", "L2:delay=300ms,over=tcp"], ["F1"], ["L1", "L2"])
    assert link_options((links["L1"],)) == ["--link-latency", "0.15", "--stale-periods", "6.0"]  # a loss is a loss
    assert link_options((parse_link("loss=2%,rto=250ms,over=tcp"),))[1] == "0.25"  # a loss is a retransmission
    # A state crosses its leader's link and then the follower's own: delays add, losses combine.
    two = (parse_link("delay=100ms,loss=10%"), parse_link("delay=100ms,loss=10%"))
    assert link_options(two) == link_options((parse_link("delay=200ms,loss=19%"),))
    assert link_options(two, (parse_link("delay=50ms"),))[1] == "0.2"  # the worst path
    assert (links["L1"].loss, links["L1"].over, links["L2"].delay_s, links["L2"].over) == (0.2, "udp", 0.3, "tcp")
    with pytest.raises(InputError, match="L9"):
        parse_links(["L9:delay=1ms"], ["F1"], ["L1", "L2"])
    launch = Launch("paper-straight", tmp_path, "realtime", links=links)
    launch.plan(STRAIGHT, 7000)
    argv = {c.name: c.argv for c in launch.children}
    assert "udp/127.0.0.1:" in " ".join(argv["router"]) and "tcp/127.0.0.1:7000" in argv["router"]
    l1, l2 = argv["L1-link"], argv["L2-link"]
    assert "--zenoh-udp" in l1 and "--udp" in l1 and "--tcp" in l2 and "--zenoh-udp" not in l2
    assert parse_link(l1[l1.index("--link") + 1]) == links["L1"]  # the emulator gets every setting
    assert argv["L1"][argv["L1"].index("--connect") + 1].startswith("udp/127.0.0.1:")
    assert argv["L2"][argv["L2"].index("--connect") + 1].startswith("tcp/127.0.0.1:")
    f1 = argv["F1"]
    assert f1[f1.index("--stale-periods") + 1] == "6.0"  # for the 20 % loss on L1's link
    assert f1[f1.index("--link-latency") + 1] == "0.3"  # L2's 300 ms (L1's: 150 ms)



def test_with_a_site_a_link_carries_the_tls_bytes_over_tcp_and_over_udp_is_refused(tmp_path):
    """A site's links are mutual TLS, which runs over TCP only: the node keeps its identity and rules
    and connects, in client mode, to the emulator, which forwards the TLS bytes to the router."""
    from sim_harness.run_plan import Launch, parse_links
    from tests.site_helpers import make_site

    site = make_site(tmp_path / "site", STRAIGHT, simulation=True)
    host, router_port = site.host_port("router")
    links = parse_links(["delay=100ms,over=tcp"], ["F1"], ["L1", "L2"])
    launch = Launch("paper-straight", tmp_path / "run", "realtime", site=site, links=links)
    launch.plan(STRAIGHT, router_port)
    argv = {c.name: c.argv for c in launch.children}
    emu = argv["L1-link"]
    assert emu[emu.index("--tcp") + 1].endswith(f"={host}:{router_port}")
    l1 = argv["L1"]
    assert l1[l1.index("--zenoh-config") + 1] == str(site.config("L1"))
    assert l1[l1.index("--connect") + 1] == f"tls/{host}:{emu[emu.index('--tcp') + 1].split('=')[0].split(':')[1]}"
    assert l1[l1.index("--zenoh-mode") + 1] == "client"
    udp = Launch("paper-straight", tmp_path / "run2", "realtime", site=site,
                 links=parse_links(["delay=100ms"], ["F1"], ["L1", "L2"]))
    with pytest.raises(InputError, match="over=tcp"):
        udp.plan(STRAIGHT, router_port)


def test_real_time_nodes_are_clients_of_the_router_and_lockstep_nodes_peers(tmp_path):
    """Real time is a star (each node one link, to the router); lockstep a mesh (no extra hop a tick)."""
    from sim_harness.run_plan import Launch

    for clock, client in (("realtime", True), ("lockstep", False)):
        launch = Launch("paper-straight", tmp_path / clock, clock)
        launch.plan(STRAIGHT, 7000)
        for child in launch.children:
            if child.name == "router":  # the star's hub runs zenoh's own runtime (several threads)
                assert "--zenoh-mode" not in child.argv
                assert ("ZENOH_RUNTIME" in child.env) is client
                continue
            assert ("--zenoh-mode" in child.argv) is client, (clock, child.name)
            if client:
                assert child.argv[child.argv.index("--zenoh-mode") + 1] == "client"
