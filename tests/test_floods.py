"""Floods and forgeries that must not take a node's tick (`swarm.core.flood`, `swarm.core.advice`).

The node core through the loopback bus, on the tests' own clock: what is dropped before decoding,
what is decoded, and that the follower flies on. The same flood through zenoh, between processes,
is `tests/test_floods_zenoh.py`; its rates are figures of `bench/bench_flood.py`, not verdicts.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import pytest

from formation_config.instant import body_state
from swarm.core.flood import BURST_S, OTHER_RATE_X, StateGate, stream_head
from swarm.wire import codec, keys
from tests.test_safety import PERIOD, _f1_in_steady_formation


def _f1_flying() -> tuple[Any, list[float], Any, Any, int]:
    """F1 of the base formation started on its slot, its leaders present and sending, ticked until
    it is in formation; the next tick's number."""
    f, clock, bus, core = _f1_in_steady_formation()
    for leader in f.leaders:
        bus.set_alive(leader.id, True)
    bus.command(codec.encode(codec.CommandMessage("start", "F1", 0.0)))
    for k in range(1, 3000):
        clock[0] = k * PERIOD
        for leader in f.leaders:
            bus.deliver_state(leader.id, codec.encode(codec.VesselState(
                leader.id, k, clock[0], *body_state(leader.trajectory, clock[0]), epoch=1)))
        report = core.tick()
        core.hardware.advance(PERIOD)
        if report.mode.value == "formation":
            return f, clock, bus, core, k + 1
    raise AssertionError("F1 never entered formation")


def test_the_head_of_a_state_is_read_without_decoding_it() -> None:
    from vessel.model.dynamics import BodyAcceleration, HullState

    for epoch, seq in ((0, 0), (5, 127), (2**53 - 1, 2**40), (300, 70000)):
        state = codec.VesselState("L1", seq, 12.5, HullState(0, 0, 0, 0, 0, 0), BodyAcceleration(0, 0, 0),
                                  "formation", 0, None, epoch)
        payload = codec.encode(state)
        head = stream_head(payload)
        assert head is not None and head[1:] == (seq, 12.5)
        assert payload.startswith(head[0]) and len(head[0]) < 20
    assert stream_head(b"\xc1") is None and stream_head(codec.encode(codec.Clock(3, 1.0))) is None


def test_a_flood_on_a_leaders_key_is_dropped_before_decoding_and_the_follower_flies_on(monkeypatch: Any) -> None:
    """Ten seconds of 1000 payloads a tick (20,000 a second) on L1's state key beside its real
    states: replays of its own states, a stream under another epoch, garbage. The replays are
    dropped as late without decoding, the rest beyond the key's budget for what is not the followed
    stream; F1 takes every real state on its tick, stays in formation, and is told of the flood."""
    decoded = {"n": 0}
    real_decode = codec.decode

    def counting(payload: bytes, expect: str | None = None, key_id: str | None = None) -> codec.Message:
        decoded["n"] += expect == "S"
        return real_decode(payload, expect, key_id)

    f, clock, bus, core, k0 = _f1_flying()
    monkeypatch.setattr(codec, "decode", counting)
    lead = {x.id: x for x in f.leaders}
    modes = []
    sent: list[bytes] = []
    ticks = 200
    for k in range(k0, k0 + ticks):
        clock[0] = k * PERIOD
        for leader_id, leader in lead.items():
            real = codec.VesselState(leader_id, k, clock[0], *body_state(leader.trajectory, clock[0]), epoch=1)
            bus.deliver_state(leader_id, codec.encode(real))
            if leader_id == "L1":
                sent.append(codec.encode(real))
        forged = codec.VesselState("L1", k, clock[0], *body_state(lead["L1"].trajectory, clock[0] + 5.0), epoch=99)
        for j in range(1000):
            clock[0] = k * PERIOD + j * 1e-6
            kind = j % 3
            payload = sent[max(0, len(sent) - 2 - j % 20)] if kind == 0 else (
                codec.encode(replace(forged, seq=k * 1000 + j)) if kind == 1 else b"\x93\x01\x02")
            bus.deliver_state("L1", payload)
        report = core.tick()
        core.hardware.advance(PERIOD)
        assert core.slots["L1"].state is not None and core.slots["L1"].state.seq == k  # every real one, on its tick
        modes.append(report.mode.value)
    core.shutdown()
    assert set(modes) == {"formation"} and core.last is not None and core.last.tracking is not None
    assert math.hypot(*(a - b for a, b in zip(core.last.tracking.y, core.last.tracking.y_d, strict=True))) < 0.1
    other = OTHER_RATE_X / PERIOD * (ticks * PERIOD + BURST_S)  # the budget for what is not L1's stream
    assert decoded["n"] <= 2 * ticks + other + 1, decoded  # the real states of both leaders, and that budget
    alerts = [codec.decode(p, "A") for p in bus.alerts]
    flood = [a.text for a in alerts if a.code == "input.flood"]
    assert flood and all(keys.state(f.fleet, "L1") in text for text in flood), flood
    assert core.slots["L1"].gate.anchor is not None and core.slots["L1"].gate.anchor.epoch == 1


