"""The INS UDP state packet: for an inertial system that gives the full state.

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
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from vessel.hw.navstate import check_origin, ned_of
from vessel.hw.nmea import PacketError
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import wrap_angle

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
    check_origin(origin)
    if not packet.fix_valid:
        raise PacketError("INS packet says its fix is not valid (flags bit 0 clear)")
    x, y = ned_of(packet.lat_deg, packet.lon_deg, packet.alt_m, origin)
    state = HullState(x, y, wrap_angle(math.radians(packet.heading_deg)), packet.u, packet.v, packet.r)
    return state, BodyAcceleration(packet.u_dot, packet.v_dot, packet.r_dot)
