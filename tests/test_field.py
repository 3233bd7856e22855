"""A vessel node on the field adapters: the servo card on a pty emulator and NMEA over loopback UDP.

Unplugging the card raises a failsafe alert and replugging reconnects within 1 s with neutral first;
a receiver without a fix gives no state and an alert; random datagrams on the navigation port and
random bytes on the serial line never stop the node."""

from __future__ import annotations

import random
import socket
from dataclasses import replace

import pytest

from formation_config.fileformat import load_formation
from sim_harness.card_emulator import PtyCard
from sim_harness.hil import nmea_burst
from swarm.roles.field import FieldHardware, field_origin
from swarm.roles.leader import LeaderNode
from swarm.roles.node import VesselNode
from swarm.runtime.processes import free_udp_port
from swarm.wire import codec, keys
from tests.test_swarm_nodes import FORMATION, Running
from tests.zenoh_helpers import ROOT, hub, wait_until
from vessel.control.modes import Mode
from vessel.errors import InputError
from vessel.hw import nmea, nmea_write
from vessel.hw.config import CardConfig, HardwareConfig, NavConfig, SwitchConfig, load_hardware
from vessel.model.dynamics import BodyAcceleration, HullState

ORIGIN = (47.0, 8.0, 0.0)
FORMATION_FILE = ROOT / "formation_config" / "examples" / "paper-straight.toml"
PAPER = load_formation(FORMATION_FILE)
STILL = BodyAcceleration(0.0, 0.0, 0.0)


class Boat:
    """F1 of the chain formation on field adapters, its leader L1 running, alerts collected."""

    def __init__(self, h, tmp_path) -> None:
        link = tmp_path / "ssc0"
        self.hw = HardwareConfig("test-boat", CardConfig(port=str(link), switch=SwitchConfig("maestro-input")),
                                 NavConfig(udp=f"127.0.0.1:{free_udp_port()}", origin=ORIGIN))
        params = FORMATION.vessel("F1").settings.params
        self.emulator = PtyCard(link, self.hw.card, params.max_rps, params.rudder_limit_rad)
        self.emulator.start()
        self.field = FieldHardware(self.hw, params, ORIGIN)
        self.field.start()
        self.session = h.open()
        self.alerts: list[codec.Alert] = []
        self.states: list[codec.VesselState] = []
        self._subs = [
            self.session.declare_subscriber(keys.alert(FORMATION.fleet, "F1"), self._on_alert),
            self.session.declare_subscriber(keys.state(FORMATION.fleet, "F1"),
                                            lambda s: self.states.append(codec.decode(s.payload.to_bytes()))),
        ]
        self.running = Running()
        self.running.add(LeaderNode(h.open(), FORMATION, "L1"))
        self.node = VesselNode(h.open(), FORMATION, "F1", self.field, auto_start=True)
        self.node.start()
        assert wait_until(lambda: all(slot.state is not None for slot in self.node.slots.values()), 10.0)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.k = 0

    def _on_alert(self, sample) -> None:
        self.alerts.append(codec.decode(sample.payload.to_bytes()))

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, ("127.0.0.1", int(self.hw.nav.udp.rsplit(":", 1)[1])))

    def nav(self, quality: int = 1) -> None:
        """One NMEA epoch of F1 at its place behind L1, moving at 0.5 m/s; waits until it is in."""
        t = self.k * 0.05
        hull = HullState(-3.0 + 0.5 * t, 0.0, 0.0, 0.5, 0.0, 0.0)
        burst = nmea_burst(codec.Nav("F1", self.k, t, hull, STILL), ORIGIN)
        if quality != 1:
            burst = burst.replace(nmea_write.gga(t % nmea.DAY_S, *_latlon(-3.0 + 0.5 * t)).encode(),
                                  nmea_write.gga(t % nmea.DAY_S, *_latlon(-3.0 + 0.5 * t), quality=quality).encode())
        before = self.field.nav.received
        self.send(burst)
        assert wait_until(lambda: self.field.nav.received >= before + 4, 2.0)
        self.k += 1

    def tick(self, quality: int = 1):
        self.nav(quality)
        return self.node.tick()

    def close(self) -> None:
        self.running.close()
        self.node.shutdown()
        self.field.close()
        self.emulator.stop()
        self.sock.close()


