"""`swarm hw trial` on the field adapters: the servo card on a pty emulator, NMEA over loopback UDP.

The runner sends the plan's commands (read back from the card's pulses), neutral between legs, and
ends with neutral and a readable recording when the plan is flown, when the card stops answering,
when the navigation is lost, when the manual switch hands the boat to the radio and when the
operator stops it; a field recording has the layout of a simulated one."""

from __future__ import annotations

import json
import math
import socket
import threading

import pytest
from mcap.reader import make_reader

from sim_harness.card_emulator import PtyCard
from sim_harness.hil import nmea_burst
from sim_harness.trial import run_trial
from swarm.cli import main
from swarm.core.boat import HardwareHealth, LocalHull
from swarm.observe.trial_log import read_trial
from swarm.roles.field import FieldHardware
from swarm.roles.trial_runner import TrialRunner
from swarm.runtime.processes import free_udp_port
from swarm.wire import codec
from tests.zenoh_helpers import wait_until
from vessel.analysis.trial_plan import command_at, parse_plan
from vessel.hw.config import CardConfig, HardwareConfig, NavConfig
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.params import paper_boat

ORIGIN = (47.0, 8.0, 0.0)
PLAN_TEXT = """name = "short"
rate_hz = 20.0
neutral_s = 0.5

[[leg]]
kind = "ramp"
rudder_deg = 10.0
rpm = 3000.0
ramp_s = 0.5
hold_s = 0.5
"""


class Rig:
    def __init__(self, tmp_path) -> None:
        self.params = paper_boat()
        link = tmp_path / "ssc0"
        self.hw = HardwareConfig("trial-boat", CardConfig(port=str(link)),
                                 NavConfig(udp=f"127.0.0.1:{free_udp_port()}", origin=ORIGIN))
        self.card = PtyCard(link, self.hw.card, self.params.max_rps, self.params.rudder_limit_rad)
        self.card.start()
        self.field = FieldHardware(self.hw, self.params, ORIGIN)
        self.field.start()
        self.plan = parse_plan(PLAN_TEXT, "short.toml")
        self.out = tmp_path / "trial.mcap"
        self.runner = TrialRunner(self.plan, PLAN_TEXT, self.field, self.params, self.out, nav_timeout_s=0.3)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.k = 0

    def nav(self) -> None:
        """One NMEA epoch, moving North at 0.3 m/s; waits until the input has it."""
        t = self.k * 0.05
        burst = nmea_burst(codec.Nav("F1", self.k, t, HullState(0.3 * t, 0.0, 0.0, 0.3, 0.0, 0.0),
                                     BodyAcceleration(0.0, 0.0, 0.0)), ORIGIN)
        before = self.field.nav.received
        self.sock.sendto(burst, ("127.0.0.1", int(self.hw.nav.udp.rsplit(":", 1)[1])))
        assert wait_until(lambda: self.field.nav.received >= before + 4, 2.0)
        self.k += 1

    def close(self) -> None:
        self.field.close()
        self.card.stop()
        self.sock.close()


@pytest.fixture
def rig(tmp_path):
    r = Rig(tmp_path)
    try:
        yield r
    finally:
        r.close()


def test_a_trial_sends_the_plan_holds_neutral_between_legs_and_records_it(rig):
    seen = []
    outcome = None
    for _ in range(rig.runner.ticks + 1):
        rig.nav()
        outcome = rig.runner.tick()
        if outcome is not None:
            break
        t = (rig.runner.k - 1) / rig.plan.rate_hz
        n, alpha, leg = command_at(rig.plan, t)
        assert wait_until(lambda n=n, alpha=alpha: abs(rig.card.command()[0] - n) < 0.6
                          and abs(rig.card.command()[1] - alpha) < math.radians(0.3), 1.0), (t, rig.card.command())
        seen.append(leg)
    assert outcome is not None and outcome.ended == "completed"
    assert seen[0] == -1 and 0 in seen and seen[-1] == -1  # neutral, the leg, neutral after it
    assert wait_until(lambda: rig.card.command() == (0.0, 0.0), 1.0)
    rec = read_trial(rig.out)
    assert rec.source == "field" and rec.accelerations in ("none", "derived")
    assert rec.record.accelerations is None  # NMEA gives none: identification differentiates the velocities
    assert len(rec.record.t) == rig.runner.ticks
    assert max(rec.record.n_cmd_rps) == pytest.approx(3000.0 / 60.0)
    assert any("trial completed" in e for e in rec.events)
    sim = rig.out.with_name("sim.mcap")  # the same plan simulated: the same channels, schemas and fields
    run_trial(rig.plan, PLAN_TEXT, rig.params, sim)
    assert _layout(sim) == _layout(rig.out)


