"""The files of a site and what they hold.

    DIR/site.json                 who is in the site: fleet, kinds, modes, endpoints, the graph
    DIR/ca/ca.pem, ca/ca.key      the certificate authority (keep ca.key off the boats); it is
                                  valid for twice the nodes' days, and ten years at least, so
                                  that nodes are renewed under it (`swarm.site.renewal`)
    DIR/nodes/<id>/cert.pem       the node's certificate (CN = id), signed by the authority
    DIR/nodes/<id>/key.pem        its private key (mode 0600)
    DIR/nodes/<id>/zenoh.json5    its zenoh config, for `--zenoh-config` as it is (mode 0600: it
                                  carries the key, so that one file is all a boat needs)

Every listener and every connection is mutual TLS (`transport/link/protocols` is `["tls"]`, so no
other link is opened or accepted), and a link is closed when a certificate at either end expires
(`close_link_on_expiration`); every peer and router listens on exactly its endpoint, so zenoh
opens no default TCP listener; clients (the operator's tools and the view) listen on nothing. Each
node connects to the site's hubs (the router, unless told otherwise) and meets the other peers
through gossip. The whole folder is written in a temporary folder beside DIR and renamed into place,
so a failure leaves nothing half-written.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from formation_config.model import Formation
from swarm.site import rules
from swarm.wire import keys
from vessel.errors import InputError

if TYPE_CHECKING:  # the certificates' library is loaded by `write` alone (about 14 MB a process)
    from swarm.site import pki

DEFAULT_BASE_PORT = 7447
DEFAULT_HOST = "127.0.0.1"
SCOUTING_DELAY_MS = 50  # as swarm.runtime.session: without it, opens stall about 500 ms in a quarter of cases
_CLIENTS = (rules.OPERATOR, rules.VIEW)  # short-lived or many at once: they listen on nothing
_MODES = {rules.ROUTER: "router", rules.OPERATOR: "client", rules.VIEW: "client"}


@dataclass(frozen=True, slots=True)
class SiteNode:
    id: str
    kind: str
    mode: str
    endpoint: str | None  # tls/HOST:PORT it listens on; None for clients
    via: str | None = None  # with a router per boat: the boat's router, the one node this one connects to


BOAT_ROUTER = "-router"  # a boat's own router: "F1-router" for the boat "F1"


@dataclass(frozen=True, slots=True)
class Site:
    name: str
    fleet: str
    nodes: dict[str, SiteNode]
    hubs: tuple[str, ...]
    simulation: bool
    graph: dict[str, list[str]] = field(default_factory=dict)  # vessel -> its leaders
    leaders: tuple[str, ...] = ()
    folder: Path = Path(".")

    def config(self, node_id: str) -> Path:
        """The zenoh config of `node_id` (a one-sentence error if the site has no such identity)."""
        if node_id not in self.nodes:
            raise InputError(f"site '{self.folder}' has no identity '{node_id}'")
        return self.folder / "nodes" / node_id / "zenoh.json5"

    def on_one_machine(self) -> Site:
        """The site, refused in one sentence if it has a router per boat: one machine runs one router."""
        boats = sorted(n.id for n in self.nodes.values() if n.via is not None)
        if boats:
            raise InputError(f"site '{self.folder}' gives {', '.join(boats)} a router of its own on its boat: it is "
                             "for the boats, not one machine; make a site without --router-per-boat to run here")
        return self

    def host_port(self, node_id: str) -> tuple[str, int]:
        endpoint = self.nodes[node_id].endpoint
        if endpoint is None:
            raise InputError(f"'{node_id}' listens on nothing in site '{self.folder}'")
        return split_endpoint(endpoint, node_id)

    def check_formation(self, formation: Formation, need_world: bool = False) -> None:
        """Refuse a formation whose fleet or graph differs from the one the site's rules were made for."""
        where = f"site '{self.folder}'"
        if formation.fleet != self.fleet:
            raise InputError(f"{where} is for fleet '{self.fleet}', not '{formation.fleet}'")
        graph = {v.id: list(v.follow.leaders) for v in formation.vessels}
        leaders = tuple(leader.id for leader in formation.leaders)
        if graph != self.graph or set(leaders) != set(self.leaders):
            raise InputError(f"{where} was made for another graph of fleet '{self.fleet}' (its rules follow "
                             f"who follows whom): run 'swarm site init' again for this formation")
        if need_world and not self.simulation:
            raise InputError(f"{where} has no simulation identities: make it with 'swarm site init --simulation'")


