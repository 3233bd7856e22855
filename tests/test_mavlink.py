"""An ArduPilot boat over MAVLink: the hardware seam on a test double of the link, the autopilot
emulator over loopback UDP, and the hardware file's [mavlink] table."""

from __future__ import annotations

import math
import threading

import pytest
from pymavlink.dialects.v20 import ardupilotmega as m

from sim_harness.autopilot_emulator import AutopilotEmulator
from swarm.roles.mavlink_hw import MavlinkHardware
from vessel.control.modes import Mode, ModeInputs, ModeState, next_state
from vessel.errors import UserFileError
from vessel.hw.config import parse_hardware
from vessel.hw.mavstate import override_channels, release_channels
from vessel.hw.navstate import ned_of
from vessel.model.dynamics import HullState
from vessel.model.params import paper_boat
from vessel.model.pulse import esc_pulse_us

ORIGIN = (47.2853, 8.5652, 0.0)
HW = parse_hardware('[mavlink]\nendpoint = "udpin:127.0.0.1:0"\n[nav]\norigin = { lat = 47.2853, lon = 8.5652 }\n',
                    "boat.toml")
ARMED = m.MAV_MODE_FLAG_SAFETY_ARMED | m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def _msg(message, system=1, component=1):
    """A message as the link hands it over (its header's system and component set)."""
    mav = m.MAVLink(None, srcSystem=system, srcComponent=component)
    return m.MAVLink(None).parse_buffer(message.pack(mav))[0]


class FakeLink:
    """The MavlinkPort seam: what the test queues comes in; what the driver sends is kept."""

    def __init__(self) -> None:
        self.inbox: list[object] = []
        self.sent: list[object] = []

    def send(self, msg: object) -> None:
        self.sent.append(msg)

    def recv(self, timeout_s: float) -> list[object]:
        out, self.inbox = self.inbox, []
        return out

    def close(self) -> None:
        pass

    def overrides(self) -> list[object]:
        return [x for x in self.sent if x.get_type() == "RC_CHANNELS_OVERRIDE"]


def _boat(clock):
    link = FakeLink()
    hw = MavlinkHardware(HW, paper_boat(), ORIGIN, port=link)
    hw.autopilot.clock = lambda: clock[0]
    return hw, link


def _autopilot_says(link, custom_mode=0, base=ARMED, t=0.0):
    link.inbox += [_msg(m.MAVLink_heartbeat_message(11, 3, base, custom_mode, 4, 3)),
                   _msg(m.MAVLink_attitude_message(int(t * 1000), 0, 0, 0.5, 0, 0, 0.02)),
                   _msg(m.MAVLink_global_position_int_message(int(t * 1000), 472854000, 85653000, 0, 0, 30, 40, 0, 0))]


def _tick(state, health, t):
    return next_state(state, ModeInputs(t, navigation_ok=True, leaders_fresh=(True, True), manual_switch=health.manual,
                                        actuators_ok=health.actuators_ok))


def test_navigation_override_silence_and_a_pilots_mode_change_on_a_test_double():
    clock = [0.0]
    hw, link = _boat(clock)
    _autopilot_says(link)
    hw.autopilot.poll()
    fix = hw.read()
    assert fix is not None and not fix.accel_measured
    north, east = ned_of(47.2854, 8.5653, 0.0, ORIGIN)
    st = fix.state
    assert abs(st.x - north) < 1e-6 and abs(st.y - east) < 1e-6 and st.theta == pytest.approx(0.5)
    assert st.r == pytest.approx(0.02)
    assert st.u == pytest.approx(0.3 * math.cos(0.5) + 0.4 * math.sin(0.5))  # NED velocity into the body
    assert hw.health().actuators_ok and not hw.health().manual
    # (n, alpha) through eq 1-2 as RC override of throttle (3) and steering (1); the rest ignored.
    from vessel.model.propulsion import ActuatorCommand

    hw.command(ActuatorCommand(40.0, 0.0))
    last = link.overrides()[-1]
    assert last.chan3_raw == round(esc_pulse_us(40.0, paper_boat().max_rps).value) and last.chan1_raw == 1506
    assert last.chan2_raw == 65535 and last.target_system == 1
    formation = ModeState(Mode.FORMATION, running=True, reason="in formation")
    # 1 s of MAVLink silence: failsafe (the file's action; the card's "not answering" path).
    clock[0] = 1.05
    health = hw.health()
    assert not health.actuators_ok and "silent" in health.problem
    assert _tick(formation, health, 1.05).mode is Mode.FAILSAFE
    # The link is back; then the pilot switches the autopilot to HOLD: manual on the next tick, nothing sent.
    _autopilot_says(link, t=1.1)
    hw.autopilot.poll()
    assert _tick(formation, hw.health(), 1.1).mode is Mode.FORMATION
    _autopilot_says(link, custom_mode=4, t=1.15)
    hw.autopilot.poll()
    health = hw.health()
    assert health.manual and "HOLD" in health.problem
    assert _tick(formation, health, 1.15).mode is Mode.MANUAL
    sent = len(link.overrides())
    hw.command(ActuatorCommand(40.0, 0.1))
    assert len(link.overrides()) == sent  # the pilot's boat: no override
    clock[0] = 2.5
    hw.autopilot.poll()
    assert link.overrides()[-1].chan3_raw == 0 and link.overrides()[-1].chan1_raw == 0  # released to the radio
    # Disarmed in MANUAL is the pilot's too; messages of another system count for nothing.
    _autopilot_says(link, base=m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, t=2.5)
    hw.autopilot.poll()
    assert hw.health().manual and "disarmed" in hw.health().problem
    link.inbox.append(_msg(m.MAVLink_heartbeat_message(11, 3, ARMED, 0, 4, 3), system=7))
    hw.autopilot.poll()
    assert hw.health().manual