def test_a_stream_gate_drops_late_copies_and_counts_far_ahead_ones_as_foreign() -> None:
    from vessel.model.dynamics import BodyAcceleration, HullState

    gate = StateGate(PERIOD)
    still = (HullState(0, 0, 0, 0, 0, 0), BodyAcceleration(0, 0, 0))

    def state(seq: int, t: float, epoch: int = 1) -> bytes:
        return codec.encode(codec.VesselState("L1", seq, t, *still, "formation", 0, None, epoch))

    assert gate.admit(state(1, 0.0), 0.0) == ""  # nothing followed yet: within the other budget
    gate.accepted(state(10, 0.5), 10, 0.5, 0.5)
    assert gate.admit(state(9, 0.45), 0.5) == "late" and gate.admit(state(10, 0.5), 0.5) == "foreign"
    assert gate.admit(state(9, 0.7), 0.5) == "foreign"  # older in number, newer in time: not merely late
    assert gate.admit(state(10 + 65, 0.55), 0.5) == "foreign"  # further ahead than the time allows
    assert gate.admit(state(11, 0.55), 0.55) == ""
    assert gate.admit(state(11, 0.55, epoch=2), 0.55) == ""  # another epoch: the other budget


def test_forged_advisories_are_refused_by_the_nodes_own_view_and_told() -> None:
    """570 advisories for F1, without a site: to keep clear of L1 (a virtual leader), of itself, of a
    boat 40 m off; F1 stays in formation, and `input.rejected` names the traffic key. One that its
    own view bears out (a boat 1 m ahead on its track) is taken."""
    from swarm.wire.messages import Advisory
    from vessel.model.dynamics import HullState

    f, clock, bus, core, k0 = _f1_flying()
    lead = {x.id: x for x in f.leaders}
    modes = []
    for k in range(k0, k0 + 60):
        clock[0] = k * PERIOD
        for leader_id, leader in lead.items():
            bus.deliver_state(leader_id, codec.encode(codec.VesselState(
                leader_id, k, clock[0], *body_state(leader.trajectory, clock[0]), epoch=1)))
        if k == k0 + 20:
            far = HullState(core.hardware.read().state.x + 40.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # type: ignore[attr-defined]
            forged = [Advisory("F1", who, clock[0], far, 0.1, 1.0) for who in ("L1", "F1", "F1b")] * 190
            bus.advise(codec.encode(codec.Traffic(None, clock[0], tuple(forged))))
        modes.append(core.tick().mode.value)
        core.hardware.advance(PERIOD)
    assert set(modes[-30:]) == {"formation"}, modes
    told = [a.text for a in (codec.decode(p, "A") for p in bus.alerts) if a.code == "input.rejected"]
    assert len(told) == 1 and keys.traffic(f.fleet) in told[0] and told[0].startswith("570 payload(s)"), told
    core.shutdown()


@pytest.mark.parametrize("ahead_m", [1.0])
def test_an_advisory_the_nodes_own_view_bears_out_is_taken(ahead_m: float) -> None:
    from formation_config.fileformat import formation_from_mapping
    from swarm.core.advice import implausible
    from swarm.wire.messages import Advisory
    from tests.formations import base
    from vessel.model.dynamics import HullState

    doc = base()
    doc["vessels"].append({"id": "F2", "follow": {"scheme": "l-psi", "leader": "L2", "l_m": 6.0, "psi_deg": 180.0}})
    f = formation_from_mapping(doc, "two.toml")
    own = HullState(0.0, 0.0, 0.0, 0.5, 0.0, 0.0)
    vessels = frozenset(v.id for v in f.vessels)
    near = Advisory("F1", "F2", 10.0, HullState(ahead_m, 0.0, 0.0, 0.0, 0.0, 0.0), 0.5, 1.0)
    assert implausible(near, own, 10.0, "F1", vessels, 1.6) == ""
    far = replace(near, state=HullState(0.0, 40.0, 0.0, 0.0, 0.0, 0.0))
    assert "40.0 m off at its closest" in implausible(far, own, 10.0, "F1", vessels, 1.6)
    assert "no other vessel" in implausible(replace(near, stand_on="L1"), own, 10.0, "F1", vessels, 1.6)
    assert math.isfinite(near.cpa_m)


def big_fleet_text(count: int, fleet: str = "test") -> str:
    """A formation file of `count` vessels in a column behind L1 (and L2, as the base formation)."""
    text = (f'fleet = "{fleet}"\nrate_hz = 20.0\n'
            '[[leaders]]\nid = "L1"\ntrajectory = "line"\nspeed_mps = 0.5\nstart = { x_m = 3.5, y_m = -0.75 }\n'
            '[[leaders]]\nid = "L2"\ntrajectory = "line"\nspeed_mps = 0.5\nstart = { x_m = 3.5, y_m = 0.75 }\n')
    for k in range(1, count + 1):
        leader = "L1" if k == 1 else f"F{k - 1}"
        text += (f'[[vessels]]\nid = "F{k}"\n'
                 f'follow = {{ scheme = "l-psi", leader = "{leader}", l_m = 3.0, psi_deg = 180.0 }}\n')
    return text


def test_a_huge_announcement_is_judged_off_the_tick_and_refused_by_the_vessel_limit(monkeypatch: Any) -> None:
    """A forged announcement of 600 vessels (about 60 KB, as one put could carry without a site): the
    checker's thread judges it, never the tick; the file format's limit refuses it before any of its
    vessels is read; the node says so once, and flies on."""
    import threading

    from formation_config.fileformat import MAX_VESSELS
    from swarm.core.relation import LiveRelation

    judged_on: list[str] = []
    judge = LiveRelation.judge

    def recording(self: LiveRelation, msg: codec.FormationMessage) -> Any:
        judged_on.append(threading.current_thread().name)
        return judge(self, msg)

    monkeypatch.setattr(LiveRelation, "judge", recording)
    f, clock, bus, core, k0 = _f1_flying()
    text = big_fleet_text(600)
    assert len(text.encode()) < codec.MAX_PAYLOAD
    bus.announce(codec.encode(codec.FormationMessage("test", text, 1, 100.0)))
    assert core.announcements.wait_idle(30.0)
    for k in range(k0, k0 + 3):
        clock[0] = k * PERIOD
        for leader in f.leaders:
            bus.deliver_state(leader.id, codec.encode(codec.VesselState(
                leader.id, k, clock[0], *body_state(leader.trajectory, clock[0]), epoch=1)))
        assert core.tick().mode.value == "formation"
    assert judged_on and threading.main_thread().name not in judged_on, judged_on
    said = [a.text for a in (codec.decode(p, "A") for p in bus.alerts) if a.code == "formation.version"]
    assert len(said) == 1 and f"has 600 entries: a formation has at most {MAX_VESSELS} vessels" in said[0], said
    assert not core.relation.live.pending
    core.shutdown()


def test_a_worker_does_its_items_in_turn_and_keeps_at_most_its_bound() -> None:
    """The worker behind announcements and apply requests: while one item is being done, `kept` wait;
    past them the oldest is pushed out ("oldest") or the new one refused ("newest"), and told."""
    import threading

    from swarm.core.worker import Worker

    for drop, dropped, done in (("oldest", [1, 2], [0, 3, 4]), ("newest", [3, 4], [0, 1, 2])):
        started, release = threading.Event(), threading.Event()
        seen: list[int] = []

        def do(item: int, seen: list[int] = seen, started: threading.Event = started,
               release: threading.Event = release) -> None:
            started.set()
            assert release.wait(10.0)
            seen.append(item)

        worker: Worker[int] = Worker("test", do, 2, drop=drop)  # type: ignore[arg-type]
        assert worker.offer(0) is None and started.wait(10.0)  # 0 is being done: the queue is empty
        out = [worker.offer(k) for k in (1, 2, 3, 4)]
        assert [x for x in out if x is not None] == dropped, drop
        release.set()
        assert worker.wait_idle(10.0)
        assert seen == done, drop
        worker.close()