def split_endpoint(endpoint: str, node_id: str) -> tuple[str, int]:
    """HOST and PORT of `tls/HOST:PORT`; a one-sentence error naming the node otherwise."""
    host, sep, port = endpoint.removeprefix("tls/").rpartition(":")
    if not endpoint.startswith("tls/") or not sep or not host or not port.isdigit() or "#" in endpoint \
            or "?" in endpoint or not 0 < int(port) < 65536:
        raise InputError(f"the endpoint of '{node_id}' must be tls/HOST:PORT (mutual TLS only), not '{endpoint}'")
    return host.strip("[]"), int(port)


def _identities(formation: Formation, simulation: bool) -> dict[str, str]:
    ids: dict[str, str] = dict(rules.SERVICE_IDS)
    if simulation:
        ids[rules.WORLD] = rules.WORLD
    for node_id, kind in [*((lead.id, rules.LEADER) for lead in formation.leaders),
                          *((v.id, rules.VESSEL) for v in formation.vessels)]:
        keys.check_chunk(node_id, "id")
        if node_id in ids:
            raise InputError(f"the id '{node_id}' of fleet '{formation.fleet}' is reserved for the site's "
                             f"{ids[node_id]} identity: rename it in the formation")
        ids[node_id] = kind
    return ids


def plan(formation: Formation, endpoints: dict[str, str] | None = None, hubs: tuple[str, ...] = (rules.ROUTER,),
         simulation: bool = False, base_port: int = DEFAULT_BASE_PORT, host: str = DEFAULT_HOST,
         name: str | None = None, router_per_boat: bool = False) -> Site:
    """Who is in the site of `formation`, and where each listens: `endpoints` (id -> tls/HOST:PORT)
    where given, else `tls/HOST:PORT` with ports counted up from `base_port`. `router_per_boat`:
    each vessel's endpoint is its own router's (`ID-router`), which connects to the hubs and to the
    other boats' routers; the vessel's node is a client of that router alone."""
    endpoints = dict(endpoints or {})
    ids = _identities(formation, simulation)
    for node_id in endpoints:
        if node_id not in ids:
            raise InputError(f"--endpoint names '{node_id}', which is not in the site (one of {', '.join(ids)})")
        if ids[node_id] in _CLIENTS:
            raise InputError(f"--endpoint names '{node_id}', a client that listens on nothing")
    nodes: dict[str, SiteNode] = {}
    port = base_port
    for node_id, kind in ids.items():
        endpoint = None
        if kind not in _CLIENTS:
            if node_id in endpoints:
                endpoint = endpoints[node_id]
            else:
                endpoint = f"tls/{host}:{port}"
                port += 1
            split_endpoint(endpoint, node_id)
        nodes[node_id] = SiteNode(node_id, kind, _MODES.get(kind, "peer"), endpoint)
    used: dict[str, str] = {}
    for node in nodes.values():
        if node.endpoint is not None:
            if node.endpoint in used:
                raise InputError(f"'{node.id}' and '{used[node.endpoint]}' both listen on {node.endpoint}")
            used[node.endpoint] = node.id
    for hub in hubs:
        if hub not in nodes or nodes[hub].endpoint is None:
            raise InputError(f"--hub '{hub}' is not a listening identity of the site")
    if router_per_boat:
        for vessel in formation.vessels:
            router = f"{vessel.id}{BOAT_ROUTER}"
            keys.check_chunk(router, "id")
            if router in nodes:
                raise InputError(f"the id '{router}' is taken: a router per boat names each boat's router so")
            nodes[router] = SiteNode(router, rules.ROUTER, "router", nodes[vessel.id].endpoint)
            nodes[vessel.id] = SiteNode(vessel.id, rules.VESSEL, "client", None, via=router)
    return Site(name or formation.fleet, formation.fleet, nodes, tuple(hubs), simulation,
                {v.id: list(v.follow.leaders) for v in formation.vessels},
                tuple(lead.id for lead in formation.leaders))


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def zenoh_config(site: Site, node: SiteNode, issued: pki.Issued, ca_pem: bytes,
                 acl: dict[str, Any]) -> dict[str, Any]:
    """The zenoh config of one node: its mode, mutual TLS with its key inline, the rules."""
    connect = connect_of(site, node)
    tls = {"root_ca_certificate_base64": _b64(ca_pem), "enable_mtls": True, "verify_name_on_connect": True,
           "close_link_on_expiration": True,  # a link ends when either end's certificate does
           "connect_private_key_base64": _b64(issued.key_pem), "connect_certificate_base64": _b64(issued.cert_pem)}
    if node.endpoint is not None:
        tls |= {"listen_private_key_base64": _b64(issued.key_pem), "listen_certificate_base64": _b64(issued.cert_pem)}
    return {"mode": node.mode,
            "listen": {"endpoints": [node.endpoint] if node.endpoint else []},
            "connect": {"endpoints": connect},
            "scouting": {"multicast": {"enabled": False}, "delay": SCOUTING_DELAY_MS},
            "transport": {"link": {"protocols": ["tls"], "tls": tls}},
            "access_control": acl}


