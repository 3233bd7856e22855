"""Versions of a running formation on Zenoh, in real time: `swarm formation apply` through the
supervisor (accepted and switched by the node at the announced time, or refused with nothing
changed), and a chain that repairs itself when a boat's process goes away."""

from __future__ import annotations

import json

from formation_config.fileformat import formation_from_mapping
from formation_config.model import LPsi
from swarm.cli import main
from swarm.roles.leader import LeaderNode
from swarm.roles.supervisor import Supervisor
from swarm.wire import codec, keys
from tests.test_swarm_nodes import CHAIN, Running, node
from tests.zenoh_helpers import hub, wait_until

ONE = ('fleet = "chain"\nrate_hz = 20.0\nrepair_delay_s = 0.5\n[[leaders]]\nid = "L1"\ntrajectory = "line"\n'
       'speed_mps = 0.5\nstart = { x_m = 0.0, y_m = 0.0, heading_deg = 0.0 }\n[[vessels]]\nid = "F1"\n'
       'follow = { scheme = "l-psi", leader = "L1", l_m = 3.0, psi_deg = 180.0 }\n')


def test_an_applied_version_is_announced_and_switched_or_refused(tmp_path, capsys):
    formation = formation_from_mapping({**CHAIN, "vessels": CHAIN["vessels"][:1]}, "one.toml")
    farther = tmp_path / "farther.toml"
    farther.write_text(ONE.replace("l_m = 3.0", "l_m = 4.0"))
    faster = tmp_path / "faster.toml"
    faster.write_text(ONE.replace("speed_mps = 0.5", "speed_mps = 0.6"))
    alerts: list[codec.Alert] = []
    with hub() as h:
        run = Running()
        try:
            sup = Supervisor(h.open(), formation, ONE)
            run.add(sup)
            f1 = node(h.open(), formation, "F1")
            run.add(f1)
            h.open().declare_subscriber(keys.all_alerts("chain"), lambda s: alerts.append(
                codec.decode(s.payload.to_bytes(), "A")))  # type: ignore[arg-type]
            link = ["--connect", h.endpoint]
            assert wait_until(lambda: f1.last is not None, 5.0)
            # Refused by the supervisor (the leaders cannot change in flight): exit 1, nothing changes.
            assert main(["formation", "apply", str(faster), "--fleet", "chain", *link]) == 1
            assert "refused: version 1 refused" in capsys.readouterr().out
            assert sup.versions.live.version == 0
            # Accepted: announced for two seconds later, the node switches then to l = 4 m.
            assert main(["formation", "apply", str(farther), "--fleet", "chain", "--json", *link]) == 0
            answer = json.loads(capsys.readouterr().out)
            assert answer["accepted"] and answer["version"] == 1
            assert wait_until(lambda: f1.relation.version == 1, 5.0)
            assert wait_until(lambda: sup.status()["version"] == 1, 5.0)  # what `swarm status` shows
            follow = f1.vessel.follow
            assert isinstance(follow, LPsi) and follow.l_m == 4.0
            assert f1.controller.context.spec.targets[0] == 4.0  # the controllers fly the new relation
            assert wait_until(lambda: any(a.code == "formation.version" and a.id == "F1" for a in alerts), 5.0)
            assert any(a.code == "formation.refused" and a.id == "supervisor" for a in alerts)
            # A file that fails its own check is not sent at all.
            bad = tmp_path / "bad.toml"
            bad.write_text(ONE.replace("l_m = 3.0", "l_m = -3.0"))
            assert main(["formation", "apply", str(bad), "--fleet", "chain", *link]) != 0
            assert main(["formation", "apply", str(farther), "--fleet", "other", *link]) != 0
            assert "not 'other'" in capsys.readouterr().err
        finally:
            run.close()


