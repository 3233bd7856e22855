"""The node core without a transport: driven through the loopback bus, zenoh never imported.

The walk goes through the whole mode sequence of an l-l follower of two virtual leaders: idle until
started, init (course keeping), formation, degraded when one leader falls silent, failsafe when the
other does too. The clock is the test's own, so the walk is exact and takes no wall time.
"""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


class SlotHull:
    """F1's hardware as a hull tied to its slot: wherever it is commanded, it is at the slot of the
    formation `f` at `clock[0]`, `offset[0]` metres East of it, at the slot's heading and 0.5 m/s."""

    def __init__(self, f: object, clock: list[float], offset: list[float]) -> None:
        self.f, self.clock, self.offset = f, clock, offset

    def read(self) -> object:
        from formation_config.steady import steady_at
        from swarm.core.boat import NavigationFix
        from vessel.model.dynamics import BodyAcceleration, HullState

        slot = steady_at(self.f, self.clock[0])["F1"]  # type: ignore[arg-type]
        return NavigationFix(HullState(slot.cg[0], slot.cg[1] + self.offset[0], slot.heading, 0.5, 0.0, 0.0),
                             BodyAcceleration(0.0, 0.0, 0.0))

    def command(self, command: object) -> None:
        pass

    def advance(self, dt: float) -> None:
        pass

    def close(self) -> None:
        pass

    def health(self) -> object:
        from swarm.core.boat import HEALTHY

        return HEALTHY


def walk() -> dict[str, object]:
    """Run the sequence; return what a test checks (modes in order, alerts, counts, modules)."""
    sys.path.insert(0, str(ROOT))
    from formation_config.instant import body_state
    from formation_config.steady import steady_at
    from swarm.core.boat import LocalHull
    from swarm.core.bus import LoopbackBus
    from swarm.core.node import NodeCore
    from swarm.wire import codec
    from tests.formations import base, formation
    from vessel.model.dynamics import HullState

    f = formation(base())
    clock = [0.0]
    steady = steady_at(f, 0.0)["F1"]
    c, s = math.cos(steady.heading), math.sin(steady.heading)
    hull = LocalHull(f.vessel("F1").settings.params,
                     HullState(steady.cg[0] - c - 0.5 * s, steady.cg[1] - s + 0.5 * c, steady.heading, 0.3, 0, 0))
    bus = LoopbackBus()
    core = NodeCore(f, "F1", hull, bus, clock=lambda: clock[0], wall_clock=lambda: clock[0])
    core.start()
    period = core.period
    silent: set[str] = set()
    modes: list[str] = []
    seq = 0
    commands_zero_in_failsafe = True

    def deliver(t: float) -> None:
        nonlocal seq
        seq += 1
        for leader in f.leaders:
            if leader.id in silent:
                continue
            bus.deliver_state(leader.id, codec.encode(codec.VesselState(leader.id, seq, t,
                                                                        *body_state(leader.trajectory, t))))

    def tick(k: int) -> str:
        nonlocal commands_zero_in_failsafe
        t = k * period
        clock[0] = t
        deliver(t)
        report = core.tick()
        hull.advance(period)
        if report.mode.value == "failsafe":
            commands_zero_in_failsafe &= report.command.n_rps == 0.0
        if not modes or modes[-1] != report.mode.value:
            modes.append(report.mode.value)
        return report.mode.value

    k = 0
    for _ in range(10):  # not started: idle
        tick(k)
        k += 1
    ack = codec.decode(bus.command(codec.encode(codec.CommandMessage("start", "F1", 0.0))), "K")
    assert isinstance(ack, codec.Ack)
    while k < 2000 and tick(k) != "formation":
        k += 1
    formation_at = k * period
    for _ in range(400):  # settle in formation
        k += 1
        tick(k)
    silent.add("L2")
    for _ in range(20):
        k += 1
        tick(k)
    silent.add("L1")
    for _ in range(20):
        k += 1
        tick(k)
    core.shutdown()
    alerts = [a for a in map(lambda p: codec.decode(p, "A"), bus.alerts) if isinstance(a, codec.Alert)]
    telemetry = [x for x in map(lambda p: codec.decode(p, "T"), bus.telemetry) if isinstance(x, codec.Telemetry)]
    return {
        "modes": modes, "ack_ok": ack.accepted, "formation_at_s": formation_at,
        "alerts": [(a.code, a.text) for a in alerts],
        "states": len(bus.states), "telemetry_modes": sorted({t.mode for t in telemetry}),
        "telemetry_every": core.publication.telemetry_every,
        "telemetry_seqs": [t.seq for t in telemetry[:-1]],  # the last is the shut-down's
        "mode_change_seqs": [telemetry[0].seq] + [t.seq for prev, t in itertools.pairwise(telemetry[:-1])
                                                  if t.mode != prev.mode],
        "last_error_m": [t.error_m for t in telemetry if t.mode == "formation"][-1],
        "zero_in_failsafe": commands_zero_in_failsafe, "closed": bus.closed,
        "zenoh_loaded": "zenoh" in sys.modules,
    }