def connect_of(site: Site, node: SiteNode) -> list[str]:
    """Where `node` connects: its boat's router alone (a router per boat); a boat's router to the
    hubs and to the other boats' routers; any other node to the hubs."""
    if node.via is not None:
        return [site.nodes[node.via].endpoint or ""]
    hubs = [site.nodes[h].endpoint or "" for h in site.hubs if h != node.id]
    if node.id.endswith(BOAT_ROUTER) and node.kind == rules.ROUTER:
        hubs += [n.endpoint or "" for n in site.nodes.values()
                 if n.id != node.id and n.id.endswith(BOAT_ROUTER) and n.kind == rules.ROUTER]
    return hubs


def _put(path: Path, data: bytes, mode: int) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
    with os.fdopen(fd, "wb") as out:
        out.write(data)
    os.chmod(path, mode)  # whatever the umask


def _manifest(site: Site) -> dict[str, Any]:
    return {"site": site.name, "fleet": site.fleet, "simulation": site.simulation, "hubs": list(site.hubs),
            "nodes": {n.id: {"kind": n.kind, "mode": n.mode, "endpoint": n.endpoint,
                             **({"via": n.via} if n.via else {})} for n in site.nodes.values()},
            "graph": site.graph, "leaders": list(site.leaders)}


def write(site: Site, formation: Formation, out: Path, days: float = 365) -> Site:
    """Make the authority, every node's key, certificate and config, all under `out` (which must
    not exist yet, or be empty); returns the site as loaded from there."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"'{out}' already exists and is not an empty folder: a site is made once, in a new folder")
    if not out.parent.is_dir():
        raise InputError(f"cannot write the site to '{out}': the folder '{out.parent}' does not exist")
    acl = rules.access_control(formation, {n.id: n.kind for n in site.nodes.values()}, site.simulation)
    from swarm.site import pki

    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        authority = pki.make_authority(site.name, pki.authority_days(days))
        (tmp / "ca").mkdir()
        _put(tmp / "ca" / "ca.pem", authority.cert_pem, 0o644)
        _put(tmp / "ca" / "ca.key", authority.key_pem, 0o600)
        for node in site.nodes.values():
            hosts = [split_endpoint(node.endpoint, node.id)[0]] if node.endpoint else []
            issued = pki.issue(authority, node.id, hosts, site.name, days)
            folder = tmp / "nodes" / node.id
            folder.mkdir(parents=True, mode=0o700)
            _put(folder / "cert.pem", issued.cert_pem, 0o644)
            _put(folder / "key.pem", issued.key_pem, 0o600)
            text = (f"// zenoh config of '{node.id}' ({node.kind}) in site '{site.name}', from 'swarm site init'.\n"
                    f"// It holds this node's private key: keep it mode 0600 and on this node only.\n"
                    + json.dumps(zenoh_config(site, node, issued, authority.cert_pem, acl), indent=2) + "\n")
            _put(folder / "zenoh.json5", text.encode("utf-8"), 0o600)
        _put(tmp / "site.json", (json.dumps(_manifest(site), indent=2) + "\n").encode("utf-8"), 0o644)
        if out.exists():
            out.rmdir()
        os.replace(tmp, out)
    except OSError as exc:
        raise InputError(f"cannot write the site to '{out}': {exc.strerror or exc}") from exc
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return load(out)


def load(folder: str | Path) -> Site:
    """The site in `folder` (a one-sentence error if it is not one)."""
    folder = Path(folder)
    manifest = folder / "site.json"
    if not manifest.is_file():
        raise InputError(f"'{folder}' is not a site (no site.json): make one with 'swarm site init'")
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
        nodes = {node_id: SiteNode(node_id, str(n["kind"]), str(n["mode"]), n["endpoint"], n.get("via"))
                 for node_id, n in data["nodes"].items()}
        site = Site(str(data["site"]), str(data["fleet"]), nodes, tuple(data["hubs"]), bool(data["simulation"]),
                    {k: list(v) for k, v in data["graph"].items()}, tuple(data["leaders"]), folder)
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"'{manifest}' cannot be read as a site: {exc}") from exc
    for node_id in nodes:
        if not site.config(node_id).is_file():
            raise InputError(f"site '{folder}' lacks the zenoh config of '{node_id}' ({site.config(node_id)})")
    return site