def _latlon(x: float) -> tuple[float, float]:
    import pymap3d

    lat, lon, _ = pymap3d.ned2geodetic(x, 0.0, 0.0, *ORIGIN)
    return float(lat), float(lon)


@pytest.fixture
def boat(tmp_path):
    with hub() as h:
        b = Boat(h, tmp_path)
        try:
            yield b
        finally:
            b.close()


def _ticks_until(boat: Boat, predicate, limit: int = 200) -> bool:
    for _ in range(limit):
        tel = boat.tick()
        if predicate(tel):
            return True
    return False


def test_field_node_drives_the_card_from_nmea(boat):
    assert _ticks_until(boat, lambda tel: tel.mode is Mode.INIT and tel.command.n_rps > 1.0)
    assert wait_until(lambda: boat.states and boat.states[-1].seq == boat.node._seq, 2.0)
    state = boat.states[-1].state
    assert state.x == pytest.approx(-3.0 + 0.5 * (boat.k - 1) * 0.05, abs=0.01)
    assert state.u == pytest.approx(0.5, abs=1e-3) and abs(state.v) < 1e-3
    assert wait_until(lambda: boat.emulator.pulses.get(0, 1528.0) < 1527.0, 1.0)  # eq 1: faster is shorter
    # NMEA gives no accelerations of its own (they are differenced from the velocities), so the rates
    # are used as measured: the filter of vessel.control.smoothing would only add lag to them.
    fix = boat.field.read()
    assert fix is not None and not fix.accel_measured
    assert boat.node.controller.smoother is not None and boat.node.controller.smoother._last is None


def test_unplugged_card_is_failsafe_and_replugged_card_is_neutral_first(boat):
    assert _ticks_until(boat, lambda tel: tel.mode is Mode.INIT and tel.command.n_rps > 1.0)
    boat.emulator.close()
    assert wait_until(lambda: not boat.field.card.connected, 1.0)
    tel = boat.tick()
    assert tel.mode is Mode.FAILSAFE and tel.reason == "servo card not answering"
    assert tel.command.n_rps == 0.0
    assert wait_until(lambda: any(a.code == "hardware" and a.level == "error" and "servo card" in a.text
                                  for a in boat.alerts), 2.0)
    mark = len(boat.emulator.frames_since())
    boat.emulator.reopen()
    assert wait_until(lambda: boat.field.card.connected, 1.0), "no reconnect within 1 s"
    assert wait_until(lambda: len(boat.emulator.frames_since(mark)) >= 2, 1.0)
    first = boat.emulator.frames_since(mark)[:2]
    assert [(f.channel, f.pulse_us) for f in first] == [(0, 1528.0), (1, 1506.0)]
    assert _ticks_until(boat, lambda tel: tel.mode is Mode.INIT)
    assert wait_until(lambda: any(a.code == "hardware" and a.level == "info" for a in boat.alerts), 2.0)


def test_receiver_without_a_fix_gives_no_state_and_an_alert(boat):
    assert _ticks_until(boat, lambda tel: tel.mode is Mode.INIT)
    assert wait_until(lambda: boat.states and boat.states[-1].seq == boat.node._seq, 2.0)
    n_states, seq = len(boat.states), boat.node._seq
    for _ in range(5):
        tel = boat.tick(quality=0)
    assert tel.mode is Mode.FAILSAFE and tel.reason == "navigation invalid"
    assert boat.node.hardware.read() is None
    assert wait_until(lambda: any(a.code == "hardware" and "fix" in a.text for a in boat.alerts), 2.0)
    boat.tick()  # a fix again: its state is the next one anybody sees
    assert wait_until(lambda: len(boat.states) > n_states, 2.0)
    assert [st.seq for st in boat.states[n_states:]] == [seq + 6]  # no state without a fix
    assert _ticks_until(boat, lambda tel: tel.mode is Mode.INIT)


