"""NMEA 0183 navigation sentences: parse, and split a byte stream into lines (encoders: `vessel.hw.nmea_write`).

Pure functions and classes over `bytes` and `str`; the serial and UDP adapters only move bytes.

Sentences understood (any two-letter talker: GP, GN, GL, GA, HE, HC, II, IN ...):

    GGA  fix: UTC time, latitude, longitude, quality (0 = no fix), satellites, HDOP, altitude [m, MSL]
    RMC  recommended minimum: UTC time, status A/V, latitude, longitude, SOG [kn], COG [deg true], date
    VTG  course and speed over ground: COG [deg true], SOG [kn], or [km/h] when the knots field is empty;
         both the NMEA 2.3 form (with T/M/N/K unit letters) and the old four-field form
    HDT  true heading [deg] (gyro compass, GNSS compass)
    ROT  rate of turn [deg/min], positive to starboard, status A/V (gyro compasses send $HEROT with $HEHDT)

Units on the way in: angles in degrees, speeds in m/s (1 kn = 1852/3600 m/s exactly), time of day in
seconds since UTC midnight. Empty fields become None. `NavAssembler` turns sentences into the project's
global NED frame: x North, y East [m] about an origin, heading theta [rad] clockwise from North wrapped to
(-pi, pi], body rates u, v [m/s] and r [rad/s] (see vessel.model.dynamics).

Errors: NmeaError (vessel.errors.InputError, so a ValueError) for every bad sentence or argument;
PacketError (NmeaError) for a bad INS packet (vessel.hw.ins). Each carries one sentence naming what is wrong.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import NoReturn

import pymap3d

from vessel.errors import InputError

KNOT_MPS = 1852.0 / 3600.0  # m/s per knot, exact by definition
MAX_LINE_BYTES = 200  # NMEA allows 82 characters; anything far longer is garbage
DAY_S = 86400.0
WGS84 = pymap3d.Ellipsoid.from_name("wgs84")
SLOW_MPS = 0.05  # below this speed over ground the course is noise: v = 0, u = sog


class NmeaError(InputError):
    """A sentence, line or encoder argument that cannot be used; the message says which and why."""


class PacketError(NmeaError):
    """An INS state packet that cannot be used."""


def checksum(body: str) -> int:
    """XOR of the characters between '$' and '*' (pass exactly those characters)."""
    value = 0
    for char in body:
        value ^= ord(char)
    return value


@dataclass(frozen=True, slots=True)
class GGA:
    """Fix data. time_s [s since UTC midnight], lat/lon [deg, +N/+E], alt_m [m above MSL], quality 0 = no fix."""

    talker: str
    time_s: float | None
    lat_deg: float | None
    lon_deg: float | None
    quality: int
    satellites: int
    hdop: float | None
    alt_m: float | None


@dataclass(frozen=True, slots=True)
class RMC:
    """Recommended minimum. valid: status A (and mode not N); sog [m/s]; cog [deg true]; date 'ddmmyy' or ''."""

    talker: str
    time_s: float | None
    valid: bool
    lat_deg: float | None
    lon_deg: float | None
    sog_mps: float | None
    cog_deg: float | None
    date: str


@dataclass(frozen=True, slots=True)
class VTG:
    """Course [deg true] and speed [m/s] over ground; both None when the mode indicator says N (not valid)."""

    talker: str
    cog_true_deg: float | None
    sog_mps: float | None


@dataclass(frozen=True, slots=True)
class HDT:
    """True heading [deg], clockwise from North."""

    talker: str
    heading_deg: float | None


@dataclass(frozen=True, slots=True)
class ROT:
    """Rate of turn [deg/min], positive = turning to starboard; valid: status A."""

    talker: str
    rate_deg_per_min: float | None
    valid: bool


Sentence = GGA | RMC | VTG | HDT | ROT

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)", re.ASCII)
_INTEGER = re.compile(r"\d+", re.ASCII)
_TIME = re.compile(r"(\d\d)(\d\d)(\d\d(?:\.\d*)?)", re.ASCII)
DATE = re.compile(r"(\d\d)(\d\d)\d\d", re.ASCII)
COORDINATE = {  # axis: (pattern ddmm.mmm / dddmm.mmm, limit [deg], hemispheres +/-)
    "latitude": (re.compile(r"(\d\d)(\d\d(?:\.\d*)?)", re.ASCII), 90.0, "NS"),
    "longitude": (re.compile(r"(\d\d\d)(\d\d(?:\.\d*)?)", re.ASCII), 180.0, "EW"),
}
_ADDRESS = re.compile(r"[A-Z]{5}", re.ASCII)
_HEX2 = re.compile(r"[0-9A-Fa-f]{2}", re.ASCII)


def shorten(text: str, limit: int = 90) -> str:
    shown = "".join(c if " " <= c <= "~" else f"\\x{ord(c):02x}" for c in text[: limit + 1])
    return shown if len(text) <= limit else shown[:limit] + "..."


class _Fields:
    """The fields after the address, with converters that raise NmeaError naming the field."""

    def __init__(self, kind: str, fields: list[str], quoted: str) -> None:
        self.kind = kind
        self.fields = fields
        self.quoted = quoted

    def fail(self, index: int, name: str, why: str) -> NoReturn:
        value = self.fields[index]
        raise NmeaError(f"NMEA {self.kind} field {index + 1} ({name}) '{shorten(value, 20)}' {why} "
                        f"in '{self.quoted}'")

    def number(self, index: int, name: str, lo: float = -math.inf, hi: float = math.inf) -> float | None:
        text = self.fields[index]
        if not text:
            return None
        if not _NUMBER.fullmatch(text) or not math.isfinite(value := float(text)):
            self.fail(index, name, "is not a decimal number")
        if not lo <= value <= hi:
            self.fail(index, name, f"is outside [{lo:g}, {hi:g}]")
        return value

    def integer(self, index: int, name: str, hi: int) -> int:
        text = self.fields[index]
        if not _INTEGER.fullmatch(text):
            self.fail(index, name, "is not a whole number")
        if int(text) > hi:
            self.fail(index, name, f"is above {hi}")
        return int(text)

    def letter(self, index: int, name: str, allowed: str, required: bool = False) -> str:
        text = self.fields[index]
        if (text or required) and (len(text) != 1 or text not in allowed):
            self.fail(index, name, f"is not one of {', '.join(allowed)}")
        return text

    def time(self, index: int) -> float | None:
        text = self.fields[index]
        if not text:
            return None
        match = _TIME.fullmatch(text)
        if match is None:
            self.fail(index, "UTC time", "is not hhmmss.ss")
        hours, minutes, seconds = int(match[1]), int(match[2]), float(match[3])
        if hours >= 24 or minutes >= 60 or seconds >= 61.0:
            self.fail(index, "UTC time", "is not a time of day")
        return hours * 3600.0 + minutes * 60.0 + seconds

    def coordinate(self, index: int, axis: str) -> float | None:
        pattern, limit, hemispheres = COORDINATE[axis]
        text, hemisphere = self.fields[index], self.fields[index + 1]
        if not text and not hemisphere:
            return None
        match = pattern.fullmatch(text)
        if match is None:
            self.fail(index, axis, "is not ddmm.mmm" if axis == "latitude" else "is not dddmm.mmm")
        minutes = float(match[2])
        if minutes >= 60.0:
            self.fail(index, axis, "has minutes of 60 or more")
        value = int(match[1]) + minutes / 60.0
        if value > limit:
            self.fail(index, axis, f"is beyond {limit:g} degrees")
        sign = self.letter(index + 1, f"{axis} hemisphere", hemispheres, required=True)
        return -value if sign == hemispheres[1] else value


def _gga(talker: str, f: _Fields) -> GGA:
    time_s = f.time(0)
    lat, lon = f.coordinate(1, "latitude"), f.coordinate(3, "longitude")
    quality = f.integer(5, "fix quality", 9)
    satellites = f.integer(6, "satellites", 99)
    hdop = f.number(7, "HDOP", 0.0)
    alt = f.number(8, "altitude")
    f.letter(9, "altitude unit", "M")
    f.number(10, "geoid separation")
    f.letter(11, "geoid separation unit", "M")
    f.number(12, "age of differential data", 0.0)
    return GGA(talker, time_s, lat, lon, quality, satellites, hdop, alt)


def _rmc(talker: str, f: _Fields) -> RMC:
    time_s = f.time(0)
    status = f.letter(1, "status", "AV", required=True)
    lat, lon = f.coordinate(2, "latitude"), f.coordinate(4, "longitude")
    sog_kn = f.number(6, "speed over ground", 0.0)
    cog = f.number(7, "course over ground", 0.0, 360.0)
    date = f.fields[8]
    if date and ((m := DATE.fullmatch(date)) is None or not (1 <= int(m[1]) <= 31 and 1 <= int(m[2]) <= 12)):
        f.fail(8, "date", "is not ddmmyy")
    f.number(9, "magnetic variation", 0.0, 180.0)
    f.letter(10, "magnetic variation direction", "EW")
    mode = f.letter(11, "mode", "ADEFMNPRS") if len(f.fields) > 11 else ""
    sog = None if sog_kn is None else sog_kn * KNOT_MPS
    return RMC(talker, time_s, status == "A" and mode != "N", lat, lon, sog, cog, date)


def _vtg(talker: str, f: _Fields) -> VTG:
    if len(f.fields) == 4:  # old form: cog true, cog magnetic, knots, km/h
        magnetic_at, knots_at, kmh_at, mode = 1, 2, 3, ""
    else:
        for index, unit in ((1, "T"), (3, "M"), (5, "N"), (7, "K")):
            f.letter(index, "unit", unit)
        magnetic_at, knots_at, kmh_at = 2, 4, 6
        mode = f.letter(8, "mode", "ADEFMNPRS") if len(f.fields) > 8 else ""
    cog = f.number(0, "true course over ground", 0.0, 360.0)
    f.number(magnetic_at, "magnetic course over ground", 0.0, 360.0)
    knots = f.number(knots_at, "speed over ground [kn]", 0.0)
    kmh = f.number(kmh_at, "speed over ground [km/h]", 0.0)
    sog = knots * KNOT_MPS if knots is not None else (None if kmh is None else kmh / 3.6)
    return VTG(talker, None, None) if mode == "N" else VTG(talker, cog, sog)


def _hdt(talker: str, f: _Fields) -> HDT:
    f.letter(1, "reference", "T")
    return HDT(talker, f.number(0, "heading", 0.0, 360.0))


def _rot(talker: str, f: _Fields) -> ROT:
    status = f.letter(1, "status", "AV", required=True)
    return ROT(talker, f.number(0, "rate of turn"), status == "A")


_Parser = Callable[[str, "_Fields"], Sentence]
_PARSERS: dict[str, tuple[tuple[int, ...], _Parser]] = {  # kind: (numbers of fields after the address, parser)
    "GGA": ((14,), _gga),
    "RMC": ((11, 12, 13), _rmc),  # NMEA 2.0, 2.3 (mode), 4.1 (navigational status)
    "VTG": ((4, 8, 9), _vtg),  # old form, NMEA 2.0, 2.3 (mode)
    "HDT": ((2,), _hdt),
    "ROT": ((2,), _rot),
}


def _as_text(line: bytes | str) -> str:
    if isinstance(line, bytes | bytearray):
        try:
            text = bytes(line).decode("ascii")
        except UnicodeDecodeError as exc:
            shown = shorten(bytes(line).decode("ascii", errors="backslashreplace"))
            raise NmeaError(f"NMEA line '{shown}' has a non-ASCII byte at position {exc.start}") from exc
    elif isinstance(line, str):
        text = line
    else:
        raise NmeaError(f"an NMEA line must be bytes or str, not {type(line).__name__}")
    text = text.strip()
    if not text:
        raise NmeaError("empty NMEA line")
    if len(text) > MAX_LINE_BYTES:
        raise NmeaError(f"NMEA line '{shorten(text)}' is {len(text)} characters long; the limit is "
                        f"{MAX_LINE_BYTES} (NMEA allows 82)")
    if not all(" " <= c <= "~" for c in text):
        raise NmeaError(f"NMEA line '{shorten(text)}' contains characters that are not printable ASCII")
    return text


def parse_sentence(line: bytes | str) -> Sentence:
    """One NMEA line (trailing CR/LF and whitespace allowed) to a sentence; NmeaError for anything else."""
    text = _as_text(line)
    quoted = shorten(text)
    if not text.startswith("$"):
        raise NmeaError(f"NMEA line '{quoted}' does not start with '$'")
    star = text.rfind("*")
    if star < 0:
        raise NmeaError(f"NMEA sentence '{quoted}' has no '*hh' checksum")
    body, given = text[1:star], text[star + 1 :]
    if not _HEX2.fullmatch(given):
        raise NmeaError(f"NMEA sentence '{quoted}' ends in '{shorten(given, 10)}', not a two-digit hex checksum")
    if "$" in body or "*" in body:
        raise NmeaError(f"NMEA sentence '{quoted}' has a stray '$' or '*' (two sentences run together?)")
    if (computed := checksum(body)) != int(given, 16):
        raise NmeaError(f"NMEA checksum mismatch in '{quoted}': computed {computed:02X}, sentence says "
                        f"{given.upper()}")
    address, *fields = body.split(",")
    if not _ADDRESS.fullmatch(address):
        raise NmeaError(f"NMEA sentence '{quoted}' has address '{shorten(address, 10)}'; expected a two-letter "
                        f"talker and a three-letter type such as GPGGA")
    talker, kind = address[:2], address[2:]
    if kind not in _PARSERS:
        raise NmeaError(f"NMEA sentence type {kind} in '{quoted}' is not one of {', '.join(_PARSERS)}")
    counts, parser = _PARSERS[kind]
    if len(fields) not in counts:
        raise NmeaError(f"NMEA {kind} sentence '{quoted}' has {len(fields)} fields; expected "
                        f"{' or '.join(map(str, counts))}")
    return parser(talker, _Fields(kind, fields, quoted))


class LineSplitter:
    """Splits a serial byte stream into lines at LF (CR stripped, empty lines dropped), keeping the tail.

    A line longer than `max_line_bytes` is discarded whole, even when it arrives over several chunks, so
    garbage without line feeds cannot grow memory. `discarded` counts such lines.
    """

    def __init__(self, max_line_bytes: int = MAX_LINE_BYTES) -> None:
        self._max = max_line_bytes
        self._tail = b""
        self._skipping = False  # inside an overlong line whose start was already dropped
        self.discarded = 0

    def feed(self, data: bytes) -> list[bytes]:
        """The complete lines that `data` finishes, without their CR/LF."""
        *pieces, tail = (self._tail + data).split(b"\n")
        lines: list[bytes] = []
        for piece in pieces:
            if self._skipping:
                self._skipping = False
                continue
            line = piece.rstrip(b"\r")
            if len(line) > self._max:
                self.discarded += 1
            elif line:
                lines.append(line)
        if len(tail) > self._max:
            self.discarded += 0 if self._skipping else 1
            self._skipping, tail = True, b""
        self._tail = tail
        return lines
