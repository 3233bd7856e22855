"""NMEA 0183 sentences written: GGA, RMC, VTG, HDT and ROT with their checksums (the simulator's and the
hardware-in-the-loop bridge's side; `vessel.hw.nmea` reads them).

Units as in `vessel.hw.nmea`: angles in degrees, speeds in m/s, time of day in seconds since UTC
midnight; None writes an empty field. A value that cannot be written raises `NmeaError`.
"""

from __future__ import annotations

import math
import re

from vessel.hw.nmea import COORDINATE, DATE, KNOT_MPS, NmeaError, checksum, shorten

_FIELD_CHARS = re.compile(r"[ -~]*", re.ASCII)


def format_sentence(talker: str, kind: str, fields: list[str]) -> str:
    """`$TTKKK,f1,f2,...*HH\\r\\n` with the checksum computed."""
    if not re.fullmatch(r"[A-Z]{2}", talker, re.ASCII) or not re.fullmatch(r"[A-Z]{3}", kind, re.ASCII):
        raise NmeaError(f"NMEA address '{shorten(talker + kind, 10)}' must be two plus three capital letters")
    for field in fields:
        if not _FIELD_CHARS.fullmatch(field) or any(c in field for c in ",*$"):
            raise NmeaError(f"NMEA field '{shorten(field, 20)}' must be printable ASCII without ',', '*' or '$'")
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
    _, limit, hemispheres = COORDINATE[axis]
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
    if date and not DATE.fullmatch(date):
        raise NmeaError(f"cannot encode RMC date '{shorten(date, 20)}': it must be ddmmyy or empty")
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
