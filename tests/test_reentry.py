"""After `stop` and `start` of the whole fleet, a follower re-enters formation through the planner as
at its first start, and its telemetry says which mode it is in and why.

The fleet is paper-straight: the virtual leaders L1, L2 (`swarm.roles.leader.LeaderNode`, their command
logic and their states) and F1's node core with a local hull, on the loopback bus and the test's
own clock, so that 90 simulated seconds take about a second. (A real-time run of the same through
`swarm fleet up` and `swarm cmd` is in tests/test_hygiene.py.)
"""

from __future__ import annotations

import math

from formation_config.fileformat import load_formation
from formation_config.steady import start_pose
from swarm.core.boat import LocalHull
from swarm.core.bus import LoopbackBus
from swarm.core.node import NodeCore
from swarm.roles.leader import LeaderNode
from swarm.wire import codec
from tests.zenoh_helpers import ROOT

EXAMPLE = ROOT / "formation_config" / "examples" / "paper-straight.toml"


class Fleet:
    def __init__(self) -> None:
        self.formation = f = load_formation(str(EXAMPLE))
        self.now = 0.0
        self.leaders = [LeaderNode(None, f, x.id, epoch_wall=0.0, wall=lambda: self.now)  # type: ignore[arg-type]
                        for x in f.leaders]
        self.hull = LocalHull(f.vessel("F1").settings.params, start_pose(f, "F1"))
        self.bus = LoopbackBus()
        self.core = NodeCore(f, "F1", self.hull, self.bus, clock=lambda: self.now, wall_clock=lambda: self.now,
                             auto_start=True)
        self.core.start()
        for leader in self.leaders:
            self.bus.set_alive(leader.leader_id, True)
        self.k = 0
        self.telemetry: list[tuple[float, codec.Telemetry]] = []  # (the test's time [s], telemetry)

    def run(self, seconds: float) -> None:
        period = self.core.period
        for _ in range(round(seconds / period)):
            self.k += 1
            self.now = self.k * period
            for leader in self.leaders:
                self.bus.deliver_state(leader.leader_id, codec.encode(leader.current_state(self.k)))
            self.core.tick()
            self.hull.advance(period)
            msg = codec.decode(self.bus.telemetry[-1], "T")
            assert isinstance(msg, codec.Telemetry)
            self.telemetry.append((self.now, msg))

    def command(self, name: str) -> None:
        """What `swarm cmd NAME --all` does: every leader and the vessel get it, with the sender's time."""
        for leader in self.leaders:
            leader.command(name)
        ack = codec.decode(self.bus.command(codec.encode(codec.CommandMessage(name, "*", self.now, "operator"))), "K")
        assert isinstance(ack, codec.Ack) and ack.accepted

    def leader_positions(self) -> list[tuple[float, float]]:
        return [(s.state.x, s.state.y) for s in (x.state_at(x.plan_time()) for x in self.leaders)]

    def since(self, t: float) -> list[tuple[float, codec.Telemetry]]:
        return [(at, m) for at, m in self.telemetry if at > t + 1e-9]


def _modes(telemetry: list[tuple[float, codec.Telemetry]]) -> list[str]:
    out: list[str] = []
    for _, m in telemetry:
        if not out or out[-1] != m.mode:
            out.append(m.mode)
    return out


def _entry(telemetry: list[tuple[float, codec.Telemetry]]) -> tuple[float, codec.Telemetry]:
    return next((at, m) for at, m in telemetry if m.mode == "formation")


def test_stop_and_start_of_the_fleet_reenter_formation_through_the_planner():
    fleet = Fleet()
    fleet.run(40.0)
    first_at, first = _entry(fleet.telemetry)
    assert _modes(fleet.telemetry) == ["init", "formation"]
    assert fleet.telemetry[-1][1].error_m < 0.05

    t_stop = fleet.now
    before = fleet.leader_positions()
    fleet.command("stop")
    fleet.run(15.0)
    stopped = [m for _, m in fleet.since(t_stop)]
    assert {m.mode for m in stopped} == {"idle"} and stopped[-1].reason == "stop commanded"
    assert stopped[-1].n_rps == 0.0
    # The cause of the old fault: the virtual leaders jumped back to the start of their plan on stop
    # (25 m behind a fleet stopped 40 s on) and began it again on start. They hold where they were.
    held = fleet.leader_positions()
    for (x0, y0), (x1, y1) in zip(before, held, strict=True):
        assert math.hypot(x1 - x0, y1 - y0) < 0.5 * fleet.core.period + 1e-9  # at most a tick of motion
    error_stopped = stopped[-1].error_m  # the boat coasted on past its slot, a little

    t_start = fleet.now
    fleet.command("start")
    fleet.run(35.0)
    after = fleet.since(t_start)
    # As at the first start: course keeping, then formation once in tune; no rejoin, no failsafe.
    assert _modes(after) == ["init", "formation"], _modes(after)
    again_at, again = _entry(after)
    assert after[0][1].reason == "start commanded"
    assert again.reason == first.reason == "speed and heading in tune"
    assert again_at - t_start <= max(10.0, 2.0 * first_at)
    # Through the planner: the planned outputs start where the outputs are at the entry.
    assert all(abs(d - y) < 1e-6 for d, y in zip(again.desired, again.outputs, strict=True)), (again.desired,
                                                                                              again.outputs)
    # The slot is where the boat stopped, give or take its coasting: the error never grows past that
    # by more than the acceleration lag, and the formation is held again within 15 s of the entry.
    assert max(m.error_m for _, m in after if math.isfinite(m.error_m)) < error_stopped + 1.0
    settled = [m.error_m for at, m in after if at > again_at + 15.0]
    assert settled and max(settled) < 0.05
