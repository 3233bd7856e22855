"""A node's own look-out (`swarm.core.neighbours`): the traffic rule without a supervisor.

The rule itself is tested in tests/test_traffic.py; here it is what a node makes of the fleet's
telemetry and presence: a boat on a collision course, a boat's hull carried on to now, a stale
one left out, a lost boat's hull kept clear of until the operator clears it, undecodable telemetry
told. The last test flies a node through the loopback bus with no supervisor anywhere.
"""

from __future__ import annotations

import math
from typing import Any

import pytest

from formation_config.model import Formation
from swarm.wire import keys
from tests.formations import base, formation


def two_boats() -> Formation:
    doc: dict[str, Any] = base()
    doc["vessels"].append({"id": "F2", "follow": {"scheme": "l-psi", "leader": "L2", "l_m": 6.0, "psi_deg": 180.0}})
    return formation(doc)


def telemetry_of(vessel_id: str, t: float, cg: tuple[float, ...] | None, mode: str = "formation",
                 w_hat: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> bytes:
    from swarm.wire import codec

    nan2 = (math.nan, math.nan)
    return codec.encode(codec.Telemetry(vessel_id, 7, t, mode, "", 0.0, 0.0, nan2, nan2, nan2, nan2, math.nan, 0, 0,
                                        {}, w_hat, math.nan, cg))  # type: ignore[arg-type]


def test_a_boat_on_a_collision_course_is_named_from_its_telemetry_carried_on_to_now() -> None:
    """F2 in formation 3 m ahead of F1, coming at it at 0.5 m/s; F1 manoeuvring (init) gives way,
    named by its look-out, with F2's hull carried 0.1 s on; a telemetry older than STALE_S is none."""
    from swarm.core.neighbours import LOOK_OUT, STALE_S, Neighbours
    from swarm.core.traffic import TrafficBook
    from vessel.model.dynamics import HullState

    look = Neighbours(two_boats(), "F1")
    look.on_telemetry("F2", telemetry_of("F2", 10.0, (3.0, 0.0, math.pi, 0.5, 0.0, 0.0)))
    own = HullState(0.0, 0.0, 0.0, 0.5, 0.0, 0.0)
    book = TrafficBook()
    (advisory,) = look.look(10.1, own, "init", None, book)
    assert (advisory.give_way, advisory.stand_on, advisory.by, advisory.conflict) == ("F1", "F2", LOOK_OUT, True)
    assert (advisory.state.x, advisory.state.y) == pytest.approx((3.0 - 0.05, 0.0), abs=1e-12)
    assert advisory.cpa_m == pytest.approx(0.0, abs=1e-9) and advisory.cpa_in_s == pytest.approx(2.95, abs=1e-9)
    (keep,) = book.current(10.1)
    assert keep.name == "F2" and keep.by == LOOK_OUT
    # F1 flying its slot too: the pair's depths decide, and F2 (the later in the file) gives way, not F1.
    assert look.look(10.2, own, "formation", None, TrafficBook()) == []
    assert look.look(10.0 + STALE_S + 0.01, own, "init", None, TrafficBook()) == []  # too old to place F2


def test_a_lost_boat_stays_a_hull_until_heard_again_or_cleared() -> None:
    """F2 heard 2.5 m ahead of F1, then its presence goes: F1, even in formation, keeps clear of its
    hull with the room of its doubt; cleared by the operator it is none; heard again it is a boat."""
    from swarm.core.neighbours import Neighbours
    from swarm.core.traffic import TrafficBook
    from vessel.model.dynamics import HullState

    f = two_boats()
    look = Neighbours(f, "F1")
    own = HullState(0.0, 0.0, 0.0, 0.5, 0.0, 0.0)
    look.on_alive("F2", True)
    look.on_telemetry("F2", telemetry_of("F2", 10.0, (2.5, 0.0, 0.0, 0.0, 0.0, 0.0), w_hat=(0.0, 1.0, 0.0)))
    assert look.look(10.0, own, "formation", None, TrafficBook()) == []  # two slots flying: F2 would give way
    assert look.clear("F2") == "F2 is no lost hull here"
    look.on_alive("F2", False)
    (advisory,) = look.look(12.0, own, "formation", None, TrafficBook())
    assert advisory.stand_on == "F2" and advisory.conflict and advisory.extra_m > 0.0
    p = f.vessel("F2").settings.params
    # The hull drifts to starboard under its last estimate of 1 N abeam (`swarm.core.lost`).
    assert 0.0 < advisory.state.y < 2.0 * (1.0 / p.d22) and advisory.state.x == pytest.approx(2.5)
    assert look.clear("F2").startswith("F2's hull cleared") and look.clear("F2") == "F2's hull was cleared already"
    assert look.look(12.2, own, "formation", None, TrafficBook()) == []
    look.on_alive("F2", True)
    look.on_telemetry("F2", telemetry_of("F2", 12.3, (2.0, 0.0, 0.0, 0.0, 0.0, 0.0), mode="init"))
    assert look.look(12.3, own, "formation", None, TrafficBook()) == []  # a boat again: manoeuvring, it gives way
    (advisory,) = look.look(12.4, own, "init", None, TrafficBook())  # F1 overtaking it: F1 gives way
    assert (advisory.stand_on, advisory.extra_m) == ("F2", 0.0)


def test_undecodable_or_foreign_telemetry_is_told_and_left_out() -> None:
    from swarm.core.neighbours import Neighbours
    from swarm.core.traffic import TrafficBook
    from vessel.model.dynamics import HullState

    told: list[tuple[str, str]] = []
    f = two_boats()
    f2 = keys.telemetry(f.fleet, "F2")
    look = Neighbours(f, "F1", lambda key, reason: told.append((key, reason)))
    look.on_telemetry("F2", b"\xc1")
    look.on_telemetry("F2", telemetry_of("F1", 10.0, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)))  # F1's under F2's key
    look.on_telemetry("F1", telemetry_of("F1", 10.0, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)))  # its own: not a neighbour
    look.on_telemetry("X9", telemetry_of("X9", 10.0, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)))  # no vessel of the formation
    look.on_telemetry("F2", telemetry_of("F2", 10.0, None))  # no navigation: nowhere to place it
    assert look.rejected == 2 and [key for key, _ in told] == [f2, f2]
    assert "not msgpack" in told[0][1] and "does not match the key" in told[1][1]
    assert look.look(10.0, HullState(0.0, 0.0, 0.0, 0.5, 0.0, 0.0), "init", None, TrafficBook()) == []