def test_random_bytes_on_the_nav_port_and_the_serial_line_never_stop_the_node(boat):
    rng = random.Random(3)
    assert _ticks_until(boat, lambda tel: tel.mode is Mode.INIT)
    for i in range(300):
        boat.send(bytes(rng.randrange(256) for _ in range(rng.randrange(0, 200))))
        if i % 3 == 0:
            boat.send(b"$GPGGA," + bytes(rng.randrange(32, 127) for _ in range(40)) + b"\r\n")
        boat.emulator.inject(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 32))))
    assert wait_until(lambda: boat.field.nav.rejected >= 300, 3.0)
    assert _ticks_until(boat, lambda tel: tel.mode is Mode.INIT and tel.command.n_rps > 1.0)
    assert boat.field.card.connected and boat.field.nav._thread is not None and boat.field.nav._thread.is_alive()


def test_hardware_file_for_the_paper_boat_loads_and_bad_keys_are_one_sentence(tmp_path):
    from importlib import resources

    with resources.as_file(resources.files("vessel").joinpath("data/boat.toml")) as path:
        hw = load_hardware(path)
    assert (hw.card.protocol, hw.card.motor_channel, hw.card.rudder_channel) == ("maestro", 0, 1)
    assert hw.card.calibration.esc_cubic == (-0.0002, 0.03, -2.66, 1528.0)
    bad = tmp_path / "bad.toml"
    for text, key in (('[card]\nprotocl = "maestro"\n', "card.protocl"),
                      ('[card.channels]\nmotor = 1\nrudder = 1\n', "card.channels.rudder"),
                      ('[card]\nprotocol = "minissc"\n[card.switch]\nsource = "maestro-input"\n', "card.switch.source"),
                      ('[nav]\nudp = "nowhere"\n', "nav.udp"),
                      ('[card.motor]\nmin_us = "low"\n', "card.motor.min_us"),
                      ('[card.motor]\nmax_us = 1500.0\n', "card.motor.esc_cubic"),
                      ('[card.rudder]\nus_per_deg = 0.0\n', "card.rudder.us_per_deg"),
                      ('[card.rudder]\ncentre_us = 2100.0\n', "card.rudder.centre_us")):
        bad.write_text(text)
        with pytest.raises(InputError) as err:
            load_hardware(bad)
        assert f"key '{key}'" in str(err.value) and str(bad) in str(err.value)
        assert str(err.value).count(".") >= 1 and "\n" not in str(err.value)


def test_field_origin_comes_from_the_hardware_file_or_the_formation():
    hw = HardwareConfig("b", CardConfig(), NavConfig())
    with pytest.raises(InputError, match="geodetic origin"):
        field_origin(FORMATION, hw)
    assert field_origin(replace(FORMATION, origin=(46.5, 7.25)), hw) == (46.5, 7.25, 0.0)
    assert field_origin(FORMATION, replace(hw, nav=replace(hw.nav, origin=ORIGIN))) == ORIGIN


def test_vessel_run_field_without_hw_is_one_sentence(capsys):
    from swarm.cli import main

    assert main(["vessel", "run", "--formation", "formation_config/examples/paper-straight.toml", "--id", "F1",
                 "--io", "field"]) != 0
    assert "--io field needs --hw" in capsys.readouterr().err




def _nav_burst(k: int) -> bytes:
    t = 0.05 * k
    return nmea_burst(codec.Nav("F1", k, t, HullState(10.0 + 0.5 * t, -2.0, 0.0, 0.5, 0.0, 0.0), STILL), ORIGIN)


