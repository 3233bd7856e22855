"""`swarm site init`: the files it writes, the certificates (checked with the cryptography package
against the authority), the rules it derives from the graph, its one-sentence errors; and config
files whose settings are kept unless the command line sets them."""

from __future__ import annotations

import json
import re
import stat

from cryptography import x509
from cryptography.x509.oid import NameOID

from formation_config.fileformat import load_formation
from swarm.cli import main
from swarm.runtime.session import SessionOptions
from swarm.site import rules
from swarm.wire import keys
from tests.site_helpers import WEDGE, make_site


def _config(path):
    text = path.read_text()
    return json.loads("\n".join(line for line in text.splitlines() if not line.startswith("//")))


def test_site_init_writes_keys_certificates_and_configs(tmp_path, capsys):
    out = tmp_path / "site"
    assert main(["site", "init", str(WEDGE), "--out", str(out), "--base-port", "27447",
                 "--endpoint", "F1=tls/10.0.0.11:7447", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    f = load_formation(WEDGE)
    expected = {"router", "supervisor", "recorder", "view", "operator", *f.node_ids()}
    assert set(shown["nodes"]) == expected
    ca = x509.load_pem_x509_certificate((out / "ca" / "ca.pem").read_bytes())
    assert stat.S_IMODE((out / "ca" / "ca.key").stat().st_mode) == 0o600
    for node_id in expected:
        folder = out / "nodes" / node_id
        assert stat.S_IMODE((folder / "key.pem").stat().st_mode) == 0o600
        assert stat.S_IMODE((folder / "zenoh.json5").stat().st_mode) == 0o600
        cert = x509.load_pem_x509_certificate((folder / "cert.pem").read_bytes())
        cert.verify_directly_issued_by(ca)  # raises unless the authority signed it
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == node_id
        config = _config(folder / "zenoh.json5")
        assert config["transport"]["link"]["protocols"] == ["tls"]
        assert config["transport"]["link"]["tls"]["enable_mtls"] is True
        assert config["access_control"]["default_permission"] == "deny"
        endpoints = config["listen"]["endpoints"]
        assert all(e.startswith("tls/") for e in endpoints + config["connect"]["endpoints"])
        if node_id in ("view", "operator"):
            assert config["mode"] == "client" and endpoints == []
        else:
            assert endpoints == [shown["nodes"][node_id]["endpoint"]]
    f1 = x509.load_pem_x509_certificate((out / "nodes" / "F1" / "cert.pem").read_bytes())
    names = f1.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert [str(ip) for ip in names.get_values_for_type(x509.IPAddress)] == ["10.0.0.11"]
    assert shown["nodes"]["router"]["endpoint"] == "tls/127.0.0.1:27447"


def test_rules_follow_the_graph():
    f = load_formation(WEDGE)
    fleet = f.fleet
    f2 = rules.grants(f, "F2", rules.VESSEL)
    assert f2.put == (keys.state(fleet, "F2"), keys.telemetry(fleet, "F2"), keys.alert(fleet, "F2"))
    assert f2.subscribe == (keys.state(fleet, "L1"), keys.state(fleet, "F1"), keys.formation(fleet),
                            keys.traffic(fleet), keys.all_telemetry(fleet), keys.all_contacts(fleet))
    # its leaders' states only; the supervisor's formation and advisories; the fleet's telemetry (its hulls)
    assert keys.traffic(fleet) in rules.grants(f, "supervisor", rules.SUPERVISOR).put
    assert f2.answer == (keys.cmd(fleet, "F2"),) and f2.token == (keys.alive(fleet, "F2"),)
    acl = rules.access_control(f, {"F2": rules.VESSEL, "operator": rules.OPERATOR, "view": rules.VIEW})
    ingress = {(r["id"].split("/")[0], m): r["key_exprs"] for r in acl["rules"] if r["flows"] == ["ingress"]
               for m in r["messages"]}
    assert ingress[("operator", "query")][0] == keys.all_cmds(fleet)
    assert not any(keys.all_cmds(fleet) in k for (who, m), k in ingress.items() if who != "operator")
    assert ("view", "put") not in ingress and ingress[("operator", "put")] == [keys.all_contacts(fleet)]  # craft only
    assert [p["subjects"] for p in acl["policies"]] == [["F2/cert"], ["operator/cert"], ["view/cert"]]


def test_site_init_refuses_mistakes_in_one_sentence(tmp_path, capsys):
    cases = [
        (["--endpoint", "F1=tcp/127.0.0.1:7447"], "must be tls/HOST:PORT"),
        (["--endpoint", "F9=tls/127.0.0.1:7447"], "names 'F9', which is not in the site"),
        (["--endpoint", "F1=tls/127.0.0.1:7447", "--endpoint", "F2=tls/127.0.0.1:7447"], "both listen on"),
        (["--hub", "operator"], "is not a listening identity"),
        (["--days", "36500000"], "--days must be between 1 and 36500 (100 years), not 36500000"),
        (["--days", "0"], "--days must be between 1 and 36500"),
    ]
    for extra, words in cases:
        assert main(["site", "init", str(WEDGE), "--out", str(tmp_path / "s"), *extra]) == 2
        err = capsys.readouterr().err
        assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        assert not (tmp_path / "s").exists()
    renamed = tmp_path / "reserved.toml"
    renamed.write_text(re.sub(r'"F7"', '"supervisor"', WEDGE.read_text()))
    assert main(["site", "init", str(renamed), "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "supervisor" in err and "reserved" in err, err  # `formation check` refuses a reserved id first
    make_site(tmp_path / "made")
    assert main(["site", "init", str(WEDGE), "--out", str(tmp_path / "made")]) == 2
    assert "already exists" in capsys.readouterr().err


def test_a_config_file_keeps_its_settings_unless_the_command_line_sets_them(tmp_path):
    config = tmp_path / "mine.json5"
    config.write_text(json.dumps({"mode": "client", "connect": {"endpoints": ["tls/10.0.0.1:7447"]},
                                  "scouting": {"multicast": {"enabled": True}}, "timestamping": {"enabled": True}}))
    kept = SessionOptions(config_file=str(config)).config()
    assert json.loads(kept.get_json("mode")) == "client"
    assert json.loads(kept.get_json("connect/endpoints")) == ["tls/10.0.0.1:7447"]
    assert json.loads(kept.get_json("scouting/multicast/enabled")) is True
    assert json.loads(kept.get_json("timestamping/enabled")) is True
    overridden = SessionOptions(config_file=str(config), mode="peer", connect=("tls/10.0.0.2:7447",)).config()
    assert json.loads(overridden.get_json("mode")) == "peer"
    assert json.loads(overridden.get_json("connect/endpoints")) == ["tls/10.0.0.2:7447"]
    assert json.loads(overridden.get_json("scouting/multicast/enabled")) is True
    plain = SessionOptions().config()  # no file: this machine's defaults
    assert json.loads(plain.get_json("scouting/multicast/enabled")) is False
    assert json.loads(plain.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]


def test_the_command_line_sets_only_what_it_names_over_a_config_file(tmp_path):
    import argparse

    from swarm.runtime.session import add_zenoh_arguments, options_from_args

    parser = argparse.ArgumentParser()
    add_zenoh_arguments(parser)
    options = options_from_args(parser.parse_args(["--zenoh-config", str(tmp_path / "x.json5")]))
    assert (options.mode, options.listen, options.connect, options.multicast_scouting) == (None, None, None, None)
    options = options_from_args(parser.parse_args(["--zenoh-config", "x", "--listen", "tls/127.0.0.1:1"]))
    assert options.listen == ("tls/127.0.0.1:1",) and options.connect is None


def test_a_tls_config_file_that_leaves_the_listener_to_zenoh_is_refused(tmp_path):
    import pytest

    from vessel.errors import InputError

    tls = {"root_ca_certificate": "ca.pem", "enable_mtls": True}
    config = tmp_path / "own.json5"
    config.write_text(json.dumps({"mode": "peer", "transport": {"link": {"tls": tls}}}))
    with pytest.raises(InputError, match=r"would also listen in plaintext on tcp/\[::\]:0"):
        SessionOptions(config_file=str(config)).config()  # zenoh's default listener: plaintext TCP, every interface
    SessionOptions(config_file=str(config), listen=("tls/127.0.0.1:1",)).config()  # the command line sets it
    for fixed in ({"listen": {"endpoints": []}}, {"mode": "client"}, {"listen": {"endpoints": ["tls/127.0.0.1:1"]}}):
        config.write_text(json.dumps({"mode": "peer", "transport": {"link": {"tls": tls}}} | fixed))
        SessionOptions(config_file=str(config)).config()


def test_the_router_is_a_router_whatever_its_config_file_says_of_the_mode(tmp_path):
    """A config file that sets no mode (zenoh's default is peer), or sets peer: `swarm router` is
    still a router; --as-peer and --zenoh-mode still choose."""
    from swarm.cli import build_parser
    from swarm.runtime.session import router_options

    parser = build_parser()
    silent, peer = tmp_path / "silent.json5", tmp_path / "peer.json5"
    silent.write_text(json.dumps({"listen": {"endpoints": ["tcp/127.0.0.1:0"]}}))
    peer.write_text(json.dumps({"mode": "peer"}))
    for config in (silent, peer):
        options = router_options(parser.parse_args(["router", "--zenoh-config", str(config)]))
        assert json.loads(options.config().get_json("mode")) == "router", config.name
    as_peer = router_options(parser.parse_args(["router", "--zenoh-config", str(silent), "--as-peer"]))
    assert json.loads(as_peer.config().get_json("mode")) == "peer"
    client = router_options(parser.parse_args(["router", "--zenoh-config", str(silent), "--zenoh-mode", "client"]))
    assert json.loads(client.config().get_json("mode")) == "client"