def test_a_flood_on_a_vessels_telemetry_key_is_dropped_before_decoding_beyond_its_budget() -> None:
    """100,000 payloads on F2's telemetry key in one second: at most the key's budget (a second's
    worth of four times the telemetry rate, and what it refills) is decoded; the rest is told as a
    flood, and F2's real telemetry after the flood is taken."""
    from swarm.core.flood import BURST_S, TELEMETRY_RATE_X
    from swarm.core.neighbours import Neighbours
    from swarm.core.traffic import TrafficBook
    from vessel.model.dynamics import HullState

    f = two_boats()
    now = [10.0]
    flooded: list[str] = []
    refused: list[str] = []
    look = Neighbours(f, "F1", lambda key, why: refused.append(key), lambda key, why: flooded.append(key),
                      clock=lambda: now[0])
    for k in range(100_000):
        now[0] = 10.0 + k * 1e-5
        look.on_telemetry("F2", b"\xc1")
    budget = TELEMETRY_RATE_X * f.telemetry_hz
    assert len(refused) <= budget * (BURST_S + 1.0) + 1 and len(refused) + len(flooded) == 100_000
    assert set(flooded) == {keys.telemetry(f.fleet, "F2")}
    now[0] = 12.0
    look.on_telemetry("F2", telemetry_of("F2", 12.0, (3.0, 0.0, math.pi, 0.5, 0.0, 0.0)))
    (advisory,) = look.look(12.0, HullState(0.0, 0.0, 0.0, 0.5, 0.0, 0.0), "init", None, TrafficBook())
    assert advisory.stand_on == "F2"


def test_a_node_without_a_supervisor_gives_way_to_a_lost_boats_hull_by_its_own_look_out() -> None:
    """F1 flies into formation through the loopback bus, no supervisor anywhere. F2's telemetry
    puts its hull still, 2.5 m ahead of F1's path: F1 stays in its slot (two boats in formation,
    F2 would give way). F2's presence goes: within two telemetry periods F1 leaves formation
    "giving way to F2 (look-out)". F1's own telemetry carries its hull of the tick."""
    from formation_config.instant import body_state
    from swarm.core.boat import LocalHull
    from swarm.core.bus import LoopbackBus
    from swarm.core.node import NodeCore
    from swarm.wire import codec
    from vessel.model.dynamics import HullState

    f = two_boats()
    clock = [0.0]
    hull = LocalHull(f.vessel("F1").settings.params, HullState(2.0, 0.0, 0.0, 0.5, 0.0, 0.0))
    bus = LoopbackBus()
    core = NodeCore(f, "F1", hull, bus, clock=lambda: clock[0], wall_clock=lambda: clock[0])
    core.start()
    bus.set_alive("F2", True)
    bus.command(codec.encode(codec.CommandMessage("start", "F1", 0.0)))
    period, every = core.period, core.publication.telemetry_every
    lost_at: float | None = None
    modes: list[tuple[float, str, str]] = []
    for k in range(2400):
        t = clock[0] = k * period
        for leader in f.leaders:
            bus.deliver_state(leader.id, codec.encode(codec.VesselState(leader.id, k + 1, t,
                                                                        *body_state(leader.trajectory, t))))
        report = core.tick()
        hull.advance(period)
        modes.append((t, report.mode.value, report.reason))
        in_slot = sum(1 for _, mode, _ in modes[-40:] if mode == "formation") == 40
        if lost_at is None and in_slot and len(modes) > 400:
            s = hull.state
            bus.deliver_telemetry("F2", telemetry_of("F2", t, (s.x + 2.5 * math.cos(s.theta),
                                                               s.y + 2.5 * math.sin(s.theta), s.theta, 0.0, 0.0, 0.0)))
        if lost_at is None and in_slot and len(modes) > 400 + 2 * every:
            bus.set_alive("F2", False)
            lost_at = t
        if lost_at is not None and t > lost_at + 2 * every * period:
            break
    core.shutdown()
    assert lost_at is not None, modes[-5:]
    before = [m for t, m, _ in modes if lost_at - 2 * every * period <= t <= lost_at]
    assert set(before) == {"formation"}, before  # F2's live hull ahead: F2 would give way
    after = [(m, why) for t, m, why in modes if t > lost_at]
    assert any(m in ("rejoin", "init") and "giving way to F2 (look-out)" in why for m, why in after), after
    sent = [codec.decode(p, "T") for p in bus.telemetry[:-1]]
    last = sent[-1]
    assert isinstance(last, codec.Telemetry) and last.cg is not None and all(map(math.isfinite, last.cg))