def test_channels_and_the_emulators_override_timeout():
    assert override_channels(3, 1, 1500.4, 1600)[:4] == [1600, 65535, 1500, 65535]
    assert release_channels(3, 12)[2] == 0 and release_channels(3, 12)[11] == 65534
    clock = [0.0]
    acts: list[tuple[float, float]] = []
    emu = AutopilotEmulator(("127.0.0.1", 9), HW.card, HW.mavlink, paper_boat().max_rps, paper_boat().rudder_limit_rad,
                            ORIGIN, on_act=lambda n, a: acts.append((n, a)), clock=lambda: clock[0])
    try:
        width = esc_pulse_us(50.0, paper_boat().max_rps).value
        emu.take(m.MAVLink_rc_channels_override_message(1, 1, *override_channels(3, 1, width, 1506 + 16.25 * 10)))
        n, alpha = acts[-1]
        assert abs(n - 50.0) < 0.3 and abs(math.degrees(alpha) - 10.0) < 0.05
        clock[0] = 3.01  # RC_OVERRIDE_TIME (3 s) without an override: neutral
        assert emu.command() == (0.0, 0.0)
        clock[0] = 3.02
        emu.take(m.MAVLink_rc_channels_override_message(1, 1, *override_channels(3, 1, width, 1506)))
        emu.custom_mode = 4  # HOLD: the override is not obeyed
        assert emu.command() == (0.0, 0.0)
    finally:
        emu.sock.close()


def test_the_node_and_the_autopilot_emulator_over_loopback_udp():
    hw = MavlinkHardware(HW, paper_boat(), ORIGIN)
    hw.start()
    port = hw.autopilot.port.address[1]  # type: ignore[union-attr]
    got = threading.Event()
    emu = AutopilotEmulator(("127.0.0.1", port), HW.card, HW.mavlink, paper_boat().max_rps,
                            paper_boat().rudder_limit_rad, ORIGIN, on_act=lambda n, a: got.set() if n > 1 else None)
    emu.start()
    try:
        truth = HullState(12.5, -7.25, 1.0, 0.8, 0.05, 0.03)
        fix = None
        for k in range(100):  # bounded: until the node has the autopilot's heartbeat and navigation
            emu.send_nav(0.05 * k, truth)
            if hw.autopilot.connected and (fix := hw.read()) is not None:
                break
            threading.Event().wait(0.02)
        assert fix is not None and hw.health().actuators_ok and not hw.health().manual
        assert abs(fix.state.x - 12.5) < 0.02 and abs(fix.state.y + 7.25) < 0.02  # 1e-7 deg of GLOBAL_POSITION_INT
        assert fix.state.u == pytest.approx(0.8, abs=1e-5) and fix.state.r == pytest.approx(0.03, abs=1e-6)
        from vessel.model.propulsion import ActuatorCommand

        hw.command(ActuatorCommand(30.0, 0.1))
        assert got.wait(5.0)
        n, alpha = emu.command()
        assert abs(n - 30.0) < 0.5 and abs(alpha - 0.1) < 0.002  # whole microseconds on the wire
    finally:
        hw.close()
        emu.stop()


@pytest.mark.parametrize(("table", "key"), [
    ('endpoint = "udp:1.2.3.4"', "mavlink.endpoint"),
    ('endpoint = "udpin:0.0.0.0:x"', "mavlink.endpoint"),
    ("steering_channel = 3", "mavlink.steering_channel"),
    ("throttle_channel = 19", "mavlink.throttle_channel"),
    ("own_system_id = 1", "mavlink.own_system_id"),
    ("heartbeat_s = 1", "heartbeat_s"),
])
def test_a_bad_mavlink_table_names_its_key(table, key):
    with pytest.raises(UserFileError) as err:
        parse_hardware(f"[mavlink]\n{table}\n", "boat.toml")
    assert key in str(err.value) and "boat.toml" in str(err.value)