def test_nmea_over_a_serial_line_gives_the_state(tmp_path):
    import os
    import tty

    from vessel.hw.nav import NavInput

    master, slave = os.openpty()
    tty.setraw(slave)
    nav = NavInput(NavConfig(source="nmea-serial", port=os.ttyname(slave), baud=4800), ORIGIN)
    nav.start()
    try:
        got: list = []

        def fresh_solution(k: int) -> bool:
            # Taken the moment it is complete: on a loaded machine a later look may find it over 0.5 s old.
            solution = nav.solution()
            if solution is not None and abs(solution[0].x - (10.0 + 0.5 * 0.05 * k)) < 0.01:
                got[:] = [solution]
                return True
            return False

        seen: list[int] = []  # the bursts whose solution was read
        for k in range(40):
            got.clear()
            os.write(master, _nav_burst(k)[:37])  # split mid-sentence: the reader must reassemble
            os.write(master, _nav_burst(k)[37:] + (b"\xff\x00garbage\r\n" if k % 5 == 0 else b""))
            if k == 0:
                continue  # the first bursts may be cut or dropped: they can arrive while the port opens
            if wait_until(lambda k=k: fresh_solution(k), 5.0):
                seen.append(k)
                if len(seen) > 5:
                    break
        assert got, nav.problem
        state, _ = got[0]
        # Every sentence from the first burst read onwards was taken (4 a burst, the position last).
        assert state.y == pytest.approx(-2.0, abs=0.01) and nav.received >= 4 * (k - seen[0] + 1)
        assert nav.rejected >= 1
    finally:
        nav.stop()
        os.close(master)
        os.close(slave)


@pytest.mark.parametrize("ins, from_file", [(False, False), (True, False), (False, True)])
def test_hw_nav_monitor_prints_the_decoded_state(ins, from_file, tmp_path):
    """From --udp (NMEA or --ins packets), or from the hardware file's [nav] alone."""
    import subprocess
    import sys

    from vessel.hw.ins import InsPacket, pack_ins

    port = free_udp_port()
    where = ["--udp", f"127.0.0.1:{port}"]
    if from_file:
        boat = tmp_path / "boat.toml"
        boat.write_text((ROOT / "vessel" / "data" / "boat.toml").read_text()
                        .replace('udp = "0.0.0.0:10110"', f'udp = "127.0.0.1:{port}"'))
        where = ["--hw", str(boat)]
    argv = [sys.executable, "-m", "swarm", "hw", "nav", "monitor", *where,
            "--origin", "47,8", "--seconds", "2.5", "--rate-hz", "10", *(["--ins"] if ins else [])]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        k = 0
        while proc.poll() is None and k < 400:
            if ins:
                lat, lon = _latlon(10.0)
                sock.sendto(pack_ins(InsPacket(0.05 * k, True, lat, lon, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0)),
                            ("127.0.0.1", port))
            else:
                sock.sendto(_nav_burst(k), ("127.0.0.1", port))
            sock.sendto(b"\x00 not navigation", ("127.0.0.1", port))
            k += 1
            wait_until(lambda: proc.poll() is not None, 0.02)
        out, err = proc.communicate(timeout=10)
    finally:
        sock.close()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    lines = out.splitlines()
    assert any(line.startswith("x ") and "heading" in line for line in lines), out
    assert "rejected 0" not in lines[-1]
    assert f"navigation: {'ins' if ins else 'nmea'}-udp on 127.0.0.1:{port}" in err


