"""NMEA 0183 navigation sentences and the INS state packet: parse, encode, assemble a HullState.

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
(-pi, pi], body rates u, v [m/s] and r [rad/s] (see vessel.dynamics).

INS UDP state packet, version 1, little-endian `INS_STRUCT` = "<4sBBHddddfffffff", 68 bytes:

    offset size type  field        meaning
      0     4   4s    magic        b"USVI"
      4     1   u8    version      1
      5     1   u8    flags        bit 0 = fix valid; other bits reserved (sent 0, ignored)
      6     2   u16   reserved     sent 0, ignored
      8     8   f64   time_s       sender time [s] (any epoch; staleness is judged on reception)
     16     8   f64   lat_deg      WGS84 latitude [deg], -90..90
     24     8   f64   lon_deg      WGS84 longitude [deg], -180..180
     32     8   f64   heading_deg  true heading [deg], clockwise from North, -360..360
     40     4   f32   alt_m        altitude [m] (same datum as the origin's)
     44     4   f32   u            surge speed [m/s; body frame]
     48     4   f32   v            sway speed [m/s; body frame, positive to starboard]
     52     4   f32   r            yaw rate [rad/s], positive clockwise seen from above
     56     4   f32   u_dot        [m/s^2]
     60     4   f32   v_dot        [m/s^2]
     64     4   f32   r_dot        [rad/s^2]

Errors: NmeaError (vessel.errors.InputError, so a ValueError) for every bad sentence or argument;
PacketError (NmeaError) for a bad INS packet. Each carries one sentence naming what is wrong.
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import NoReturn

import pymap3d

from vessel.dynamics import BodyAcceleration, HullState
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
_DATE = re.compile(r"(\d\d)(\d\d)\d\d", re.ASCII)
_COORDINATE = {  # axis: (pattern ddmm.mmm / dddmm.mmm, limit [deg], hemispheres +/-)
    "latitude": (re.compile(r"(\d\d)(\d\d(?:\.\d*)?)", re.ASCII), 90.0, "NS"),
    "longitude": (re.compile(r"(\d\d\d)(\d\d(?:\.\d*)?)", re.ASCII), 180.0, "EW"),
}
_ADDRESS = re.compile(r"[A-Z]{5}", re.ASCII)
_HEX2 = re.compile(r"[0-9A-Fa-f]{2}", re.ASCII)


def _quote(text: str, limit: int = 90) -> str:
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
        raise NmeaError(f"NMEA {self.kind} field {index + 1} ({name}) '{_quote(value, 20)}' {why} "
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
        pattern, limit, hemispheres = _COORDINATE[axis]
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
    if date and ((m := _DATE.fullmatch(date)) is None or not (1 <= int(m[1]) <= 31 and 1 <= int(m[2]) <= 12)):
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
            shown = _quote(bytes(line).decode("ascii", errors="backslashreplace"))
            raise NmeaError(f"NMEA line '{shown}' has a non-ASCII byte at position {exc.start}") from exc
    elif isinstance(line, str):
        text = line
    else:
        raise NmeaError(f"an NMEA line must be bytes or str, not {type(line).__name__}")
    text = text.strip()
    if not text:
        raise NmeaError("empty NMEA line")
    if len(text) > MAX_LINE_BYTES:
        raise NmeaError(f"NMEA line '{_quote(text)}' is {len(text)} characters long; the limit is "
                        f"{MAX_LINE_BYTES} (NMEA allows 82)")
    if not all(" " <= c <= "~" for c in text):
        raise NmeaError(f"NMEA line '{_quote(text)}' contains characters that are not printable ASCII")
    return text


def parse_sentence(line: bytes | str) -> Sentence:
    """One NMEA line (trailing CR/LF and whitespace allowed) to a sentence; NmeaError for anything else."""
    text = _as_text(line)
    quoted = _quote(text)
    if not text.startswith("$"):
        raise NmeaError(f"NMEA line '{quoted}' does not start with '$'")
    star = text.rfind("*")
    if star < 0:
        raise NmeaError(f"NMEA sentence '{quoted}' has no '*hh' checksum")
    body, given = text[1:star], text[star + 1 :]
    if not _HEX2.fullmatch(given):
        raise NmeaError(f"NMEA sentence '{quoted}' ends in '{_quote(given, 10)}', not a two-digit hex checksum")
    if "$" in body or "*" in body:
        raise NmeaError(f"NMEA sentence '{quoted}' has a stray '$' or '*' (two sentences run together?)")
    if (computed := checksum(body)) != int(given, 16):
        raise NmeaError(f"NMEA checksum mismatch in '{quoted}': computed {computed:02X}, sentence says "
                        f"{given.upper()}")
    address, *fields = body.split(",")
    if not _ADDRESS.fullmatch(address):
        raise NmeaError(f"NMEA sentence '{quoted}' has address '{_quote(address, 10)}'; expected a two-letter "
                        f"talker and a three-letter type such as GPGGA")
    talker, kind = address[:2], address[2:]
    if kind not in _PARSERS:
        raise NmeaError(f"NMEA sentence type {kind} in '{quoted}' is not one of {', '.join(_PARSERS)}")
    counts, parser = _PARSERS[kind]
    if len(fields) not in counts:
        raise NmeaError(f"NMEA {kind} sentence '{quoted}' has {len(fields)} fields; expected "
                        f"{' or '.join(map(str, counts))}")
    return parser(talker, _Fields(kind, fields, quoted))


# --- encoders (the simulator's side) -------------------------------------------------------------------

_FIELD_CHARS = re.compile(r"[ -~]*", re.ASCII)


def format_sentence(talker: str, kind: str, fields: list[str]) -> str:
    """`$TTKKK,f1,f2,...*HH\\r\\n` with the checksum computed."""
    if not re.fullmatch(r"[A-Z]{2}", talker, re.ASCII) or not re.fullmatch(r"[A-Z]{3}", kind, re.ASCII):
        raise NmeaError(f"NMEA address '{_quote(talker + kind, 10)}' must be two plus three capital letters")
    for field in fields:
        if not _FIELD_CHARS.fullmatch(field) or any(c in field for c in ",*$"):
            raise NmeaError(f"NMEA field '{_quote(field, 20)}' must be printable ASCII without ',', '*' or '$'")
    body = ",".join([talker + kind, *fields])
    return f"${body}*{checksum(body):02X}\r\n"


def _fixed(value: float | None, decimals: int, name: str, lo: float = -math.inf, hi: float = math.inf) -> str:
    if value is None:
        return ""
    if not (math.isfinite(value) and lo <= value <= hi):
        raise NmeaError(f"cannot encode {name} {value!r}: it must be a finite number in [{lo:g}, {hi:g}]")
    return f"{value:.{decimals}f}"


def _time_field(time_s: float | None) -> str:
    if time_s is None:
        return ""
    _fixed(time_s, 3, "time of day")
    milliseconds = round(time_s * 1000.0) % 86_400_000
    hours, rest = divmod(milliseconds, 3_600_000)
    minutes, rest = divmod(rest, 60_000)
    return f"{hours:02d}{minutes:02d}{rest // 1000:02d}.{rest % 1000:03d}"


def _angle_fields(value_deg: float | None, axis: str) -> list[str]:
    """ddmm.mmmmmmm / dddmm.mmmmmmm (1e-7 minute = 0.2 mm) and the hemisphere letter."""
    _, limit, hemispheres = _COORDINATE[axis]
    if value_deg is None:
        return ["", ""]
    _fixed(value_deg, 7, axis, -limit, limit)
    units = round(abs(value_deg) * 60.0 * 1e7)  # in 1e-7 minutes; integer carry avoids '60.0000000'
    degrees, rest = divmod(units, 600_000_000)
    width = 2 if axis == "latitude" else 3
    return [f"{degrees:0{width}d}{rest // 10**7:02d}.{rest % 10**7:07d}", hemispheres[value_deg < 0.0]]


def _course(value_deg: float | None, name: str) -> str:
    if value_deg is None:
        return ""
    _fixed(value_deg, 3, name)
    rounded = round(value_deg % 360.0, 3)
    return f"{0.0 if rounded >= 360.0 else rounded:.3f}"


def _knots(sog_mps: float | None) -> str:
    return _fixed(None if sog_mps is None else sog_mps / KNOT_MPS, 4, "speed over ground [kn]", 0.0)


def gga(time_s: float | None, lat_deg: float | None, lon_deg: float | None, *, quality: int = 1,
        satellites: int = 12, hdop: float | None = 0.9, alt_m: float | None = 0.0, talker: str = "GP") -> str:
    """A GGA sentence; position to 1e-7 minutes, altitude to the millimetre."""
    if not (0 <= quality <= 9 and 0 <= satellites <= 99):
        raise NmeaError(f"cannot encode GGA quality {quality} (0-9) with {satellites} satellites (0-99)")
    return format_sentence(talker, "GGA", [
        _time_field(time_s), *_angle_fields(lat_deg, "latitude"), *_angle_fields(lon_deg, "longitude"),
        str(quality), f"{satellites:02d}", _fixed(hdop, 2, "HDOP", 0.0), _fixed(alt_m, 3, "altitude"),
        "M", "", "M", "", ""])


def rmc(time_s: float | None, lat_deg: float | None, lon_deg: float | None, sog_mps: float | None,
        cog_deg: float | None, *, valid: bool = True, date: str = "", talker: str = "GP") -> str:
    """An RMC sentence (NMEA 2.3, with mode indicator A or N); speed to 1e-4 kn, course to 1e-3 deg."""
    if date and not _DATE.fullmatch(date):
        raise NmeaError(f"cannot encode RMC date '{_quote(date, 20)}': it must be ddmmyy or empty")
    return format_sentence(talker, "RMC", [
        _time_field(time_s), "A" if valid else "V", *_angle_fields(lat_deg, "latitude"),
        *_angle_fields(lon_deg, "longitude"), _knots(sog_mps), _course(cog_deg, "course over ground"), date,
        "", "", "A" if valid else "N"])


def vtg(cog_true_deg: float | None, sog_mps: float | None, *, talker: str = "GP") -> str:
    """A VTG sentence (NMEA 2.3): true course to 1e-3 deg, speed to 1e-4 kn and 1e-4 km/h."""
    kmh = _fixed(None if sog_mps is None else sog_mps * 3.6, 4, "speed over ground [km/h]", 0.0)
    return format_sentence(talker, "VTG", [
        _course(cog_true_deg, "course over ground"), "T", "", "M", _knots(sog_mps), "N", kmh, "K", "A"])


def hdt(heading_deg: float | None, *, talker: str = "HE") -> str:
    """An HDT sentence, heading to 1e-3 deg."""
    return format_sentence(talker, "HDT", [_course(heading_deg, "heading"), "T"])


def rot(rate_deg_per_min: float | None, *, valid: bool = True, talker: str = "HE") -> str:
    """A ROT sentence, rate to 1e-3 deg/min (positive to starboard)."""
    return format_sentence(talker, "ROT", [_fixed(rate_deg_per_min, 3, "rate of turn"), "A" if valid else "V"])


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


# --- from sentences to the vessel's state --------------------------------------------------------------

def _wrap(angle_rad: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    wrapped = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if wrapped <= -math.pi else wrapped


def _low_pass(previous: float, delta: float, dt: float, tau: float) -> float:
    """previous + alpha (delta / dt - previous), alpha = dt / (tau + dt), rearranged so dt = 0 is safe."""
    return previous if tau + dt <= 0.0 else previous + (delta - previous * dt) / (tau + dt)


def _check_origin(origin: tuple[float, float, float]) -> None:
    lat, lon, _ = origin
    if not (all(map(math.isfinite, origin)) and -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise InputError(f"NED origin {origin} must be finite (lat_deg in [-90, 90], lon_deg in [-180, 180], alt_m)")


def _ned(lat_deg: float, lon_deg: float, alt_m: float, origin: tuple[float, float, float]) -> tuple[float, float]:
    north, east, _ = pymap3d.geodetic2ned(lat_deg, lon_deg, alt_m, *origin, ell=WGS84)
    return float(north), float(east)


def _body_velocity(sog_mps: float, cog_deg: float | None, theta: float) -> tuple[float, float]:
    """u, v [m/s] from speed and course over ground and heading; v = 0, u = sog when too slow for a course."""
    if sog_mps < SLOW_MPS or cog_deg is None:
        return sog_mps, 0.0
    course = math.radians(cog_deg)
    north, east = sog_mps * math.cos(course), sog_mps * math.sin(course)
    return north * math.cos(theta) + east * math.sin(theta), -north * math.sin(theta) + east * math.cos(theta)


class NavAssembler:
    """Builds the vessel's HullState and BodyAcceleration from NMEA sentences.

    Needed at minimum: a position (GGA with quality >= min_quality, or RMC with status A), a heading (HDT)
    and speed and course over ground (VTG or RMC), each received within max_age_s. The yaw rate comes from
    ROT while a valid one is fresh, else from the low-passed difference of successive headings (two HDTs).
    When min_quality > 1, RMC positions are not used (RMC cannot say RTK or not); its speed and course are.

    Each new position epoch (a GGA/RMC with a new time, or any with no time) samples u, v, r as they stand
    and differences them against the previous epoch's sample, dt from the sentence times (midnight wrap
    handled) or else the reception times, through a first-order low-pass (alpha = dt / (tau + dt)). The
    first epoch, and any after a gap longer than max_age_s, gives accelerations 0. Sentences that arrive
    after the position sentence of their epoch enter the next epoch's sample: one epoch of lag. HDT has
    no time field, so the heading-difference yaw rate uses reception times (serial jitter shows in it).

    `problem` is "" after a solution and otherwise says, in one sentence, why the last solution() had none.
    Counters: `accepted` sentences fed, `epochs` position epochs with a fix.
    """

    def __init__(self, origin: tuple[float, float, float], *, max_age_s: float = 0.5, min_quality: int = 1,
                 accel_tau_s: float = 0.2) -> None:
        _check_origin(origin)
        if not (max_age_s > 0.0 and accel_tau_s >= 0.0 and math.isfinite(max_age_s + accel_tau_s)):
            raise InputError(f"max_age_s {max_age_s} must be > 0 and accel_tau_s {accel_tau_s} >= 0, both finite")
        self._origin = origin
        self._max_age = max_age_s
        self._min_quality = min_quality
        self._tau = accel_tau_s
        self.accepted = 0
        self.epochs = 0
        self._problem = "no position yet: no GGA or RMC sentence received"
        self._position: tuple[float, float] | None = None  # lat, lon [deg] of the last fix
        self._alt_m = origin[2]
        self._position_at: float | None = None  # reception of the last position sentence, fix or not
        self._no_fix = ""  # why the last position sentence had no fix, "" when it had one
        self._epoch: tuple[float | None, float] | None = None  # (sentence time, reception) of the last epoch
        self._speed: tuple[float, float | None, float] | None = None  # sog [m/s], cog [deg], reception
        self._heading: tuple[float, float] | None = None  # theta [rad], reception
        self._heading_rate: float | None = None  # low-passed heading difference [rad/s]
        self._rot: tuple[float, float] | None = None  # r [rad/s], reception
        self._sample: tuple[float, float, float] | None = None  # u, v, r at the last epoch
        self._accel = (0.0, 0.0, 0.0)

    @property
    def problem(self) -> str:
        """Why the last solution() returned None, in one sentence; "" after a solution."""
        return self._problem

    def feed(self, sentence: Sentence, now: float) -> None:
        """Take in one parsed sentence received at `now` [s, monotonic clock]."""
        self.accepted += 1
        match sentence:
            case GGA():
                if sentence.quality < self._min_quality or sentence.lat_deg is None or sentence.lon_deg is None:
                    self._lost_fix(f"GGA fix quality {sentence.quality} is below the minimum {self._min_quality}"
                                   if sentence.quality < self._min_quality else "GGA has no position", now)
                else:
                    if sentence.alt_m is not None:
                        self._alt_m = sentence.alt_m
                    self._fixed(sentence.lat_deg, sentence.lon_deg, sentence.time_s, now)
            case RMC():
                if sentence.valid and sentence.sog_mps is not None:
                    self._speed = (sentence.sog_mps, sentence.cog_deg, now)
                if self._min_quality > 1:
                    return
                if not sentence.valid or sentence.lat_deg is None or sentence.lon_deg is None:
                    self._lost_fix("RMC status is V (void)" if not sentence.valid else "RMC has no position", now)
                else:
                    self._fixed(sentence.lat_deg, sentence.lon_deg, sentence.time_s, now)
            case VTG():
                if sentence.sog_mps is not None:
                    self._speed = (sentence.sog_mps, sentence.cog_true_deg, now)
            case HDT():
                if sentence.heading_deg is not None:
                    self._new_heading(_wrap(math.radians(sentence.heading_deg)), now)
            case ROT():
                if sentence.valid and sentence.rate_deg_per_min is not None:
                    self._rot = (math.radians(sentence.rate_deg_per_min) / 60.0, now)

    def _lost_fix(self, why: str, now: float) -> None:
        self._no_fix = f"GNSS has no fix: {why}"
        self._position_at = now

    def _new_heading(self, theta: float, now: float) -> None:
        if self._heading is not None:
            previous, at = self._heading
            dt, delta = now - at, _wrap(theta - previous)
            if not 0.0 <= dt <= self._max_age:
                self._heading_rate = None
            elif self._heading_rate is None:
                self._heading_rate = delta / dt if dt > 0.0 else None
            else:
                self._heading_rate = _low_pass(self._heading_rate, delta, dt, self._tau)
        self._heading = (theta, now)

    def _fixed(self, lat: float, lon: float, time_s: float | None, now: float) -> None:
        self._position, self._position_at, self._no_fix = (lat, lon), now, ""
        previous = self._epoch
        if previous is not None and time_s is not None and time_s == previous[0]:
            return  # GGA and RMC of one epoch
        self._epoch = (time_s, now)
        self.epochs += 1
        rates = self._rates(now)
        if isinstance(rates, str):
            self._sample = None
            return
        sample = rates[1:]
        old, self._sample = self._sample, sample
        if previous is None or old is None:
            dt = math.inf
        elif time_s is not None and previous[0] is not None:
            dt = (time_s - previous[0]) % DAY_S
        else:
            dt = now - previous[1]
        if old is None or not 0.0 <= dt <= self._max_age:
            self._accel = (0.0, 0.0, 0.0)  # first epoch, or a restart after a gap
        else:
            self._accel = (_low_pass(self._accel[0], sample[0] - old[0], dt, self._tau),
                           _low_pass(self._accel[1], sample[1] - old[1], dt, self._tau),
                           _low_pass(self._accel[2], sample[2] - old[2], dt, self._tau))

    def _stale(self, what: str, at: float, now: float) -> str:
        age = now - at
        return f"{what} is {age:.2f} s old (limit {self._max_age:g} s)" if age > self._max_age else ""

    def _rates(self, now: float) -> tuple[float, float, float, float] | str:
        """(theta, u, v, r), or the problem that prevents them."""
        if self._heading is None:
            return "no heading yet: no HDT sentence received"
        theta, heading_at = self._heading
        if stale := self._stale("heading", heading_at, now):
            return stale
        if self._speed is None:
            return "no speed over ground yet: no VTG or valid RMC received"
        sog, cog, speed_at = self._speed
        if stale := self._stale("speed over ground", speed_at, now):
            return stale
        if cog is None and sog >= SLOW_MPS:
            return f"no course over ground while moving at {sog:.2f} m/s"
        if self._rot is not None and not self._stale("ROT", self._rot[1], now):
            r = self._rot[0]
        elif self._heading_rate is not None:
            r = self._heading_rate
        else:
            return "no yaw rate yet: need a fresh valid ROT or two HDT headings"
        u, v = _body_velocity(sog, cog, theta)
        return theta, u, v, r

    def solution(self, now: float) -> tuple[HullState, BodyAcceleration] | None:
        """The state at `now` [s, monotonic], or None with `problem` saying why."""
        if self._position_at is None:
            self._problem = "no position yet: no GGA or RMC sentence received"
        elif stale := self._stale("position", self._position_at, now):
            self._problem = stale
        elif self._no_fix or self._position is None:
            self._problem = self._no_fix or "no position yet"
        elif isinstance(rates := self._rates(now), str):
            self._problem = rates
        else:
            self._problem = ""
            x, y = _ned(*self._position, self._alt_m, self._origin)
            theta, u, v, r = rates
            return HullState(x, y, theta, u, v, r), BodyAcceleration(*self._accel)
        return None


# --- INS state packet (layout in the module docstring) -------------------------------------------------

INS_MAGIC = b"USVI"
INS_VERSION = 1
INS_STRUCT = struct.Struct("<4sBBHddddfffffff")
_FIX_VALID = 0x01


@dataclass(frozen=True, slots=True)
class InsPacket:
    """One INS state: time_s [s, sender clock], lat/lon [deg WGS84], heading [deg true], alt [m],
    u, v [m/s; body], r [rad/s], u_dot, v_dot [m/s^2], r_dot [rad/s^2]."""

    time_s: float
    fix_valid: bool
    lat_deg: float
    lon_deg: float
    heading_deg: float
    alt_m: float
    u: float
    v: float
    r: float
    u_dot: float
    v_dot: float
    r_dot: float


def _check_ins(packet: InsPacket) -> None:
    values = (packet.time_s, packet.lat_deg, packet.lon_deg, packet.heading_deg, packet.alt_m,
              packet.u, packet.v, packet.r, packet.u_dot, packet.v_dot, packet.r_dot)
    if not all(map(math.isfinite, values)):
        raise PacketError(f"INS packet has a non-finite number: {values}")
    for name, value, limit in (("lat_deg", packet.lat_deg, 90.0), ("lon_deg", packet.lon_deg, 180.0),
                               ("heading_deg", packet.heading_deg, 360.0)):
        if abs(value) > limit:
            raise PacketError(f"INS packet {name} {value!r} is outside [-{limit:g}, {limit:g}]")


def pack_ins(packet: InsPacket) -> bytes:
    """The 68-byte little-endian packet; the float32 fields are rounded to single precision."""
    _check_ins(packet)
    try:
        return INS_STRUCT.pack(INS_MAGIC, INS_VERSION, _FIX_VALID if packet.fix_valid else 0, 0,
                               packet.time_s, packet.lat_deg, packet.lon_deg, packet.heading_deg, packet.alt_m,
                               packet.u, packet.v, packet.r, packet.u_dot, packet.v_dot, packet.r_dot)
    except (struct.error, OverflowError) as exc:
        raise PacketError(f"INS packet value does not fit in a float32 field ({exc})") from exc


def unpack_ins(data: bytes) -> InsPacket:
    """A packet from exactly INS_STRUCT.size bytes; PacketError for any length, magic, version or value fault."""
    if len(data) != INS_STRUCT.size:
        raise PacketError(f"INS packet is {len(data)} bytes long; version {INS_VERSION} is {INS_STRUCT.size}")
    magic, version, flags, _, *values = INS_STRUCT.unpack(data)
    if magic != INS_MAGIC:
        raise PacketError(f"INS packet starts with {magic!r}, not {INS_MAGIC!r}")
    if version != INS_VERSION:
        raise PacketError(f"INS packet version {version} is unknown; this code reads version {INS_VERSION}")
    time_s, lat, lon, heading, alt, u, v, r, u_dot, v_dot, r_dot = values
    packet = InsPacket(time_s, bool(flags & _FIX_VALID), lat, lon, heading, alt, u, v, r, u_dot, v_dot, r_dot)
    _check_ins(packet)
    return packet


def ins_solution(packet: InsPacket, origin: tuple[float, float, float]) -> tuple[HullState, BodyAcceleration]:
    """The packet's state in the NED frame about `origin` (lat_deg, lon_deg, alt_m); PacketError if no fix."""
    _check_origin(origin)
    if not packet.fix_valid:
        raise PacketError("INS packet says its fix is not valid (flags bit 0 clear)")
    x, y = _ned(packet.lat_deg, packet.lon_deg, packet.alt_m, origin)
    state = HullState(x, y, _wrap(math.radians(packet.heading_deg)), packet.u, packet.v, packet.r)
    return state, BodyAcceleration(packet.u_dot, packet.v_dot, packet.r_dot)