def test_the_core_walks_every_mode_through_the_loopback_bus_without_zenoh():
    code = f"import json, sys; sys.path.insert(0, {str(ROOT)!r}); from tests.test_node_core import walk; " \
           "print(json.dumps(walk()))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True,
                         cwd=ROOT).stdout
    r = json.loads(out.strip().splitlines()[-1])
    assert r["zenoh_loaded"] is False
    assert r["modes"] == ["idle", "init", "formation", "degraded", "failsafe"]
    assert r["ack_ok"] is True and r["closed"] is True
    assert r["formation_at_s"] < 31.0  # in tune, or at the latest the 30 s init time-out
    assert r["last_error_m"] < 0.1  # it really flew the formation before the leaders fell silent
    # Failsafe holds station where it began (vessel.control.failsafe); over its first second the
    # boat is still inside the station's 1 m dead band, where holding is thrust off.
    assert r["zero_in_failsafe"] is True
    codes = [code for code, _ in r["alerts"]]
    assert [c for c in codes if c == "leader.stale"] == ["leader.stale", "leader.stale"]
    texts = [text for code, text in r["alerts"] if code == "mode"]
    assert [t.split(":")[0] for t in texts] == [f"mode {m}" for m in r["modes"]]
    assert r["alerts"][-1][0] == "shutdown"
    assert set(r["telemetry_modes"]) >= {"idle", "init", "formation", "degraded", "failsafe"}
    assert r["states"] > 400
    # Telemetry at the formation's telemetry_hz (default 5 Hz at 20 Hz: every 4th tick) and at each
    # change of mode, while a state goes out every tick.
    every, seqs = r["telemetry_every"], r["telemetry_seqs"]
    assert every == 4 and all(k % every == 0 or k in r["mode_change_seqs"] for k in seqs)
    assert r["states"] // every <= len(seqs) <= r["states"] // every + len(r["modes"]) + 1


def test_a_wake_comes_once_its_tick_can_go_and_is_taken_by_one_wait() -> None:
    """`Wake` (the lockstep node's wake-up, a lock where a threading.Event runs a Condition in
    Python): a set while `awaiting()` is false wakes nobody; a set is kept until one wait takes it;
    two sets before a wait are one wake-up; a set in one thread wakes a wait in another."""
    import threading

    from swarm.core.bus import Wake

    wake = Wake()
    assert not wake.wait(0.01)  # nothing given: the bounded wait times out
    ready = [False]
    wake.awaiting = lambda: ready[0]
    wake.set()
    assert not wake.wait(0.0)  # its tick cannot go yet: no wake-up
    ready[0] = True
    wake.set()
    wake.set()  # given twice before anyone waited: one wake-up, and no error
    assert wake.wait(0.0) and not wake.wait(0.01)
    woke = threading.Event()
    waiter = threading.Thread(target=lambda: woke.set() if wake.wait(5.0) else None)
    waiter.start()
    wake.set()
    waiter.join(timeout=10)
    assert woke.is_set()


