"""A site over its life (`swarm.site.renewal`): renewal, revocation, expiry seen coming, and a link
closed when a certificate on it expires (loopback, in-process sessions with the site's configs)."""

from __future__ import annotations

import datetime as dt
import json
import threading
from pathlib import Path

import pytest
import zenoh

from formation_config.fileformat import load_formation
from swarm import site as sites
from swarm.cli import main
from swarm.runtime.processes import free_port
from swarm.site import pki, renewal
from swarm.site.layout import Site
from swarm.wire import keys
from tests.site_helpers import STRAIGHT, sessions

FLEET = "paper-straight"


def small_site(folder: Path, days: float = 365) -> Site:
    """paper-straight's site, each listener on a free loopback port, certificates of `days`."""
    f = load_formation(STRAIGHT)
    draft = sites.plan(f)
    given: set[int] = set()
    endpoints = {}
    for node in draft.nodes.values():
        if node.endpoint:
            given.add(port := free_port(given))
            endpoints[node.id] = f"tls/127.0.0.1:{port}"
    return sites.write(sites.plan(f, endpoints), f, folder, days)


def config_body(site: Site, node_id: str) -> dict:
    return renewal.read_config(site.config(node_id))[1]


def test_renewal_reissues_one_identity_and_touches_no_other_config(tmp_path: Path) -> None:
    site = small_site(tmp_path / "site")
    f1 = site.folder / "nodes" / "F1"
    old_cert, old_key = (f1 / "cert.pem").read_bytes(), (f1 / "key.pem").read_bytes()
    others = {x: site.config(x).read_bytes() for x in site.nodes if x != "F1"}
    ca = pki.not_after((site.folder / "ca" / "ca.pem").read_bytes())
    assert ca - pki.not_after(old_cert) >= dt.timedelta(days=3650 - 1)  # the authority outlives its nodes

    assert main(["site", "renew", "F1", "--site", str(site.folder), "--days", "10"]) == 0
    cert, key = (f1 / "cert.pem").read_bytes(), (f1 / "key.pem").read_bytes()
    assert cert != old_cert and key != old_key
    left = pki.not_after(cert) - dt.datetime.now(dt.UTC)
    assert dt.timedelta(days=10) - dt.timedelta(minutes=5) < left <= dt.timedelta(days=10)
    tls = config_body(site, "F1")["transport"]["link"]["tls"]
    import base64

    assert base64.b64decode(tls["connect_certificate_base64"]) == cert
    assert base64.b64decode(tls["listen_certificate_base64"]) == cert
    assert base64.b64decode(tls["connect_private_key_base64"]) == key
    assert tls["close_link_on_expiration"] is True
    assert {x: site.config(x).read_bytes() for x in site.nodes if x != "F1"} == others
    assert site.config("F1").stat().st_mode & 0o777 == 0o600


def test_renewal_and_revocation_refuse_what_they_cannot_do_in_one_sentence(tmp_path: Path, capsys) -> None:
    site = small_site(tmp_path / "site")
    assert main(["site", "renew", "F9", "--site", str(site.folder)]) == 2
    assert "has no identity 'F9'" in capsys.readouterr().err
    assert main(["site", "renew", "F1", "--site", str(site.folder), "--days", "0"]) == 2
    assert "--days must be between 1 and 36500" in capsys.readouterr().err
    (site.folder / "ca" / "ca.key").rename(tmp_path / "ca.key")  # the authority's key kept elsewhere
    assert main(["site", "renew", "F1", "--site", str(site.folder)]) == 2
    assert "renew where the site was made" in capsys.readouterr().err


def test_a_revoked_identity_is_in_no_config_and_cannot_be_renewed(tmp_path: Path, capsys) -> None:
    site = small_site(tmp_path / "site")
    assert any(r["id"].startswith("F1/") for r in config_body(site, "router")["access_control"]["rules"])
    assert main(["site", "revoke", "F1", "--site", str(site.folder)]) == 0
    assert "F1 is out of the rules of" in capsys.readouterr().out
    for node_id in site.nodes:
        acl = config_body(site, node_id)["access_control"]
        named = [x["id"] for part in ("rules", "subjects", "policies") for x in acl[part]]
        assert named and not any(x.startswith("F1/") for x in named), node_id
        assert acl["default_permission"] == "deny"
    assert json.loads((site.folder / "site.json").read_text())["revoked"] == ["F1"]
    assert main(["site", "renew", "F1", "--site", str(site.folder)]) == 2
    assert "is revoked" in capsys.readouterr().err
    assert main(["site", "revoke", "F1", "--site", str(site.folder)]) == 2
    assert sites.load(site.folder).nodes["F1"].kind == "vessel"  # still a readable site


def test_status_warns_30_days_before_a_certificate_of_the_site_expires(tmp_path: Path, capsys) -> None:
    site = small_site(tmp_path / "site", days=20)
    warned = renewal.expiring(site.config("operator"))
    named = {text.split("the certificate of ")[1].split(" expires")[0] for text in warned}
    assert named == set(site.nodes), warned  # every node's, 20 days off; not the authority's, ten years off
    assert all("expires in 19 days" in text and "swarm site renew" in text for text in warned)
    assert renewal.expiring(site.config("operator"), within_days=10) == []
    later = dt.datetime.now(dt.UTC) + dt.timedelta(days=21)
    assert all(" expired " in text for text in renewal.expiring(site.config("operator"), now=later))
    code = main(["status", "--fleet", FLEET, "--timeout", "0.2", "--zenoh-config", str(site.config("operator"))])
    err = capsys.readouterr().err
    assert code != 0 and "swarm: warning: the certificate of F1 expires in 19 days" in err, err  # (no router here)


@pytest.mark.slow
def test_a_link_closes_when_a_certificate_on_it_expires(tmp_path: Path) -> None:
    """Certificates valid for 25 s: F1's link to the router works, and ends once they expire (zenoh's
    `close_link_on_expiration`): the router hears F1's token go. Before the expiry it stays."""
    lifetime_s = 25.0
    made = dt.datetime.now(dt.UTC)
    site = small_site(tmp_path / "site", days=lifetime_s / 86400.0)
    expiry = pki.not_after((site.folder / "nodes" / "F1" / "cert.pem").read_bytes())
    assert abs((expiry - made).total_seconds() - lifetime_s) < 2.0
    gone = threading.Event()
    came = threading.Event()
    with sessions() as s:
        router = s.open(site.config("router"))

        def on_token(sample: zenoh.Sample) -> None:
            (came if sample.kind == zenoh.SampleKind.PUT else gone).set()

        sub = router.liveliness().declare_subscriber(keys.alive(FLEET, "F1"), on_token, history=True)
        f1 = s.open(site.config("F1"), listen=(), connect=(site.nodes["router"].endpoint,))
        token = f1.liveliness().declare_token(keys.alive(FLEET, "F1"))
        assert came.wait(20.0), "F1 never linked"
        before = (expiry - dt.datetime.now(dt.UTC)).total_seconds()
        assert not gone.wait(max(0.0, before - 1.0)), "the link closed before the certificate expired"
        # Bounded generously: how soon after the expiry it closes is a figure (docs/site.md), not a verdict.
        assert gone.wait(before + 30.0), "the link outlived the certificate"
        print(f"closed {(dt.datetime.now(dt.UTC) - expiry).total_seconds():.2f} s after the expiry")
        token.undeclare()
        sub.undeclare()
