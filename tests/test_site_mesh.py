"""A site's rules on a live mesh (loopback, in-process sessions, each with its own site config).

Each test first shows the allowed path working on the same links (a positive control), so that
what does not arrive was refused by a rule and not lost on the way."""

from __future__ import annotations

import threading

import zenoh

from swarm.wire import keys
from tests.site_helpers import make_site, sessions, tls_config
from tests.zenoh_helpers import wait_until

FLEET = "wedge-7"


def _zids(ids: list[zenoh.ZenohId]) -> set[str]:
    return {str(z) for z in ids}


def test_only_certificates_of_the_site_authority_connect(tmp_path):
    site = make_site(tmp_path / "site")
    other = make_site(tmp_path / "other")  # the same ids, another authority
    router_ep = site.nodes["router"].endpoint
    ca = site.folder / "ca" / "ca.pem"
    with sessions() as s:
        router = s.open(site.config("router"))
        member = s.open(site.config("F1"), listen=(), connect=(router_ep,))
        assert wait_until(lambda: str(router.info.zid()) in _zids(member.info.routers_zid()), 10.0)
        no_cert = s.open(tls_config(tmp_path / "no-cert.json5", ca, None, None, [router_ep]))
        foreign = s.open(tls_config(tmp_path / "foreign.json5", ca, other.folder / "nodes" / "F1" / "key.pem",
                                    other.folder / "nodes" / "F1" / "cert.pem", [router_ep]))
        outsiders = {str(no_cert.info.zid()), str(foreign.info.zid())}
        # Both keep retrying in the background; give them many times what the member needed.
        assert not wait_until(lambda: bool(outsiders & _zids(router.info.peers_zid())), 2.0)
        assert not no_cert.info.routers_zid() and not foreign.info.routers_zid()
        assert str(member.info.zid()) in _zids(router.info.peers_zid())


def test_f1_cannot_put_l1_state_directly_or_through_the_router(tmp_path):
    site = make_site(tmp_path / "site")
    with sessions() as s:
        s.open(site.config("router"))
        l1 = s.open(site.config("L1"))
        f2 = s.open(site.config("F2"))  # follows L1 and F1
        got: list[tuple[str, bytes]] = []
        lock = threading.Lock()

        def on_state(sample: zenoh.Sample) -> None:
            with lock:
                got.append((str(keys.id_from_key(str(sample.key_expr))), sample.payload.to_bytes()))

        for leader in ("L1", "F1"):
            f2.declare_subscriber(keys.state(FLEET, leader), on_state)
        real = l1.declare_publisher(keys.state(FLEET, "L1"))
        assert wait_until(lambda: real.matching_status.matching, 10.0)
        real.put(b"real L1")
        assert wait_until(lambda: ("L1", b"real L1") in got, 5.0)
        # A client, so that it has no link but the router's (a peer would meet F2 by gossip and link to it).
        routed = s.open(site.config("F1"), mode="client", listen=(), connect=(site.nodes["router"].endpoint,))
        direct = s.open(site.config("F1"), listen=(), connect=(site.nodes["F2"].endpoint,))
        assert wait_until(lambda: str(f2.info.zid()) in _zids(direct.info.peers_zid()), 10.0)
        for name, forger in (("routed", routed), ("direct", direct)):
            own = forger.declare_publisher(keys.state(FLEET, "F1"))
            assert wait_until(lambda own=own: own.matching_status.matching, 10.0)
            for _ in range(10):
                forger.put(keys.state(FLEET, "L1"), f"forged {name}".encode())
            forger.put(keys.state(FLEET, "F1"), f"marker {name}".encode())  # after them, same link: F1 may put this
            assert wait_until(lambda name=name: ("F1", f"marker {name}".encode()) in got, 5.0), name
        assert not routed.info.peers_zid()  # the routed one had no link but the router's
        with lock:
            assert [p for who, p in got if who == "L1"] == [b"real L1"], got