def test_formation_error_is_raised_within_2_5_s_of_a_follower_held_2_m_off_its_slot():
    """A hull held 2 m to the East of its slot (a line on it: it moves with the slot whatever it is
    commanded) enters formation and raises `formation.error` once its error has stayed over the
    file's 1 m for 2 s; freed onto its slot, it says it is back."""
    from formation_config.instant import body_state
    from swarm.core.bus import LoopbackBus
    from swarm.core.node import NodeCore
    from swarm.wire import codec
    from tests.formations import base, formation

    f = formation(base())
    clock = [0.0]
    offset = [2.0]

    bus = LoopbackBus()
    core = NodeCore(f, "F1", SlotHull(f, clock, offset), bus, clock=lambda: clock[0], wall_clock=lambda: clock[0])  # type: ignore[arg-type]
    core.start()
    bus.command(codec.encode(codec.CommandMessage("start", "F1", 0.0)))
    entered = raised = None
    for k in range(1600):
        t = clock[0] = k * core.period
        for leader in f.leaders:
            bus.deliver_state(leader.id, codec.encode(codec.VesselState(leader.id, k + 1, t,
                                                                        *body_state(leader.trajectory, t))))
        report = core.tick()
        if entered is None and report.mode.value == "formation":
            entered = t
        codes = [codec.decode(p, "A").code for p in bus.alerts]
        if raised is None and "formation.error" in codes:
            raised = t
            offset[0] = 0.0  # freed: on its slot from the next tick
        if raised is not None and codes.count("formation.error") == 2:
            break
    core.shutdown()
    alerts = [codec.decode(p, "A") for p in bus.alerts]
    off = [a for a in alerts if a.code == "formation.error"]
    assert entered is not None and raised is not None, [(a.code, a.text) for a in alerts][-5:]
    assert 2.0 <= raised - entered <= 2.5, (entered, raised)
    assert off[0].level == "warning" and "m off its slot" in off[0].text and "bound is 1 m" in off[0].text
    assert len(off) == 2 and off[1].level == "info" and "back within 1 m" in off[1].text


def test_undecodable_payloads_are_told_once_a_while_per_key_and_the_node_flies_on():
    """Garbage on a leader's state key (a flood of 5000 in one period), on the traffic key and on
    the formation key: each key gets one `input.rejected` alert naming it and the count, then at most
    one per 10 s however many more arrive; the follower still enters formation on the real states."""
    from formation_config.instant import body_state
    from swarm.core.bus import LoopbackBus
    from swarm.core.flood import BURST_S, OTHER_RATE_X
    from swarm.core.node import NodeCore
    from swarm.core.rejections import REJECTED_EVERY_S
    from swarm.wire import codec, keys
    from tests.formations import base, formation

    f = formation(base())
    clock = [0.0]

    bus = LoopbackBus()
    core = NodeCore(f, "F1", SlotHull(f, clock, [0.0]), bus, clock=lambda: clock[0], wall_clock=lambda: clock[0])  # type: ignore[arg-type]
    core.start()
    bus.command(codec.encode(codec.CommandMessage("start", "F1", 0.0)))
    leader = f.leaders[0].id
    modes = []
    seconds = 2.5 * REJECTED_EVERY_S
    for k in range(round(seconds / core.period)):
        t = clock[0] = k * core.period
        for lead in f.leaders:
            state = codec.VesselState(lead.id, k + 1, t, *body_state(lead.trajectory, t))
            bus.deliver_state(lead.id, codec.encode(state))
        if k == 5:
            for _ in range(5000):
                bus.deliver_state(leader, b"\x93\x01\x02")
            bus.advise(b"not msgpack at all")
            bus.announce(b"\xc1")
        elif k > 5:
            bus.deliver_state(leader, b"\xc1")  # one more every tick
        modes.append(core.tick().mode.value)
    core.shutdown()
    rejected = [codec.decode(p, "A") for p in bus.alerts]
    rejected = [a for a in rejected if a.code == "input.rejected"]
    state_key = keys.state(f.fleet, leader)
    on_state = [a.text for a in rejected if state_key in a.text]
    # Of the 5000 in one period, those beyond the key's budget for what is not the followed stream
    # (a second's worth of the rate) are dropped undecoded and told once as `input.flood`.
    flooded = [a.text for a in map(lambda p: codec.decode(p, "A"), bus.alerts) if a.code == "input.flood"]
    decoded, dropped = int(on_state[0].split()[0]), int(flooded[0].split()[0])
    assert decoded + dropped == 5000 and decoded <= OTHER_RATE_X * f.rate_hz * BURST_S, (on_state[0], flooded)
    assert on_state[0].startswith(f"{decoded} payload(s) on {state_key} were dropped (the last: not msgpack")
    assert flooded[0].startswith(f"{dropped} payload(s) on {state_key} were dropped (the last: beyond the key")
    assert len(on_state) == 3 and all("in the last 10 s" in text for text in on_state[1:]), on_state
    for key in (keys.traffic(f.fleet), keys.formation(f.fleet)):
        told = [a for a in rejected if key in a.text]
        assert len(told) == 1 and told[0].level == "warning" and told[0].text.startswith("1 payload(s)"), told
    assert "formation" in modes and modes[-1] == "formation"
