"""`swarm site bundle ID`: one boat's files in one folder, the formation's parameter files beside it,
a systemd unit whose command the `swarm` command takes, and one-sentence refusals."""

from __future__ import annotations

import shlex
import shutil
import stat

import pytest

from formation_config.fileformat import load_formation
from swarm.cli import build_parser, main
from swarm.site.bundle import pinned_requirements
from tests.site_helpers import WEDGE, make_site
from tests.zenoh_helpers import ROOT


@pytest.fixture()
def fleet(tmp_path):
    """The wedge with F2 on a parameter file of its own in a sub-folder, and its site."""
    (tmp_path / "hulls").mkdir()
    shutil.copyfile(ROOT / "vessel" / "data" / "paper_boat.toml", tmp_path / "hulls" / "f2-hull.toml")
    formation = tmp_path / "fleet.toml"
    shutil.copyfile(WEDGE, formation)
    assert main(["formation", "set", str(formation), "F2.params=hulls/f2-hull.toml"]) == 0
    make_site(tmp_path / "site", formation)
    return formation


def test_a_bundle_holds_what_the_boat_needs_and_its_unit_runs_the_node(fleet, tmp_path, capsys):
    out = tmp_path / "F2-bundle"
    hw = ROOT / "vessel" / "data" / "boat.toml"
    assert main(["site", "bundle", "F2", "--site", str(tmp_path / "site"), "--formation", str(fleet),
                 "--out", str(out), "--hw", str(hw)]) == 0
    assert "copy it onto F2 and run install.sh there as root" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["boat.toml", "f2-hull.toml", "fleet.toml", "install.sh",
                                                     "requirements.txt", "usv-swarm-F2.service", "zenoh.json5"]
    assert (out / "zenoh.json5").read_bytes() == (tmp_path / "site" / "nodes" / "F2" / "zenoh.json5").read_bytes()
    assert stat.S_IMODE((out / "zenoh.json5").stat().st_mode) == 0o600
    assert not list(out.glob("*.key")) and "ca" not in {p.name for p in out.iterdir()}  # the authority stays home
    copied, original = load_formation(out / "fleet.toml"), load_formation(fleet)
    assert copied.vessel("F2").settings.params == original.vessel("F2").settings.params
    assert copied.vessel("F2").settings.params_source == str(out / "f2-hull.toml")
    assert (out / "boat.toml").read_bytes() == hw.read_bytes()
    unit = (out / "usv-swarm-F2.service").read_text()
    assert "Restart=always" in unit and "WantedBy=multi-user.target" in unit and "KillSignal=SIGINT" in unit
    command = shlex.split(next(line for line in unit.splitlines() if line.startswith("ExecStart=")).split("=", 1)[1])
    assert command[0] == "/opt/usv-swarm/venv/bin/swarm"
    args = build_parser().parse_args(command[1:])  # the node's own command line takes it
    assert (args.id, args.formation, args.hw, args.zenoh_config) == ("F2", "fleet.toml", "boat.toml", "zenoh.json5")
    assert "systemctl enable --now usv-swarm-F2.service" in (out / "install.sh").read_text()
    pins = (out / "requirements.txt").read_text().split()
    assert pins == pinned_requirements() and any(p.startswith("eclipse-zenoh==1.10.") for p in pins)
    assert not any(p.startswith("pytest") for p in pins)  # the test tools stay on the laptop


def test_a_bundle_is_refused_in_one_sentence_and_leaves_nothing(fleet, tmp_path, capsys):
    site = str(tmp_path / "site")
    assert main(["site", "bundle", "L1", "--site", site, "--formation", str(fleet), "--out", str(tmp_path / "b")]) == 2
    assert "'L1' is not a vessel of fleet 'wedge-7': a bundle is for a boat" in capsys.readouterr().err
    assert main(["site", "bundle", "F9", "--site", site, "--formation", str(fleet), "--out", str(tmp_path / "b")]) == 2
    assert "is not a vessel of fleet" in capsys.readouterr().err
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    full = str(tmp_path / "full")
    assert main(["site", "bundle", "F1", "--site", site, "--formation", str(fleet), "--out", full]) == 2
    assert "is not empty" in capsys.readouterr().err
    assert main(["site", "bundle", "F1", "--site", site, "--formation", str(fleet), "--out", str(tmp_path / "b"),
                 "--platform", "manylinux2014_aarch64"]) == 2
    assert "--platform is for --wheelhouse" in capsys.readouterr().err
    assert not (tmp_path / "b").exists() and not list(tmp_path.glob(".b-*"))


def test_a_router_per_boat_a_client_of_it_and_a_bundle_with_both(tmp_path, capsys):
    """`site init --router-per-boat`: each boat's endpoint is its own router's (ID-router), which
    connects to the laptop's router and the other boats' routers; the boat's node is a client of its
    router alone; the boat's bundle carries the router's config and a unit started before the node's."""
    import json

    from swarm.site import layout

    site_dir = tmp_path / "site"
    assert main(["site", "init", str(WEDGE), "--out", str(site_dir), "--host", "10.0.0.10",
                 "--endpoint", "F1=tls/10.0.0.11:7447", "--endpoint", "F2=tls/10.0.0.12:7447",
                 "--router-per-boat"]) == 0
    capsys.readouterr()
    site = layout.load(site_dir)

    def config(node_id: str) -> dict:
        text = site.config(node_id).read_text()
        return json.loads("\n".join(x for x in text.splitlines() if not x.startswith("//")))

    f1, r1 = config("F1"), config("F1-router")
    assert site.nodes["F1"].via == "F1-router" and site.nodes["F1-router"].endpoint == "tls/10.0.0.11:7447"
    assert f1["mode"] == "client" and f1["listen"]["endpoints"] == []
    assert f1["connect"]["endpoints"] == ["tls/10.0.0.11:7447"]
    assert r1["mode"] == "router" and r1["listen"]["endpoints"] == ["tls/10.0.0.11:7447"]
    routers = {f"{v.id}-router" for v in load_formation(WEDGE).vessels}
    others = {site.nodes[x].endpoint for x in routers - {"F1-router"}}
    assert set(r1["connect"]["endpoints"]) == {site.nodes["router"].endpoint, *others}
    assert config("supervisor")["connect"]["endpoints"] == [site.nodes["router"].endpoint]
    out = tmp_path / "F1"
    assert main(["site", "bundle", "F1", "--site", str(site_dir), "--formation", str(WEDGE), "--out", str(out)]) == 0
    assert (out / "router.json5").read_bytes() == site.config("F1-router").read_bytes()
    unit = (out / "usv-swarm-F1-router.service").read_text()
    assert "ExecStart=/opt/usv-swarm/venv/bin/swarm router --zenoh-config router.json5" in unit
    assert "Before=usv-swarm-F1.service" in unit
    install = (out / "install.sh").read_text()
    assert install.index("usv-swarm-F1-router.service") < install.index("enable --now usv-swarm-F1.service")


def test_a_bundle_with_a_missing_or_broken_hardware_file_is_refused_before_anything_is_written(fleet, tmp_path, capsys):
    site, out = str(tmp_path / "site"), tmp_path / "b"
    assert main(["site", "bundle", "F1", "--site", site, "--formation", str(fleet), "--out", str(out),
                 "--hw", str(tmp_path / "none.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[card]\nbaud = -3\n")
    assert main(["site", "bundle", "F1", "--site", site, "--formation", str(fleet), "--out", str(out),
                 "--hw", str(bad)]) == 2
    assert "card.baud" in capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.glob(".b-*"))