def test_only_the_operator_can_command(tmp_path):
    site = make_site(tmp_path / "site")
    asked: list[bytes] = []
    with sessions() as s:
        s.open(site.config("router"))
        f1 = s.open(site.config("F1"))

        def on_query(query: zenoh.Query) -> None:
            asked.append(query.payload.to_bytes() if query.payload is not None else b"")
            query.reply(keys.cmd(FLEET, "F1"), b"ack")

        f1.declare_queryable(keys.cmd(FLEET, "F1"), on_query)
        operator = s.open(site.config("operator"))

        def ask(session: zenoh.Session, key: str, who: str) -> list[bytes]:
            return [r.ok.payload.to_bytes() for r in session.get(key, payload=who.encode(), timeout=1.0)
                    if r.ok is not None]

        assert wait_until(lambda: ask(operator, keys.cmd(FLEET, "F1"), "operator") == [b"ack"], 10.0)
        assert ask(operator, keys.all_cmds(FLEET), "operator wildcard") == [b"ack"]
        intruders = {"supervisor": s.open(site.config("supervisor"), listen=()),
                     "view": s.open(site.config("view")),
                     "L1 direct": s.open(site.config("L1"), listen=(), connect=(site.nodes["F1"].endpoint,)),
                     "F2 direct": s.open(site.config("F2"), listen=(), connect=(site.nodes["F1"].endpoint,))}
        for direct in ("L1 direct", "F2 direct"):  # a leader's and a vessel's identity, peer to peer
            assert wait_until(lambda d=direct: str(f1.info.zid()) in _zids(intruders[d].info.peers_zid()), 10.0)
        for who, session in intruders.items():
            assert ask(session, keys.cmd(FLEET, "F1"), who) == [], who
            assert ask(session, keys.all_cmds(FLEET), who) == [], who
        assert set(asked) == {b"operator", b"operator wildcard"}, asked


def test_only_the_supervisor_answers_the_formation_query(tmp_path):
    site = make_site(tmp_path / "site")
    with sessions() as s:
        router = s.open(site.config("router"))
        joiner = s.open(site.config("F2"))
        # Every link is a TLS handshake that a loaded machine may retry (with a back-off): the tokens
        # below travel on them, so each is waited for first.
        assert wait_until(lambda: str(router.info.zid()) in _zids(joiner.info.routers_zid()), 60.0)
        impostors = {"L1": s.open(site.config("L1"), mode="client", listen=()),  # through the router only
                     "F1": s.open(site.config("F1"), listen=(), connect=(site.nodes["F2"].endpoint,))}  # direct
        # Both links up before anything is declared on them: L1's to the router, F1's straight to F2.
        assert wait_until(lambda: str(router.info.zid()) in _zids(impostors["L1"].info.routers_zid()), 60.0)
        assert wait_until(lambda: str(impostors["F1"].info.zid()) in _zids(joiner.info.peers_zid()), 60.0)
        seen: set[str] = set()
        joiner.liveliness().declare_subscriber(keys.all_alive(FLEET), lambda x: seen.add(str(x.key_expr)),
                                               history=True)
        for node_id, session in impostors.items():
            session.declare_queryable(keys.formation(FLEET), lambda q, n=node_id: q.reply(
                keys.formation(FLEET), f"forged by {n}".encode()))
            session.liveliness().declare_token(keys.alive(FLEET, node_id))  # after the queryable, same link
        assert wait_until(lambda: {keys.alive(FLEET, "L1"), keys.alive(FLEET, "F1")} <= seen, 30.0), seen

        def ask() -> list[bytes]:
            return [r.ok.payload.to_bytes() for r in joiner.get(keys.formation(FLEET), timeout=1.0)
                    if r.ok is not None]

        assert ask() == []
        supervisor = s.open(site.config("supervisor"))
        supervisor.declare_queryable(keys.formation(FLEET), lambda q: q.reply(keys.formation(FLEET), b"real"))
        assert wait_until(lambda: ask() == [b"real"], 10.0)