def test_vessel_run_io_field_moves_the_boat_and_leaves_it_neutral_on_ctrl_c(tmp_path):
    import signal

    from tests.zenoh_helpers import spawn_swarm, stop_process

    paper = FORMATION_FILE
    link = tmp_path / "ssc0"
    udp = free_udp_port()
    hw_file = tmp_path / "boat.toml"
    hw_file.write_text(f'[card]\nport = "{link}"\n[nav]\nudp = "127.0.0.1:{udp}"\n'
                       f'origin = {{ lat = {ORIGIN[0]}, lon = {ORIGIN[1]} }}\n')
    params = PAPER.vessel("F1").settings.params
    emulator = PtyCard(link, CardConfig(port=str(link)), params.max_rps, params.rudder_limit_rad)
    emulator.start()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with hub() as h:
        running = Running()
        for leader in ("L1", "L2"):
            running.add(LeaderNode(h.open(), PAPER, leader))
        proc = spawn_swarm("vessel", "run", "--formation", str(paper), "--id", "F1", "--io", "field",
                           "--hw", str(hw_file), "--auto-start", "--connect", h.endpoint)
        try:
            s0 = _steady_f1()
            k = 0

            def moving() -> bool:
                nonlocal k
                t = 0.05 * k
                nav = codec.Nav("F1", k, t, HullState(s0[0] + 0.5 * t, s0[1], 0.0, 0.5, 0.0, 0.0), STILL)
                sock.sendto(nmea_burst(nav, ORIGIN), ("127.0.0.1", udp))
                k += 1
                return emulator.pulses.get(0, 1528.0) < 1500.0  # eq 1: thrust means a shorter pulse

            assert wait_until(moving, 30.0, 0.05), proc.stderr.read1().decode() if proc.poll() is not None else ""
            proc.send_signal(signal.SIGINT)
            assert proc.wait(timeout=10) == 0
            frames = emulator.frames_since()
            assert [(f.channel, f.pulse_us) for f in frames[-2:]] == [(0, 1528.0), (1, 1506.0)]
            assert emulator.pulses == {0: 1528.0, 1: 1506.0}
        finally:
            stop_process(proc)
            running.close()
            sock.close()
            emulator.stop()


def _steady_f1() -> tuple[float, float]:
    from formation_config.steady import steady_at

    s = steady_at(PAPER, 0.0)["F1"]
    return s.cg[0], s.cg[1]


def test_a_growing_age_raises_one_alert_not_one_a_tick(boat):
    assert _ticks_until(boat, lambda tel: tel.mode is Mode.INIT)
    # no more navigation: the position ages past max_age_s and keeps ageing every tick
    assert wait_until(lambda: boat.field.read() is None, 2.0)
    texts: set[str] = set()
    for _ in range(20000):  # tick until the problem has been worded with at least four different ages
        boat.node.tick()
        texts.add(boat.field.nav.problem)
        if len(texts) >= 4:
            break
    assert len(texts) >= 4, texts
    assert wait_until(lambda: any(a.code == "hardware" and "old" in a.text for a in boat.alerts), 2.0)
    boat.tick()
    assert wait_until(lambda: any(a.code == "hardware" and a.level == "info" for a in boat.alerts), 2.0)
    stale = [a for a in boat.alerts if a.code == "hardware" and a.level == "warning" and "old" in a.text]
    assert len(stale) == 1, [a.text for a in stale]


def test_a_fault_over_between_two_ticks_is_still_seen(boat):
    assert _ticks_until(boat, lambda tel: tel.mode is Mode.INIT)
    card = boat.field.card
    with card._lock:
        card._fault("write failed (test)")  # as a failed write would, then the card comes straight back
    assert wait_until(lambda: card.connected, 1.0)
    tel = boat.tick()
    assert tel.mode is Mode.FAILSAFE and tel.reason == "servo card not answering"
    assert _ticks_until(boat, lambda tel: tel.mode is Mode.INIT)


def test_one_listener_per_navigation_port():
    from vessel.hw.nav import NavInput

    port = free_udp_port()
    first = NavInput(NavConfig(udp=f"127.0.0.1:{port}"), ORIGIN)
    first.start()
    try:
        with pytest.raises(OSError, match="cannot listen"):
            NavInput(NavConfig(udp=f"127.0.0.1:{port}"), ORIGIN).start()
    finally:
        first.stop()


def test_nav_monitor_refuses_a_rate_of_zero(capsys):
    from swarm.cli import main

    assert main(["hw", "nav", "monitor", "--udp", "127.0.0.1:1", "--origin", "47,8", "--rate-hz", "0"]) == 2
    assert "--rate-hz must be a positive number" in capsys.readouterr().err
    assert main(["hw", "nav", "monitor", "--origin", "47,8"]) == 2
    assert "give --hw FILE (its [nav] says where navigation comes from)" in capsys.readouterr().err
    assert main(["hw", "nav", "monitor", "--udp", "127.0.0.1:1", "--port", "/dev/null"]) == 2
    assert "not both" in capsys.readouterr().err