def _layout(path) -> dict[str, tuple[str, str, frozenset[str]]]:
    """Per topic: its schema's name and encoding and the fields of its messages."""
    out: dict[str, tuple[str, str, frozenset[str]]] = {}
    with path.open("rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages():
            keys = frozenset(json.loads(message.data))
            name, encoding, seen = out.get(channel.topic, (schema.name, schema.encoding, keys))
            out[channel.topic] = (name, encoding, seen | keys)
    return out


def test_a_card_that_stops_answering_ends_the_trial_in_neutral(rig):
    for _ in range(15):  # into the leg: the propeller turning
        rig.nav()
        assert rig.runner.tick() is None
    assert rig.card.command()[0] > 0.0 or wait_until(lambda: rig.card.command()[0] > 0.0, 1.0)
    rig.card.close()
    assert wait_until(lambda: not rig.field.card.connected, 2.0)
    rig.nav()
    outcome = rig.runner.tick()
    assert outcome is not None and outcome.ended == "fault"
    rec = read_trial(rig.out)  # closed, readable as it stands
    assert rec.record.n_cmd_rps[-1] == 0.0 and any("trial fault" in e for e in rec.events)


def test_lost_navigation_is_neutral_at_once_and_a_fault_after_the_timeout(rig):
    for _ in range(15):
        rig.nav()
        assert rig.runner.tick() is None
    wall = rig.field.nav.clock
    rig.field.nav.clock = lambda: wall() + 5.0  # no more fixes, and the newest is now 5 s old
    outcomes = []
    for _ in range(20):
        outcomes.append(rig.runner.tick())
        if outcomes[-1] is not None:
            break
    assert outcomes[-1] is not None and outcomes[-1].ended == "fault" and "navigation" in outcomes[-1].reason
    assert wait_until(lambda: rig.card.command() == (0.0, 0.0), 1.0)


class SwitchedHull(LocalHull):
    """A local hull whose manual switch the test throws; it keeps every command it is sent."""

    def __init__(self) -> None:
        super().__init__(paper_boat(), HullState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        self.manual = False
        self.broken = False
        self.sent: list[tuple[float, float]] = []

    def read(self):
        if self.broken:
            raise OSError("navigation input closed")
        return super().read()

    def command(self, command) -> None:
        self.sent.append((command.n_rps, command.alpha_rad))
        super().command(command)

    def health(self) -> HardwareHealth:
        return HardwareHealth(True, self.manual, "")


@pytest.mark.parametrize("end", ["manual", "operator", "error"])
def test_the_manual_switch_the_operator_and_an_error_end_the_trial_in_neutral(tmp_path, end):
    hull = SwitchedHull()
    plan = parse_plan(PLAN_TEXT, "short.toml")
    runner = TrialRunner(plan, PLAN_TEXT, hull, hull.params, tmp_path / "t.mcap")
    for _ in range(15):  # into the leg: the propeller turning
        assert runner.tick() is None
        hull.advance(runner.dt)
    assert hull.sent[-1][0] > 0.0
    if end == "manual":
        hull.manual = True
        outcome = runner.tick()
    else:
        hull.broken = end == "error"
        stop = threading.Event()
        stop.set()  # Ctrl-C or SIGTERM, as `swarm hw trial` hands them to the runner
        outcome = runner.run(stop)
    assert outcome is not None and outcome.ended == ("stopped" if end == "operator" else "fault")
    assert hull.sent[-1] == (0.0, 0.0) and runner.tick() is outcome and hull.sent[-1] == (0.0, 0.0)
    rec = read_trial(tmp_path / "t.mcap")  # closed, readable as it stands
    # a stop comes between ticks and an error before the tick's fix is written: their neutral has no fix
    # of its own, so the last paired command is the leg's (25 rev/s at 0.75 s, 20 at 0.7 s)
    assert rec.record.n_cmd_rps[-1] == pytest.approx({"manual": 0.0, "operator": 25.0, "error": 20.0}[end])
    words = {"manual": "radio", "operator": "stopped by the operator", "error": "OSError: navigation input closed"}
    assert any(words[end] in e for e in rec.events)


def test_swarm_hw_trial_without_its_card_ends_at_once_with_neutral_and_a_readable_recording(tmp_path, capsys):
    plan, hw, out = tmp_path / "short.toml", tmp_path / "boat.toml", tmp_path / "trial.mcap"
    plan.write_text(PLAN_TEXT)
    hw.write_text(f'name = "b"\n[card]\nport = "{tmp_path / "no-card"}"\n[nav]\nudp = "127.0.0.1:{free_udp_port()}"\n'
                  f'origin = {{ lat = 47.0, lon = 8.0, alt = 0.0 }}\n')
    assert main(["hw", "trial", str(plan), "--hw", str(hw), "-o", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("trial fault after 0.0 s: servo card") and len(err.splitlines()) == 1, err
    events = []
    with out.open("rb") as fh:
        for _s, channel, message in make_reader(fh).iter_messages():
            if channel.topic == "trial/event":
                events.append(json.loads(message.data)["text"])
    assert len(events) == 1 and events[0].startswith("trial fault: servo card")


def test_a_card_that_fails_outright_ends_the_trial_with_both_faults_said_and_the_recording_closed(tmp_path):
    class DeadCard(SwitchedHull):
        def command(self, command) -> None:
            if self.broken:
                raise OSError("servo card gone")
            super().command(command)

    hull = DeadCard()
    plan = parse_plan(PLAN_TEXT, "short.toml")
    runner = TrialRunner(plan, PLAN_TEXT, hull, hull.params, tmp_path / "t.mcap")
    for _ in range(15):
        assert runner.tick() is None
        hull.advance(runner.dt)
    hull.broken = True  # navigation and actuators gone at once: neutral cannot be sent either
    outcome = runner.run(threading.Event())  # no exception escapes
    assert outcome.ended == "fault" and runner.outcome is outcome
    assert "navigation input closed" in outcome.reason and "neutral could not be sent" in outcome.reason
    rec = read_trial(tmp_path / "t.mcap")  # closed with its summary, readable
    assert any("servo card gone" in e for e in rec.events)
