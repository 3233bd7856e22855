"""The servo switch card: frames against hand-computed bytes, the decoder, the driver on a pty
(neutral on open and stop, keep-alive, fault and reconnect, the manual switch) and `swarm hw ssc`."""

from __future__ import annotations

import math
import os
import random
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_harness.card_emulator import PtyCard
from tests.zenoh_helpers import ROOT, wait_until
from vessel.hw.config import CardConfig, SwitchConfig
from vessel.hw.frames import (
    FrameDecoder,
    FrameError,
    GetPosition,
    MiniSsc,
    SetTarget,
    maestro_get_position,
    maestro_set_target,
    minissc_frame,
    minissc_position,
    minissc_pulse_us,
)
from vessel.hw.ssc import ServoCard, command_frames, pulses
from vessel.model.params import paper_boat

BOAT = paper_boat()


def test_maestro_frames_match_hand_computed_bytes():
    assert maestro_set_target(0, 1500.0).hex(" ") == "84 00 70 2e"  # 6000 = 0b0101110_1110000
    assert maestro_set_target(1, 1000.0).hex(" ") == "84 01 20 1f"  # 4000 = 0x0FA0
    assert maestro_set_target(5, 1528.0).hex(" ") == "84 05 60 2f"  # 6112 = 47 * 128 + 96
    assert maestro_get_position(5) == b"\x90\x05"
    assert minissc_frame(0, 127) == b"\xff\x00\x7f"
    with pytest.raises(FrameError, match="channel 24"):
        maestro_set_target(24, 1500.0)
    with pytest.raises(FrameError, match="does not fit"):
        maestro_set_target(0, 5000.0)


def test_pulses_are_eq_1_and_eq_2():
    card = CardConfig()
    p = pulses(card, 0.0, 0.0, BOAT.max_rps, BOAT.rudder_limit_rad)
    assert (p.motor_us, p.rudder_us, p.clamped) == (1528.0, 1506.0, False)
    p = pulses(card, 50.0, math.radians(10.0), BOAT.max_rps, BOAT.rudder_limit_rad)
    assert p.motor_us == pytest.approx(-0.0002 * 50**3 + 0.03 * 50**2 - 2.66 * 50 + 1528, abs=1e-9)  # 1445
    assert p.rudder_us == pytest.approx(16.25 * 10 + 1506, abs=1e-9)
    p = pulses(card, 50.0, math.radians(89.0), BOAT.max_rps, BOAT.rudder_limit_rad)
    assert p.clamped and p.rudder_us == pytest.approx(16.25 * math.degrees(BOAT.rudder_limit_rad) + 1506)
    assert pulses(card, math.nan, 0.3, BOAT.max_rps, BOAT.rudder_limit_rad).motor_us == 1528.0


@given(st.lists(st.tuples(st.integers(0, 23), st.integers(0, 0x3FFF)), max_size=20))
def test_maestro_decoder_inverts_the_encoder(targets):
    data = b"".join(maestro_set_target(ch, q / 4.0) for ch, q in targets)
    assert FrameDecoder().feed(data) == [SetTarget(ch, q) for ch, q in targets]


@given(st.lists(st.tuples(st.integers(0, 254), st.integers(0, 254)), max_size=20))
def test_minissc_decoder_inverts_the_encoder(frames):
    data = b"".join(minissc_frame(ch, pos) for ch, pos in frames)
    assert FrameDecoder().feed(data) == [MiniSsc(ch, pos) for ch, pos in frames]


@given(st.integers(0, 254))
def test_minissc_positions_round_trip(position):
    assert minissc_position(minissc_pulse_us(position, 1500.0, 500.0), 1500.0, 500.0) == position


@given(st.binary(max_size=300), st.integers(0, 23), st.integers(0, 0x3FFF))
def test_decoder_survives_garbage_and_resynchronises(garbage, channel, target):
    decoder = FrameDecoder()
    decoder.feed(garbage)  # never raises
    # A trailing 0xFF in the garbage is a Mini SSC sync and takes the next two bytes, as on a real
    # card: the frames after it may be lost, but the decoder is in step again by the second copy.
    frames = decoder.feed((maestro_set_target(channel, target / 4.0) + maestro_get_position(3)) * 2)
    assert frames[-2:] == [SetTarget(channel, target), GetPosition(3)]


