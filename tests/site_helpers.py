"""Sites for the tests: made by `swarm site init` on loopback, every listener on a free port."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path

import zenoh

from formation_config.fileformat import load_formation
from swarm import site as sites
from swarm.runtime.processes import free_port
from swarm.runtime.session import SessionOptions
from swarm.site import Site
from tests.zenoh_helpers import ROOT

WEDGE = ROOT / "formation_config" / "examples" / "wedge-7.toml"
STRAIGHT = ROOT / "formation_config" / "examples" / "paper-straight.toml"


def make_site(folder: Path, formation: Path = WEDGE, simulation: bool = False) -> Site:
    """A site of `formation` in `folder`, each listening identity on its own free loopback port."""
    f = load_formation(formation)
    draft = sites.plan(f, simulation=simulation)
    given: set[int] = set()  # distinct: the system may hand the same free port out twice in a row
    endpoints = {}
    for node in draft.nodes.values():
        if node.endpoint:
            given.add(port := free_port(given))
            endpoints[node.id] = f"tls/127.0.0.1:{port}"
    return sites.write(sites.plan(f, endpoints, simulation=simulation), f, folder)


def listen_port(site: Site, node_id: str) -> int:
    return site.host_port(node_id)[1]


def tls_config(path: Path, ca: Path, key: Path | None, cert: Path | None, connect: list[str]) -> Path:
    """A zenoh config of an outsider: TLS towards the site's authority, with the given key and
    certificate (or none), no listener, no rules of its own."""
    tls: dict[str, object] = {"root_ca_certificate": str(ca), "verify_name_on_connect": True}
    if key is not None and cert is not None:
        tls |= {"enable_mtls": True, "connect_private_key": str(key), "connect_certificate": str(cert)}
    path.write_text(json.dumps({"mode": "peer", "listen": {"endpoints": []}, "connect": {"endpoints": connect},
                                "scouting": {"multicast": {"enabled": False}, "delay": 50},
                                "transport": {"link": {"tls": tls}}}), encoding="utf-8")
    return path


class Sessions:
    """Sessions opened by a test, each closed at the end (newest first)."""

    def __init__(self) -> None:
        self.opened: list[zenoh.Session] = []

    def open(self, config: Path, **overrides: object) -> zenoh.Session:
        session = SessionOptions(config_file=str(config), **overrides).open()  # type: ignore[arg-type]
        self.opened.append(session)
        return session

    def close(self) -> None:
        for s in reversed(self.opened):
            with contextlib.suppress(Exception):
                s.close()


@contextlib.contextmanager
def sessions() -> Iterator[Sessions]:
    s = Sessions()
    try:
        yield s
    finally:
        s.close()