def test_the_supervisor_says_checking_at_once_and_checks_off_zenohs_thread():
    """An apply request is answered "checking" at once; while its check runs (held here) the
    supervisor's other queries are answered; the verdict follows on the same query."""
    import threading

    import zenoh

    from swarm.core.versions import apply_request
    from swarm.runtime.session import wait_for_tokens

    formation = formation_from_mapping({**CHAIN, "vessels": CHAIN["vessels"][:1]}, "one.toml")
    release = threading.Event()
    with hub() as h:
        run = Running()
        try:
            sup = Supervisor(h.open(), formation, ONE)
            check = sup.checker.answer

            def held(payload: bytes) -> bytes:
                assert release.wait(20.0)
                return check(payload)

            sup.checker.answer = held
            run.add(sup)
            client = h.open()
            assert wait_for_tokens(client, [keys.alive("chain", keys.SUPERVISOR_ID)], threading.Event(), 10.0)
            replies: list[dict] = []

            def ask() -> None:
                for reply in client.get(keys.formation_apply("chain"), payload=apply_request(
                        ONE.replace("l_m = 3.0", "l_m = 4.0")), consolidation=zenoh.ConsolidationMode.NONE,
                        timeout=30.0):
                    if reply.ok is not None:
                        replies.append(json.loads(reply.ok.payload.to_bytes()))

            asker = threading.Thread(target=ask)
            asker.start()
            assert wait_until(lambda: replies == [{"checking": True}], 10.0)
            status = [json.loads(r.ok.payload.to_bytes()) for r in client.get(keys.status("chain"), timeout=10.0)
                      if r.ok is not None]
            assert status and status[0]["version"] == 0  # zenoh's thread is free while the check is held
            release.set()
            asker.join(20.0)
            assert not asker.is_alive()
            assert len(replies) == 2 and replies[1]["accepted"] and replies[1]["version"] == 1
        finally:
            release.set()
            run.close()


def test_a_chain_closes_ranks_when_a_boat_is_gone_without_a_supervisor():
    """L1 -> F1 -> F2 -> F3; F2's node stops (its token goes). After the formation's repair delay
    F3 follows F1 at its old slot (l-psi, 8 m astern of F1's CG) and subscribes to F1's state only; F1 is untouched."""
    formation = formation_from_mapping({**CHAIN, "repair_delay_s": 0.5}, "chain.toml")
    with hub() as h:
        run = Running()
        try:
            run.add(LeaderNode(h.open(), formation, "L1"))
            f1, f2, f3 = (node(h.open(), formation, x) for x in ("F1", "F2", "F3"))
            for n in (f1, f2, f3):
                run.add(n)
            assert wait_until(lambda: f3.last is not None and not f3.active[0].stale, 10.0)
            f2.zenoh_bus.close()  # the boat's computer is gone: no states, no token
            # The node takes the version, then its vessel, in one tick: another thread may look between.
            assert wait_until(lambda: f3.relation.version == 1 and f3.vessel.follow.leaders == ("F1",), 10.0)
            follow = f3.vessel.follow
            # Its slot kept: 3 m behind F2's CG, which sat d = 2 m behind F2's point, 3 m behind F1's CG.
            assert follow.leaders == ("F1",) and isinstance(follow, LPsi) and abs(follow.l_m - 8.0) < 1e-9
            # (the node switches its relation, then its subscriptions, in one tick: another thread may look between)
            assert wait_until(lambda: f3.subscribed_keys == [keys.state("chain", "F1")], 5.0), f3.subscribed_keys
            assert wait_until(lambda: f1.relation.version == 1 and f1.vessel.follow.leaders == ("L1",)
                              and f1.subscribed_keys == [keys.state("chain", "L1")], 5.0)  # F1 repaired its copy too
        finally:
            run.close()


def test_the_live_view_draws_the_links_of_each_new_version():
    """The picture (`swarm view`, recordings) takes a repaired version from its message: the file and
    the changes that made it, replayed by the same rule."""
    from swarm.observe.bridge import Bridge

    text = ('fleet = "chain"\nrate_hz = 20.0\n[[leaders]]\nid = "L1"\ntrajectory = "line"\nspeed_mps = 0.5\n'
            'start = { x_m = 0.0, y_m = 0.0, heading_deg = 0.0 }\n' + "".join(
                f'[[vessels]]\nid = "F{k}"\nfollow = {{ scheme = "l-psi", leader = "{lead}", l_m = 3.0, '
                'psi_deg = 180.0 }\n' for k, lead in ((1, "L1"), (2, "F1"), (3, "F2"))))
    bridge = Bridge("chain", lockstep=False)
    bridge.accept(keys.formation("chain"), codec.FormationMessage("chain", text))
    assert bridge.picture is not None and bridge.picture.vessels["F3"].follow.leaders == ("F2",)
    bridge.accept(keys.formation("chain"), codec.FormationMessage("chain", text, 1, 0.0, (("lost", "F2"),)))
    assert bridge.version == 1 and bridge.picture.vessels["F3"].follow.leaders == ("F1",)
    bridge.accept(keys.formation("chain"), codec.FormationMessage("chain", text, 1, 0.0, ()))  # not newer
    assert bridge.picture.vessels["F3"].follow.leaders == ("F1",)


def test_the_switch_time_reads_as_a_clock_time_and_a_simulated_one_as_it_is():
    from swarm.commands.apply import _when

    assert _when(1798156480.81, now=1798156478.81) == "at 23:54:40.8 UTC (in 2.0 s)"
    assert _when(42.5) == "at t = 42.50 s (simulated)"