@pytest.fixture
def emulator(tmp_path):
    card = CardConfig(port=str(tmp_path / "ssc0"))
    emu = PtyCard(tmp_path / "ssc0", card, BOAT.max_rps, BOAT.rudder_limit_rad)
    emu.start()
    yield emu
    emu.stop()


def _card(emu: PtyCard, **changes) -> ServoCard:
    return ServoCard(replace(emu.card, **changes), BOAT.max_rps, BOAT.rudder_limit_rad,
                     on_event=lambda level, code, text: events.append((level, code, text)))


events: list[tuple[str, str, str]] = []


def test_card_sends_neutral_on_open_keeps_alive_and_neutral_on_stop(emulator):
    card = _card(emulator)
    assert card.start(wait_s=1.0)
    try:
        assert wait_until(lambda: len(emulator.frames_since()) >= 2, 2.0)
        first = emulator.frames_since()[:2]
        assert [(f.channel, f.pulse_us) for f in first] == [(0, 1528.0), (1, 1506.0)]
        card.command(50.0, math.radians(10.0))
        assert wait_until(lambda: emulator.pulses.get(1) == 1668.5, 2.0)
        mark = len(emulator.frames_since())
        assert wait_until(lambda: len(emulator.frames_since(mark)) >= 6, 2.0)  # resent at 20 Hz
        assert {f.pulse_us for f in emulator.frames_since(mark)} == {1445.0, 1668.5}
    finally:
        card.stop()
    assert wait_until(lambda: emulator.pulses == {0: 1528.0, 1: 1506.0}, 2.0)


def test_unplugged_card_faults_then_reconnects_with_neutral_first(emulator):
    events.clear()
    card = _card(emulator)
    assert card.start(wait_s=1.0)
    try:
        card.command(50.0, math.radians(10.0))
        assert wait_until(lambda: emulator.pulses.get(0) == 1445.0, 2.0)
        emulator.close()
        assert wait_until(lambda: not card.connected, 1.0)
        assert any(code == "ssc.fault" for _, code, _ in events)
        assert "failsafe" in next(t for _, c, t in events if c == "ssc.fault")
        card.command(60.0, 0.2)  # while unplugged: nothing to write, nothing raised
        mark = len(emulator.frames_since())
        emulator.reopen()
        assert wait_until(lambda: card.connected, 1.0), "no reconnect within 1 s"
        assert wait_until(lambda: len(emulator.frames_since(mark)) >= 2, 1.0)
        after = emulator.frames_since(mark)
        assert after[0].at > emulator.reopened_at
        assert [(f.channel, f.pulse_us) for f in after[:2]] == [(0, 1528.0), (1, 1506.0)]
        assert card.reconnects == 1
    finally:
        card.stop()


def test_a_command_not_repeated_decays_to_neutral(emulator):
    events.clear()
    card = _card(emulator, command_timeout_s=0.3)
    assert card.start(wait_s=1.0)
    try:
        commanded = time.monotonic()
        card.command(50.0, math.radians(10.0))
        assert wait_until(lambda: emulator.pulses.get(0) == 1445.0, 1.0)
        assert wait_until(lambda: emulator.pulses == {0: 1528.0, 1: 1506.0}, 2.0)
        assert time.monotonic() - commanded >= 0.3
        assert [c for _, c, _ in events].count("ssc.watchdog") == 1
        assert card.connected  # the line is fine: only the commands stopped
    finally:
        card.stop()


def test_a_card_that_stops_answering_is_a_fault(emulator):
    card = _card(emulator, switch=SwitchConfig(source="maestro-input", channel=5))
    assert card.start(wait_s=1.0)
    try:
        assert wait_until(lambda: emulator.queries >= 2, 2.0)
        emulator.answer = False
        assert wait_until(lambda: card.faults >= 1, 3.0)
        assert "no answer to Get Position" in card.last_fault
    finally:
        card.stop()


