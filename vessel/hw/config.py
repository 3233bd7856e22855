"""The hardware file (`boat.toml`): which card, which channels, which calibration, which navigation.

Every key is checked: an unknown key, a wrong type or an out-of-range value raises
`HardwareFileError`, one sentence naming the key and the file. The documented file for the paper's
boat is `vessel/data/boat.toml` (docs/field.md explains each key).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vessel.errors import InputError, UserFileError
from vessel.model.pulse import PAPER_CALIBRATION, PulseCalibration
from vessel.userfile import TomlReader, parse_user_toml, read_user_file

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


_CARD = CardConfig()  # the defaults (slots classes keep no class-level defaults)
_NAV = NavConfig()
_CARD_KEYS = ("port", "protocol", "baud", "keepalive_hz", "reconnect_min_s", "reconnect_max_s",
              "write_timeout_s", "command_timeout_s", "channels", "motor", "rudder", "minissc", "switch")


def hardware_from_mapping(data: Mapping[str, Any], source: str) -> HardwareConfig:
    r = TomlReader(source, HardwareFileError)
    r.only(data, ("name", "card", "nav"))
    name = r.string(data, "name", "", Path(source).stem or "boat", empty=False)
    c = r.table(data, "card", "", _CARD_KEYS)
    ch = r.table(c, "channels", "card.", ("motor", "rudder"))
    motor = r.table(c, "motor", "card.", ("min_us", "max_us", "esc_cubic"))
    rudder = r.table(c, "rudder", "card.", ("min_us", "max_us", "us_per_deg", "centre_us"))
    mini = r.table(c, "minissc", "card.", ("neutral_us", "range_us"))
    sw = r.table(c, "switch", "card.", ("source", "channel", "threshold", "manual_when"))
    cubic = r.numbers(motor, "esc_cubic", "card.motor.", PAPER_CALIBRATION.esc_cubic)
    if len(cubic) != 4:
        raise r.fail("card.motor.esc_cubic", "must be a list of four numbers [c3, c2, c1, c0] (eq 1).")
    calibration = PulseCalibration(
        (cubic[0], cubic[1], cubic[2], cubic[3]),
        r.number(rudder, "us_per_deg", "card.rudder.", PAPER_CALIBRATION.servo_us_per_deg, at_least=-100, at_most=100),
        r.number(rudder, "centre_us", "card.rudder.", PAPER_CALIBRATION.servo_centre_us, at_least=500, at_most=2500))
    pulse = {"at_least": 400.0, "at_most": 2600.0}
    channel = {"at_least": 0, "at_most": 23}
    card = CardConfig(
        port=r.string(c, "port", "card.", _CARD.port, empty=False),
        protocol=r.string(c, "protocol", "card.", _CARD.protocol, choices=PROTOCOLS),
        baud=r.integer(c, "baud", "card.", _CARD.baud, at_least=300, at_most=4_000_000),
        motor_channel=r.integer(ch, "motor", "card.channels.", _CARD.motor_channel, **channel),
        rudder_channel=r.integer(ch, "rudder", "card.channels.", _CARD.rudder_channel, **channel),
        calibration=calibration,
        motor_min_us=r.number(motor, "min_us", "card.motor.", _CARD.motor_min_us, **pulse),
        motor_max_us=r.number(motor, "max_us", "card.motor.", _CARD.motor_max_us, **pulse),
        rudder_min_us=r.number(rudder, "min_us", "card.rudder.", _CARD.rudder_min_us, **pulse),
        rudder_max_us=r.number(rudder, "max_us", "card.rudder.", _CARD.rudder_max_us, **pulse),
        keepalive_hz=r.number(c, "keepalive_hz", "card.", _CARD.keepalive_hz, at_least=1.0, at_most=200.0),
        reconnect_min_s=r.number(c, "reconnect_min_s", "card.", _CARD.reconnect_min_s, at_least=0.01, at_most=10.0),
        reconnect_max_s=r.number(c, "reconnect_max_s", "card.", _CARD.reconnect_max_s, at_least=0.01, at_most=60.0),
        write_timeout_s=r.number(c, "write_timeout_s", "card.", _CARD.write_timeout_s, at_least=0.01, at_most=5.0),
        command_timeout_s=r.number(c, "command_timeout_s", "card.", _CARD.command_timeout_s,
                                   at_least=0.05, at_most=10.0),
        minissc_neutral_us=r.number(mini, "neutral_us", "card.minissc.", 1500.0, **pulse),
        minissc_range_us=r.number(mini, "range_us", "card.minissc.", 500.0, at_least=10.0, at_most=1100.0),
        switch=SwitchConfig(
            r.string(sw, "source", "card.switch.", "none", choices=SWITCH_SOURCES),
            r.integer(sw, "channel", "card.switch.", 5, **channel),
            r.integer(sw, "threshold", "card.switch.", 512, at_least=0, at_most=1023),
            r.string(sw, "manual_when", "card.switch.", "high", choices=("high", "low"))))
    for lo_key, hi_key, lo, hi in (("motor.min_us", "motor.max_us", card.motor_min_us, card.motor_max_us),
                                   ("rudder.min_us", "rudder.max_us", card.rudder_min_us, card.rudder_max_us)):
        if lo >= hi:
            raise r.fail(f"card.{lo_key}", f"is {lo:g} but must be below card.{hi_key} ({hi:g}).")
    if card.motor_channel == card.rudder_channel:
        raise r.fail("card.channels.rudder", f"is {card.rudder_channel}, the same channel as the motor.")
    if card.switch.source == "maestro-input" and card.protocol != "maestro":
        raise r.fail("card.switch.source", "is 'maestro-input' but the card speaks Mini SSC, which cannot report.")
    if card.reconnect_min_s > card.reconnect_max_s:
        raise r.fail("card.reconnect_min_s", "must not exceed card.reconnect_max_s.")
    if abs(calibration.servo_us_per_deg) < 0.1:
        raise r.fail("card.rudder.us_per_deg", f"is {calibration.servo_us_per_deg:g}: eq 2 needs a slope, "
                     "or the rudder cannot be steered.")
    rest_motor, rest_rudder = calibration.esc_cubic[3], calibration.servo_centre_us  # eq 1 at n = 0, eq 2 at 0
    if not card.motor_min_us <= rest_motor <= card.motor_max_us:
        raise r.fail("card.motor.esc_cubic", f"puts the motor's rest at {rest_motor:g} us, outside card.motor "
                     f"[{card.motor_min_us:g}, {card.motor_max_us:g}] us: neutral would not stop the propeller.")
    if not card.rudder_min_us <= rest_rudder <= card.rudder_max_us:
        raise r.fail("card.rudder.centre_us", f"is {rest_rudder:g} us, outside card.rudder "
                     f"[{card.rudder_min_us:g}, {card.rudder_max_us:g}] us: neutral would not centre the rudder.")
    n = r.table(data, "nav", "", ("source", "udp", "port", "baud", "max_age_s", "min_quality", "accel_tau_s",
                                  "origin"))
    origin = None
    if "origin" in n:
        o = r.table(n, "origin", "nav.", ("lat", "lon", "alt"))
        if "lat" not in o or "lon" not in o:
            raise r.fail("nav.origin", "needs lat and lon (degrees).")
        origin = (r.number(o, "lat", "nav.origin.", at_least=-90.0, at_most=90.0),
                  r.number(o, "lon", "nav.origin.", at_least=-180.0, at_most=180.0),
                  r.number(o, "alt", "nav.origin.", 0.0, at_least=-1000.0, at_most=10000.0))
    nav = NavConfig(
        source=r.string(n, "source", "nav.", _NAV.source, choices=NAV_SOURCES),
        udp=r.string(n, "udp", "nav.", _NAV.udp, empty=False),
        port=r.string(n, "port", "nav.", _NAV.port, empty=False),
        baud=r.integer(n, "baud", "nav.", _NAV.baud, at_least=300, at_most=4_000_000),
        max_age_s=r.number(n, "max_age_s", "nav.", _NAV.max_age_s, at_least=0.01, at_most=10.0),
        min_quality=r.integer(n, "min_quality", "nav.", _NAV.min_quality, at_least=0, at_most=9),
        accel_tau_s=r.number(n, "accel_tau_s", "nav.", _NAV.accel_tau_s, at_least=0.0, at_most=10.0),
        origin=origin)
    if nav.source.endswith("udp"):
        parse_host_port(nav.udp, "nav.udp", r)
    return HardwareConfig(name, card, nav, source)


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
