"""The hardware file (`boat.toml`): which card, which channels, which calibration, which navigation.

Every key is checked: an unknown key, a wrong type or an out-of-range value raises
`HardwareFileError`, one sentence naming the key and the file (a file with several problems: one
error listing each, with its key). The documented file for the paper's
boat is `vessel/data/boat.toml` (docs/field.md explains each key).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vessel.errors import InputError, UserFileError
from vessel.hw.mavlink_config import MavlinkConfig, mavlink_of
from vessel.model.pulse import PAPER_CALIBRATION, PulseCalibration
from vessel.userfile import NO_TABLE, TomlReader, parse_user_toml, read_user_file

PROTOCOLS = ("maestro", "minissc")
SWITCH_SOURCES = ("none", "maestro-input", "fixed-manual")
NAV_SOURCES = ("nmea-udp", "nmea-serial", "ins-udp")


class HardwareFileError(UserFileError):
    """A hardware file cannot be used."""

    kind = "hardware file"


@dataclass(frozen=True, slots=True)
class SwitchConfig:
    """Where the manual / computer switch is read. `maestro-input`: a Maestro input channel whose
    reading (0-1023) at or above `threshold` means `manual_when` = "high" is manual."""

    source: str = "none"
    channel: int = 5
    threshold: int = 512
    manual_when: str = "high"


@dataclass(frozen=True, slots=True)
class CardConfig:
    port: str = "/dev/ttyACM0"
    protocol: str = "maestro"
    baud: int = 115200
    motor_channel: int = 0
    rudder_channel: int = 1
    calibration: PulseCalibration = PAPER_CALIBRATION
    motor_min_us: float = 1000.0
    motor_max_us: float = 2000.0
    rudder_min_us: float = 1000.0
    rudder_max_us: float = 2000.0
    keepalive_hz: float = 20.0
    reconnect_min_s: float = 0.05
    reconnect_max_s: float = 0.5
    write_timeout_s: float = 0.2
    command_timeout_s: float = 0.5
    minissc_neutral_us: float = 1500.0
    minissc_range_us: float = 500.0
    switch: SwitchConfig = field(default_factory=SwitchConfig)


@dataclass(frozen=True, slots=True)
class NavConfig:
    source: str = "nmea-udp"
    udp: str = "0.0.0.0:10110"
    port: str = "/dev/ttyUSB0"
    baud: int = 4800
    max_age_s: float = 0.5
    min_quality: int = 1
    accel_tau_s: float = 0.2
    origin: tuple[float, float, float] | None = None  # lat, lon, alt; else the formation's [origin]


@dataclass(frozen=True, slots=True)
class HardwareConfig:
    name: str
    card: CardConfig
    nav: NavConfig
    source: str = ""
    mavlink: MavlinkConfig = field(default_factory=MavlinkConfig)  # an ArduPilot autopilot (--io mavlink)


_CARD = CardConfig()  # the defaults (slots classes keep no class-level defaults)
_NAV = NavConfig()
_CARD_KEYS = ("port", "protocol", "baud", "keepalive_hz", "reconnect_min_s", "reconnect_max_s",
              "write_timeout_s", "command_timeout_s", "channels", "motor", "rudder", "minissc", "switch")


def hardware_from_mapping(data: Mapping[str, Any], source: str) -> HardwareConfig:
    """The hardware file's settings; a file with several problems names every one (each key is read
    on its own, the checks across keys follow once each key is sound)."""
    r = TomlReader(source, HardwareFileError)
    with r.gather():
        r.only(data, ("name", "card", "nav", "mavlink"))
    name = r.gathered(lambda: r.string(data, "name", "", Path(source).stem or "boat", empty=False), "boat")
    card, calibration = _card_of(r, data)
    nav = _nav_of(r, data)
    mavlink = mavlink_of(r, data)
    r.finish()
    _check_across_keys(r, card, calibration)
    return HardwareConfig(name, card, nav, source, mavlink)


def _card_of(r: TomlReader, data: Mapping[str, Any]) -> tuple[CardConfig, PulseCalibration]:
    """The `[card]` table: the card, its channels, its pulse maps and its manual switch."""
    g = r.gathered
    c = g(lambda: r.table(data, "card", "", _CARD_KEYS), NO_TABLE)
    ch = g(lambda: r.table(c, "channels", "card.", ("motor", "rudder")), NO_TABLE)
    motor = g(lambda: r.table(c, "motor", "card.", ("min_us", "max_us", "esc_cubic")), NO_TABLE)
    rudder = g(lambda: r.table(c, "rudder", "card.", ("min_us", "max_us", "us_per_deg", "centre_us")), NO_TABLE)
    mini = g(lambda: r.table(c, "minissc", "card.", ("neutral_us", "range_us")), NO_TABLE)
    sw = g(lambda: r.table(c, "switch", "card.", ("source", "channel", "threshold", "manual_when")), NO_TABLE)
    cubic = list(PAPER_CALIBRATION.esc_cubic)
    with r.gather():
        cubic = r.numbers(motor, "esc_cubic", "card.motor.", PAPER_CALIBRATION.esc_cubic)
        if len(cubic) != 4:
            cubic = list(PAPER_CALIBRATION.esc_cubic)
            raise r.fail("card.motor.esc_cubic", "must be a list of four numbers [c3, c2, c1, c0] (eq 1).")
    calibration = PulseCalibration(
        (cubic[0], cubic[1], cubic[2], cubic[3]),
        g(lambda: r.number(rudder, "us_per_deg", "card.rudder.", PAPER_CALIBRATION.servo_us_per_deg,
                           at_least=-100, at_most=100), PAPER_CALIBRATION.servo_us_per_deg),
        g(lambda: r.number(rudder, "centre_us", "card.rudder.", PAPER_CALIBRATION.servo_centre_us,
                           at_least=500, at_most=2500), PAPER_CALIBRATION.servo_centre_us))
    pulse = {"at_least": 400.0, "at_most": 2600.0}
    channel = {"at_least": 0, "at_most": 23}
    card = CardConfig(
        port=g(lambda: r.string(c, "port", "card.", _CARD.port, empty=False), _CARD.port),
        protocol=g(lambda: r.string(c, "protocol", "card.", _CARD.protocol, choices=PROTOCOLS), _CARD.protocol),
        baud=g(lambda: r.integer(c, "baud", "card.", _CARD.baud, at_least=300, at_most=4_000_000), _CARD.baud),
        motor_channel=g(lambda: r.integer(ch, "motor", "card.channels.", _CARD.motor_channel, **channel),
                        _CARD.motor_channel),
        rudder_channel=g(lambda: r.integer(ch, "rudder", "card.channels.", _CARD.rudder_channel, **channel),
                         _CARD.rudder_channel),
        calibration=calibration,
        motor_min_us=g(lambda: r.number(motor, "min_us", "card.motor.", _CARD.motor_min_us, **pulse),
                       _CARD.motor_min_us),
        motor_max_us=g(lambda: r.number(motor, "max_us", "card.motor.", _CARD.motor_max_us, **pulse),
                       _CARD.motor_max_us),
        rudder_min_us=g(lambda: r.number(rudder, "min_us", "card.rudder.", _CARD.rudder_min_us, **pulse),
                        _CARD.rudder_min_us),
        rudder_max_us=g(lambda: r.number(rudder, "max_us", "card.rudder.", _CARD.rudder_max_us, **pulse),
                        _CARD.rudder_max_us),
        keepalive_hz=g(lambda: r.number(c, "keepalive_hz", "card.", _CARD.keepalive_hz, at_least=1.0,
                                        at_most=200.0), _CARD.keepalive_hz),
        reconnect_min_s=g(lambda: r.number(c, "reconnect_min_s", "card.", _CARD.reconnect_min_s, at_least=0.01,
                                           at_most=10.0), _CARD.reconnect_min_s),
        reconnect_max_s=g(lambda: r.number(c, "reconnect_max_s", "card.", _CARD.reconnect_max_s, at_least=0.01,
                                           at_most=60.0), _CARD.reconnect_max_s),
        write_timeout_s=g(lambda: r.number(c, "write_timeout_s", "card.", _CARD.write_timeout_s, at_least=0.01,
                                           at_most=5.0), _CARD.write_timeout_s),
        command_timeout_s=g(lambda: r.number(c, "command_timeout_s", "card.", _CARD.command_timeout_s,
                                             at_least=0.05, at_most=10.0), _CARD.command_timeout_s),
        minissc_neutral_us=g(lambda: r.number(mini, "neutral_us", "card.minissc.", 1500.0, **pulse), 1500.0),
        minissc_range_us=g(lambda: r.number(mini, "range_us", "card.minissc.", 500.0, at_least=10.0,
                                            at_most=1100.0), 500.0),
        switch=SwitchConfig(
            g(lambda: r.string(sw, "source", "card.switch.", "none", choices=SWITCH_SOURCES), "none"),
            g(lambda: r.integer(sw, "channel", "card.switch.", 5, **channel), 5),
            g(lambda: r.integer(sw, "threshold", "card.switch.", 512, at_least=0, at_most=1023), 512),
            g(lambda: r.string(sw, "manual_when", "card.switch.", "high", choices=("high", "low")), "high")))
    return card, calibration


def _nav_of(r: TomlReader, data: Mapping[str, Any]) -> NavConfig:
    """The `[nav]` table: where navigation comes from, how old and how good it may be."""
    g = r.gathered
    n = g(lambda: r.table(data, "nav", "", ("source", "udp", "port", "baud", "max_age_s", "min_quality",
                                            "accel_tau_s", "origin")), NO_TABLE)
    origin = None
    with r.gather():
        if "origin" in n:
            o = r.table(n, "origin", "nav.", ("lat", "lon", "alt"))
            if "lat" not in o or "lon" not in o:
                raise r.fail("nav.origin", "needs lat and lon (degrees).")
            origin = (r.number(o, "lat", "nav.origin.", at_least=-90.0, at_most=90.0),
                      r.number(o, "lon", "nav.origin.", at_least=-180.0, at_most=180.0),
                      r.number(o, "alt", "nav.origin.", 0.0, at_least=-1000.0, at_most=10000.0))
    nav = NavConfig(
        source=g(lambda: r.string(n, "source", "nav.", _NAV.source, choices=NAV_SOURCES), _NAV.source),
        udp=g(lambda: r.string(n, "udp", "nav.", _NAV.udp, empty=False), _NAV.udp),
        port=g(lambda: r.string(n, "port", "nav.", _NAV.port, empty=False), _NAV.port),
        baud=g(lambda: r.integer(n, "baud", "nav.", _NAV.baud, at_least=300, at_most=4_000_000), _NAV.baud),
        max_age_s=g(lambda: r.number(n, "max_age_s", "nav.", _NAV.max_age_s, at_least=0.01, at_most=10.0),
                    _NAV.max_age_s),
        min_quality=g(lambda: r.integer(n, "min_quality", "nav.", _NAV.min_quality, at_least=0, at_most=9),
                      _NAV.min_quality),
        accel_tau_s=g(lambda: r.number(n, "accel_tau_s", "nav.", _NAV.accel_tau_s, at_least=0.0, at_most=10.0),
                      _NAV.accel_tau_s),
        origin=origin)
    with r.gather():
        if nav.source.endswith("udp"):
            parse_host_port(nav.udp, "nav.udp", r)
    return nav


def _check_across_keys(r: TomlReader, card: CardConfig, calibration: PulseCalibration) -> None:
    """The rules that tie keys together, each reported (all of them at once) once every key is sound."""
    with r.gather():
        for lo_key, hi_key, lo, hi in (("motor.min_us", "motor.max_us", card.motor_min_us, card.motor_max_us),
                                       ("rudder.min_us", "rudder.max_us", card.rudder_min_us, card.rudder_max_us)):
            if lo >= hi:
                raise r.fail(f"card.{lo_key}", f"is {lo:g} but must be below card.{hi_key} ({hi:g}).")
    with r.gather():
        if card.motor_channel == card.rudder_channel:
            raise r.fail("card.channels.rudder", f"is {card.rudder_channel}, the same channel as the motor.")
    with r.gather():
        if card.switch.source == "maestro-input" and card.protocol != "maestro":
            raise r.fail("card.switch.source", "is 'maestro-input' but the card speaks Mini SSC, which cannot "
                         "report.")
    with r.gather():
        if card.reconnect_min_s > card.reconnect_max_s:
            raise r.fail("card.reconnect_min_s", "must not exceed card.reconnect_max_s.")
    with r.gather():
        if abs(calibration.servo_us_per_deg) < 0.1:
            raise r.fail("card.rudder.us_per_deg", f"is {calibration.servo_us_per_deg:g}: eq 2 needs a slope, "
                         "or the rudder cannot be steered.")
    rest_motor, rest_rudder = calibration.esc_cubic[3], calibration.servo_centre_us  # eq 1 at n = 0, eq 2 at 0
    with r.gather():
        if not card.motor_min_us <= rest_motor <= card.motor_max_us:
            raise r.fail("card.motor.esc_cubic", f"puts the motor's rest at {rest_motor:g} us, outside card.motor "
                         f"[{card.motor_min_us:g}, {card.motor_max_us:g}] us: neutral would not stop the propeller.")
    with r.gather():
        if not card.rudder_min_us <= rest_rudder <= card.rudder_max_us:
            raise r.fail("card.rudder.centre_us", f"is {rest_rudder:g} us, outside card.rudder "
                         f"[{card.rudder_min_us:g}, {card.rudder_max_us:g}] us: neutral would not centre the "
                         "rudder.")
    r.finish()


def parse_host_port(text: str, key: str = "address", reader: TomlReader | None = None) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        problem = f"is '{text}' but must be HOST:PORT (for example 127.0.0.1:10110)."
        if reader is not None:
            raise reader.fail(key, problem)
        raise InputError(f"{key} {problem}")
    return host.strip("[]"), int(port)


def parse_hardware(text: str, source: str) -> HardwareConfig:
    return hardware_from_mapping(parse_user_toml(text, source, HardwareFileError), source)


def load_hardware(path: str | Path) -> HardwareConfig:
    path = Path(path)
    return parse_hardware(read_user_file(path, HardwareFileError), str(path))
