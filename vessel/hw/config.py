"""The hardware file (`boat.toml`): which card, which channels, which calibration, which navigation.

Every key is checked: an unknown key, a wrong type or an out-of-range value raises
`HardwareFileError`, one sentence naming the key and the file. The documented file for the paper's
boat is `vessel/data/boat.toml` (docs/field.md explains each key).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vessel.errors import InputError, UserFileError
from vessel.model.pulse import PAPER_CALIBRATION, PulseCalibration
from vessel.userfile import parse_user_toml, read_user_file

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


class _Reader:
    def __init__(self, path: str) -> None:
        self.path = path

    def fail(self, key: str | None, problem: str) -> HardwareFileError:
        return HardwareFileError(self.path, key, problem)

    def table(self, data: Mapping[str, Any], key: str, known: tuple[str, ...]) -> Mapping[str, Any]:
        value = data.get(key.rsplit(".", 1)[-1], {})
        if not isinstance(value, Mapping):
            raise self.fail(key, "must be a table.")
        extra = sorted(set(value) - set(known))
        if extra:
            raise self.fail(f"{key}.{extra[0]}", f"is not a known key (known: {', '.join(known)}).")
        return value

    def number(self, data: Mapping[str, Any], key: str, dotted: str, default: float,
               lo: float = -math.inf, hi: float = math.inf) -> float:
        raw = data.get(key, default)
        if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
            raise self.fail(dotted, f"must be a finite number, not {raw!r}.")
        if not lo <= raw <= hi:
            raise self.fail(dotted, f"is {raw:g} but must lie in [{lo:g}, {hi:g}].")
        return float(raw)

    def integer(self, data: Mapping[str, Any], key: str, dotted: str, default: int, lo: int, hi: int) -> int:
        raw = data.get(key, default)
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise self.fail(dotted, f"must be a whole number, not {raw!r}.")
        if not lo <= raw <= hi:
            raise self.fail(dotted, f"is {raw} but must lie in [{lo}, {hi}].")
        return raw

    def text(self, data: Mapping[str, Any], key: str, dotted: str, default: str,
             choices: tuple[str, ...] | None = None) -> str:
        raw = data.get(key, default)
        if not isinstance(raw, str) or not raw:
            raise self.fail(dotted, f"must be a non-empty string, not {raw!r}.")
        if choices is not None and raw not in choices:
            raise self.fail(dotted, f"is '{raw}' but must be one of {', '.join(choices)}.")
        return raw


_CARD = CardConfig()  # the defaults (slots classes keep no class-level defaults)
_NAV = NavConfig()
_CARD_KEYS = ("port", "protocol", "baud", "keepalive_hz", "reconnect_min_s", "reconnect_max_s",
              "write_timeout_s", "command_timeout_s", "channels", "motor", "rudder", "minissc", "switch")


def hardware_from_mapping(data: Mapping[str, Any], source: str) -> HardwareConfig:
    r = _Reader(source)
    extra = sorted(set(data) - {"name", "card", "nav"})
    if extra:
        raise r.fail(extra[0], "is not a known section (known: name, card, nav).")
    name = r.text(data, "name", "name", Path(source).stem or "boat")
    c = r.table(data, "card", _CARD_KEYS)
    ch = r.table(c, "card.channels", ("motor", "rudder"))
    motor = r.table(c, "card.motor", ("min_us", "max_us", "esc_cubic"))
    rudder = r.table(c, "card.rudder", ("min_us", "max_us", "us_per_deg", "centre_us"))
    mini = r.table(c, "card.minissc", ("neutral_us", "range_us"))
    sw = r.table(c, "card.switch", ("source", "channel", "threshold", "manual_when"))
    cubic_raw = motor.get("esc_cubic", list(PAPER_CALIBRATION.esc_cubic))
    if not isinstance(cubic_raw, list) or len(cubic_raw) != 4:
        raise r.fail("card.motor.esc_cubic", "must be a list of four numbers [c3, c2, c1, c0] (eq 1).")
    cubic = tuple(r.number({"c": v}, "c", "card.motor.esc_cubic", 0.0) for v in cubic_raw)
    calibration = PulseCalibration(
        (cubic[0], cubic[1], cubic[2], cubic[3]),
        r.number(rudder, "us_per_deg", "card.rudder.us_per_deg", PAPER_CALIBRATION.servo_us_per_deg, -100, 100),
        r.number(rudder, "centre_us", "card.rudder.centre_us", PAPER_CALIBRATION.servo_centre_us, 500, 2500))
    pulse = (400.0, 2600.0)
    card = CardConfig(
        port=r.text(c, "port", "card.port", _CARD.port),
        protocol=r.text(c, "protocol", "card.protocol", _CARD.protocol, PROTOCOLS),
        baud=r.integer(c, "baud", "card.baud", _CARD.baud, 300, 4_000_000),
        motor_channel=r.integer(ch, "motor", "card.channels.motor", _CARD.motor_channel, 0, 23),
        rudder_channel=r.integer(ch, "rudder", "card.channels.rudder", _CARD.rudder_channel, 0, 23),
        calibration=calibration,
        motor_min_us=r.number(motor, "min_us", "card.motor.min_us", _CARD.motor_min_us, *pulse),
        motor_max_us=r.number(motor, "max_us", "card.motor.max_us", _CARD.motor_max_us, *pulse),
        rudder_min_us=r.number(rudder, "min_us", "card.rudder.min_us", _CARD.rudder_min_us, *pulse),
        rudder_max_us=r.number(rudder, "max_us", "card.rudder.max_us", _CARD.rudder_max_us, *pulse),
        keepalive_hz=r.number(c, "keepalive_hz", "card.keepalive_hz", _CARD.keepalive_hz, 1.0, 200.0),
        reconnect_min_s=r.number(c, "reconnect_min_s", "card.reconnect_min_s", _CARD.reconnect_min_s,
                                 0.01, 10.0),
        reconnect_max_s=r.number(c, "reconnect_max_s", "card.reconnect_max_s", _CARD.reconnect_max_s,
                                 0.01, 60.0),
        write_timeout_s=r.number(c, "write_timeout_s", "card.write_timeout_s", _CARD.write_timeout_s,
                                 0.01, 5.0),
        command_timeout_s=r.number(c, "command_timeout_s", "card.command_timeout_s", _CARD.command_timeout_s,
                                   0.05, 10.0),
        minissc_neutral_us=r.number(mini, "neutral_us", "card.minissc.neutral_us", 1500.0, *pulse),
        minissc_range_us=r.number(mini, "range_us", "card.minissc.range_us", 500.0, 10.0, 1100.0),
        switch=SwitchConfig(
            r.text(sw, "source", "card.switch.source", "none", SWITCH_SOURCES),
            r.integer(sw, "channel", "card.switch.channel", 5, 0, 23),
            r.integer(sw, "threshold", "card.switch.threshold", 512, 0, 1023),
            r.text(sw, "manual_when", "card.switch.manual_when", "high", ("high", "low"))))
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
    n = r.table(data, "nav", ("source", "udp", "port", "baud", "max_age_s", "min_quality", "accel_tau_s",
                              "origin"))
    origin = None
    if "origin" in n:
        o = r.table(n, "nav.origin", ("lat", "lon", "alt"))
        if "lat" not in o or "lon" not in o:
            raise r.fail("nav.origin", "needs lat and lon (degrees).")
        origin = (r.number(o, "lat", "nav.origin.lat", 0.0, -90.0, 90.0),
                  r.number(o, "lon", "nav.origin.lon", 0.0, -180.0, 180.0),
                  r.number(o, "alt", "nav.origin.alt", 0.0, -1000.0, 10000.0))
    nav = NavConfig(
        source=r.text(n, "source", "nav.source", _NAV.source, NAV_SOURCES),
        udp=r.text(n, "udp", "nav.udp", _NAV.udp),
        port=r.text(n, "port", "nav.port", _NAV.port),
        baud=r.integer(n, "baud", "nav.baud", _NAV.baud, 300, 4_000_000),
        max_age_s=r.number(n, "max_age_s", "nav.max_age_s", _NAV.max_age_s, 0.01, 10.0),
        min_quality=r.integer(n, "min_quality", "nav.min_quality", _NAV.min_quality, 0, 9),
        accel_tau_s=r.number(n, "accel_tau_s", "nav.accel_tau_s", _NAV.accel_tau_s, 0.0, 10.0),
        origin=origin)
    if nav.source.endswith("udp"):
        parse_host_port(nav.udp, "nav.udp", r)
    return HardwareConfig(name, card, nav, source)


def parse_host_port(text: str, key: str = "address", reader: _Reader | None = None) -> tuple[str, int]:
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