def test_manual_switch_read_from_a_maestro_input(emulator):
    events.clear()
    card = _card(emulator, switch=SwitchConfig(source="maestro-input", channel=5, threshold=512))
    assert card.start(wait_s=1.0)
    try:
        assert wait_until(lambda: emulator.queries >= 3, 2.0)
        assert card.manual is False
        emulator.switch_value = 1023
        assert wait_until(lambda: card.manual, 2.0)
        emulator.switch_value = 0
        assert wait_until(lambda: not card.manual, 2.0)
        assert [t for _, c, t in events if c == "ssc.switch"] == ["card switched to manual (radio)",
                                                                   "card switched to computer"]
    finally:
        card.stop()


def test_random_bytes_on_the_line_do_not_stop_the_card(emulator):
    card = _card(emulator, switch=SwitchConfig(source="maestro-input", channel=5))
    assert card.start(wait_s=1.0)
    rng = random.Random(7)
    try:
        for _ in range(50):
            emulator.inject(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64))))
            card.command(rng.uniform(0, 100), rng.uniform(-0.5, 0.5))
        mark = len(emulator.frames_since())
        assert wait_until(lambda: len(emulator.frames_since(mark)) >= 4, 2.0)
        assert card.connected and card.faults == 0
    finally:
        card.stop()


def _swarm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "swarm", *args], capture_output=True, text=True, timeout=60,
                          cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})


@pytest.mark.parametrize("protocol", ["maestro", "minissc"])
def test_hw_ssc_set_writes_exactly_the_eq_1_2_frames(emulator, protocol):
    done = _swarm("hw", "ssc", "set", "--port", str(emulator.link), "--protocol", protocol,
                  "--rpm", "3000", "--rudder-deg", "10", "--seconds", "0.4")
    assert done.returncode == 0, done.stderr
    frames = [(f.channel, f.pulse_us) for f in emulator.frames_since()]
    card = replace(emulator.card, protocol=protocol)
    want = pulses(card, 50.0, math.radians(10.0), BOAT.max_rps, BOAT.rudder_limit_rad)
    rest = pulses(card, 0.0, 0.0, BOAT.max_rps, BOAT.rudder_limit_rad)
    decoded = FrameDecoder().feed(command_frames(card, want) + command_frames(card, rest))

    def pulse(f):
        return f.pulse_us if isinstance(f, SetTarget) else minissc_pulse_us(f.position, 1500.0, 500.0)

    command, neutral = [(f.channel, pulse(f)) for f in decoded[:2]], [(f.channel, pulse(f)) for f in decoded[2:]]
    assert frames[:2] == neutral  # on open
    assert frames[-2:] == neutral  # on exit
    middle = frames[2:-2]
    assert len(middle) >= 4 and set(middle) == set(command)  # the command and its keep-alives, nothing else
    if protocol == "maestro":
        assert command == [(0, 1445.0), (1, 1668.5)]


def test_hw_ssc_set_on_a_missing_port_is_one_sentence(tmp_path):
    done = _swarm("hw", "ssc", "set", "--port", str(tmp_path / "nothing"), "--rpm", "0", "--rudder-deg", "0")
    assert done.returncode != 0
    last = done.stderr.strip().splitlines()[-1]
    assert "Traceback" not in done.stderr
    assert last.startswith("swarm: error: servo card") and "cannot be opened" in last, last


def test_hw_ssc_sweep_moves_the_rudder_through_its_range_then_centres(emulator):
    done = _swarm("hw", "ssc", "sweep", "--port", str(emulator.link), "--period-s", "1.0")
    assert done.returncode == 0, done.stderr
    rudder = [f.pulse_us for f in emulator.frames_since() if f.channel == 1]
    motor = {f.pulse_us for f in emulator.frames_since() if f.channel == 0}
    limit_us = 16.25 * math.degrees(BOAT.rudder_limit_rad)
    assert motor == {1528.0}
    assert max(rudder) > 1506 + 0.9 * limit_us and min(rudder) < 1506 - 0.9 * limit_us
    assert rudder[-1] == 1506.0


def test_pty_link_is_a_stable_name(emulator):
    assert Path(os.readlink(emulator.link)).exists()
