"""NMEA sentences and the INS packet: published decodes, rejection of bad input, encoder round trips,
and the assembled NED state of a boat driven along exactly known paths."""

from __future__ import annotations

import contextlib
import math
import random
import struct

import pymap3d
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vessel.errors import InputError
from vessel.hw import ins, nmea_write
from vessel.hw.ins import InsPacket
from vessel.hw.navstate import NavAssembler
from vessel.hw.nmea import (
    GGA,
    HDT,
    RMC,
    ROT,
    VTG,
    LineSplitter,
    NmeaError,
    PacketError,
    checksum,
    parse_sentence,
)
from vessel.hw.nmea_write import format_sentence

KNOT = 1852.0 / 3600.0  # m/s, by definition
ORIGIN = (47.2853, 8.5652, 406.0)  # lat, lon [deg], alt [m]: Lake Zurich

# Published examples. The first three are the classic gpsd / NMEA-reference sentences; the u-blox ones are
# from the u-blox 8 receiver description. All their checksums were recomputed here and match, except
# "$HEHDT,274.07,T*03" as widely quoted: its checksum is really 19, used below.
CLASSIC_GGA = "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"
CLASSIC_RMC = "$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A"
CLASSIC_VTG = "$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48"
GYRO_HDT = "$HEHDT,274.07,T*19"
UBLOX_VTG = "$GPVTG,77.52,T,,M,0.004,N,0.008,K,A*06"
UBLOX_NO_FIX = "$GPGGA,,,,,,0,00,99.99,,,,,,*48"
# u-blox's GPGGA/GPRMC examples (*5B, *57) with the talker changed to GN; checksums recomputed.
UBLOX_GN_GGA = "$GNGGA,092725.00,4717.11399,N,00833.91590,E,1,08,1.01,499.6,M,48.0,M,,*45"
UBLOX_GN_RMC = "$GNRMC,083559.00,A,4717.11437,N,00833.91522,E,0.004,77.52,091202,,,A*49"
GYRO_ROT = "$HEROT,-0.3,A*05"  # checksum computed here
VALID = [CLASSIC_GGA, CLASSIC_RMC, CLASSIC_VTG, GYRO_HDT, UBLOX_VTG, UBLOX_NO_FIX, UBLOX_GN_GGA, UBLOX_GN_RMC,
         GYRO_ROT]


def body(sentence: str) -> str:
    return sentence[1:sentence.index("*")]


def resign(sentence_body: str) -> str:
    """A sentence with its checksum recomputed, so that the field checks are what is tested."""
    return f"${sentence_body}*{checksum(sentence_body):02X}"


# --- decoding -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("sentence", VALID)
def test_published_checksums(sentence):
    assert checksum(body(sentence)) == int(sentence[-2:], 16)


def test_classic_gga():
    fix = parse_sentence(CLASSIC_GGA + "\r\n")
    assert isinstance(fix, GGA) and fix.talker == "GP"
    assert fix.time_s == 12 * 3600 + 35 * 60 + 19
    assert fix.lat_deg == pytest.approx(48 + 7.038 / 60, abs=1e-12)  # 48.1173 N
    assert fix.lon_deg == pytest.approx(11 + 31 / 60, abs=1e-12)  # 11.51667 E
    assert (fix.quality, fix.satellites, fix.hdop, fix.alt_m) == (1, 8, 0.9, 545.4)


def test_classic_rmc():
    fix = parse_sentence(CLASSIC_RMC.encode())
    assert isinstance(fix, RMC) and fix.valid and fix.date == "230394"
    assert fix.lat_deg == pytest.approx(48.1173) and fix.lon_deg == pytest.approx(11.516667, abs=1e-6)
    assert fix.sog_mps == pytest.approx(22.4 * KNOT, rel=1e-12)
    assert fix.cog_deg == 84.4


def test_vtg_forms():
    assert parse_sentence(CLASSIC_VTG) == VTG("GP", 54.7, pytest.approx(5.5 * KNOT))
    assert parse_sentence(UBLOX_VTG) == VTG("GP", 77.52, pytest.approx(0.004 * KNOT))
    old = resign("GPVTG,054.7,034.4,005.5,010.2")  # before NMEA 2.0: no unit letters
    assert parse_sentence(old) == VTG("GP", 54.7, pytest.approx(5.5 * KNOT))
    kmh_only = resign("IIVTG,054.7,T,,M,,N,010.2,K")
    assert parse_sentence(kmh_only) == VTG("II", 54.7, pytest.approx(10.2 / 3.6))
    not_valid = resign("GPVTG,054.7,T,,M,005.5,N,010.2,K,N")  # NMEA 2.3 mode N: data not valid
    assert parse_sentence(not_valid) == VTG("GP", None, None)


def test_gyro_and_gn_talkers():
    assert parse_sentence(GYRO_HDT) == HDT("HE", 274.07)
    assert parse_sentence(GYRO_ROT) == ROT("HE", -0.3, True)
    assert parse_sentence(resign("HEROT,12.5,V")) == ROT("HE", 12.5, False)
    gga = parse_sentence(UBLOX_GN_GGA)
    assert isinstance(gga, GGA) and gga.talker == "GN"
    assert gga.lat_deg == pytest.approx(47 + 17.11399 / 60, abs=1e-12)
    assert gga.lon_deg == pytest.approx(8 + 33.91590 / 60, abs=1e-12)
    assert gga.time_s == pytest.approx(9 * 3600 + 27 * 60 + 25.0)
    rmc = parse_sentence(UBLOX_GN_RMC)
    assert isinstance(rmc, RMC) and rmc.talker == "GN" and rmc.valid and rmc.cog_deg == 77.52


def test_empty_fields_become_none():
    assert parse_sentence(UBLOX_NO_FIX) == GGA("GP", None, None, None, 0, 0, 99.99, None)
    void = parse_sentence(resign("GPRMC,,V,,,,,,,,,,N"))
    assert void == RMC("GP", None, False, None, None, None, None, "")
    assert parse_sentence(resign("HEHDT,,T")) == HDT("HE", None)


def test_hemispheres_applied():
    fix = parse_sentence(resign("GPGGA,000000,3351.2345678,S,07023.5,W,2,10,0.7,-3.2,M,,M,,"))
    assert isinstance(fix, GGA)
    assert fix.lat_deg == pytest.approx(-(33 + 51.2345678 / 60), abs=1e-12)
    assert fix.lon_deg == pytest.approx(-(70 + 23.5 / 60), abs=1e-12)
    assert fix.alt_m == -3.2


# --- rejection ------------------------------------------------------------------------------------------

def test_bad_checksum_names_both_values():
    with pytest.raises(NmeaError, match=r"checksum mismatch in '\$HEHDT,274.07,T\*03': computed 19, sentence says 03"):
        parse_sentence("$HEHDT,274.07,T*03")


@pytest.mark.parametrize("line", [CLASSIC_GGA.split("*")[0], CLASSIC_GGA.split("*")[0] + "*", GYRO_HDT[:-1],
                                  GYRO_HDT[:-2] + "G3"])
def test_missing_or_malformed_checksum(line):
    with pytest.raises(NmeaError, match="checksum"):
        parse_sentence(line)


@pytest.mark.parametrize("line", [
    b"", b"\r\n", b"\x00\xff", b"\xff" * 30, "$GPGGA,12\u00e9*00", b"GPGGA,123519*47", b"$\x00\x01*01",
    b"$*00", b"$,*2C", b"$GP*17", b"$GPGGA*56", b"$gpgga,1*00", resign("G1GGA,1").encode(),
    resign("GPGSV,1,1,00").encode(), resign("PGRME,1.0,M,2.0,M,3.0,M").encode(), b"$" + b"A" * 300 + b"*00",
    (GYRO_HDT + GYRO_HDT).encode(), b"$HEHDT,274.07,T*19\x00", "$HEHDT,274\t07,T*19",
])
def test_garbage_rejected(line):
    with pytest.raises(NmeaError):
        parse_sentence(line)


def test_not_a_string_rejected():
    with pytest.raises(NmeaError, match="bytes or str"):
        parse_sentence(None)  # type: ignore[arg-type]


@pytest.mark.parametrize(("fields", "what"), [
    ("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,", "fields"),
    ("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,,", "fields"),
    ("GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1", "fields"),
    ("GPVTG,054.7,T,034.4,M,005.5,N", "fields"),
    ("HEHDT,274.07", "fields"),
    ("HEROT,1.0,A,X", "fields"),
    ("GPGGA,123519,9107.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", "beyond 90"),
    ("GPGGA,123519,4860.000,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", "minutes"),
    ("GPGGA,123519,4807.038,N,18100.000,E,1,08,0.9,545.4,M,46.9,M,,", "beyond 180"),
    ("GPGGA,123519,4807.038,X,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", "hemisphere"),
    ("GPGGA,123519,4807.038,,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", "hemisphere"),
    ("GPGGA,123519,,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", "ddmm"),
    ("GPGGA,123519,807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", "ddmm"),
    ("GPGGA,123519,4807.038,N,1131.000,E,1,08,0.9,545.4,M,46.9,M,,", "dddmm"),
    ("GPGGA,243519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", "time"),
    ("GPGGA,126019,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", "time"),
    ("GPGGA,12:35:19,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", "time"),
    ("GPGGA,123519,4807.038,N,01131.000,E,x,08,0.9,545.4,M,46.9,M,,", "quality"),
    ("GPGGA,123519,4807.038,N,01131.000,E,,08,0.9,545.4,M,46.9,M,,", "quality"),
    ("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,nan,M,46.9,M,,", "altitude"),
    ("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,5e2,M,46.9,M,,", "altitude"),
    ("GPGGA,123519,4807.038,N,01131.000,E,1,08,-0.9,545.4,M,46.9,M,,", "HDOP"),
    ("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,F,46.9,M,,", "unit"),
    ("GPRMC,123519,X,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W", "status"),
    ("GPRMC,123519,A,4807.038,N,01131.000,E,-22.4,084.4,230394,003.1,W", "speed"),
    ("GPRMC,123519,A,4807.038,N,01131.000,E,022.4,384.4,230394,003.1,W", "course"),
    ("GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,231394,003.1,W", "date"),
    ("GPVTG,054.7,T,034.4,M,inf,N,010.2,K", "speed"),
    ("GPVTG,054.7,M,034.4,T,005.5,N,010.2,K", "unit"),
    ("HEHDT,361.0,T", "heading"),
    ("HEHDT,274.07,M", "reference"),
    ("HEROT,fast,A", "rate of turn"),
    ("HEROT,1.0,", "status"),
])
def test_bad_fields_rejected(fields, what):
    with pytest.raises(NmeaError, match=what) as caught:
        parse_sentence(resign(fields))
    assert str(caught.value).count("\n") == 0 and fields[:5] in str(caught.value)


@pytest.mark.parametrize("sentence", VALID)
def test_every_prefix_rejected_or_whole(sentence):
    line = sentence + "\r\n"
    for end in range(len(line)):
        prefix = line[:end]
        try:
            parse_sentence(prefix.encode())
        except NmeaError:
            continue
        assert prefix.strip() == sentence  # only the whole sentence (maybe with part of its CR/LF) parses


def only_nmea_errors(line: bytes | str) -> None:
    with contextlib.suppress(NmeaError):  # anything else (ValueError, IndexError, ...) fails the test
        parse_sentence(line)


@given(st.binary(max_size=120))
def test_random_bytes_only_raise_nmea_error(data):
    only_nmea_errors(data)
    only_nmea_errors(b"$GPGGA," + data)


@given(st.sampled_from(["GGA", "RMC", "VTG", "HDT", "ROT"]),
       st.lists(st.text("0123456789.-+NSEWATVMK ", max_size=12), min_size=1, max_size=15))
def test_random_fields_with_good_checksum_only_raise_nmea_error(kind, fields):
    only_nmea_errors(resign(",".join(["GP" + kind, *fields])))


@given(st.sampled_from(VALID), st.integers(0, 200), st.integers(0, 255))
def test_corrupted_byte_only_raises_nmea_error(sentence, where, value):
    line = bytearray(sentence.encode())
    line[where % len(line)] = value
    only_nmea_errors(bytes(line))


def test_errors_are_input_errors():
    assert issubclass(NmeaError, InputError) and issubclass(NmeaError, ValueError)
    assert issubclass(PacketError, NmeaError)


# --- encoders -------------------------------------------------------------------------------------------

def test_format_sentence():
    line = format_sentence("HE", "HDT", ["274.07", "T"])
    assert line == GYRO_HDT + "\r\n"
    for talker, kind, fields in (("H", "HDT", []), ("he", "HDT", []), ("HE", "HD", []), ("HE", "HDT", ["1,2"]),
                                 ("HE", "HDT", ["1*2"]), ("HE", "HDT", ["\r"]), ("HE", "HDT", ["é"])):
        with pytest.raises(NmeaError):
            format_sentence(talker, kind, fields)


def test_encoders_reject_impossible_values():
    for make in (lambda: nmea_write.gga(0.0, 91.0, 0.0), lambda: nmea_write.gga(math.nan, 0.0, 0.0),
                 lambda: nmea_write.rmc(0.0, 0.0, 181.0, 1.0, 0.0), lambda: nmea_write.vtg(0.0, -1.0),
                 lambda: nmea_write.hdt(math.inf), lambda: nmea_write.rot(math.nan),
                 lambda: nmea_write.gga(0.0, 0.0, 0.0, satellites=100),
                 lambda: nmea_write.rmc(0.0, 0.0, 0.0, 1.0, 0.0, date="2024-06-14")):
        with pytest.raises(NmeaError):
            make()


def angle_gap_deg(a: float, b: float) -> float:
    return abs(math.remainder(a - b, 360.0))


LAT = st.floats(-90.0, 90.0)
LON = st.floats(-180.0, 180.0)
TIME = st.floats(0.0, 86399.999)
SPEED = st.floats(0.0, 50.0)
ANGLE = st.floats(0.0, 360.0)
POSITION_TOL_DEG = 2e-7  # the encoders' 1e-7 minute step is 1.7e-9 deg; 2e-7 deg is 2 cm of latitude
TIME_TOL_S = 5.1e-4  # time of day to the millisecond


@given(TIME, LAT, LON, st.integers(0, 8), st.floats(-100.0, 5000.0), st.sampled_from(["GP", "GN", "GA"]))
def test_gga_round_trip(time_s, lat, lon, quality, alt, talker):
    fix = parse_sentence(nmea_write.gga(time_s, lat, lon, quality=quality, alt_m=alt, talker=talker))
    assert isinstance(fix, GGA) and fix.talker == talker and fix.quality == quality
    assert fix.time_s is not None and abs(math.remainder(fix.time_s - time_s, 86400.0)) <= TIME_TOL_S
    assert fix.lat_deg == pytest.approx(lat, abs=POSITION_TOL_DEG)
    assert fix.lon_deg == pytest.approx(lon, abs=POSITION_TOL_DEG)
    assert fix.alt_m == pytest.approx(alt, abs=1e-3)


@given(TIME, LAT, LON, SPEED, ANGLE, st.booleans())
def test_rmc_round_trip(time_s, lat, lon, sog, cog, valid):
    fix = parse_sentence(nmea_write.rmc(time_s, lat, lon, sog, cog, valid=valid, date="140624"))
    assert isinstance(fix, RMC) and fix.valid == valid and fix.date == "140624"
    assert fix.lat_deg == pytest.approx(lat, abs=POSITION_TOL_DEG)
    assert fix.lon_deg == pytest.approx(lon, abs=POSITION_TOL_DEG)
    assert fix.sog_mps == pytest.approx(sog, abs=1e-3)
    assert fix.cog_deg is not None and angle_gap_deg(fix.cog_deg, cog) <= 1e-3


@given(ANGLE, SPEED, ANGLE, st.floats(-5000.0, 5000.0))
def test_vtg_hdt_rot_round_trip(cog, sog, heading, rate):
    course = parse_sentence(nmea_write.vtg(cog, sog))
    assert isinstance(course, VTG) and course.sog_mps == pytest.approx(sog, abs=1e-3)
    assert course.cog_true_deg is not None and angle_gap_deg(course.cog_true_deg, cog) <= 1e-3
    compass = parse_sentence(nmea_write.hdt(heading))
    assert isinstance(compass, HDT) and compass.heading_deg is not None
    assert angle_gap_deg(compass.heading_deg, heading) <= 1e-3
    turn = parse_sentence(nmea_write.rot(rate))
    assert isinstance(turn, ROT) and turn.valid and turn.rate_deg_per_min == pytest.approx(rate, abs=1e-3)


def test_encoders_write_empty_fields_for_none():
    assert parse_sentence(nmea_write.gga(None, None, None, quality=0, hdop=None, alt_m=None)) == GGA(
        "GP", None, None, None, 0, 12, None, None)
    assert parse_sentence(nmea_write.vtg(None, None)) == VTG("GP", None, None)
    assert parse_sentence(nmea_write.rot(None, valid=False)) == ROT("HE", None, False)


# --- line splitter --------------------------------------------------------------------------------------

def test_splitter_joins_chunks_and_strips_crlf():
    stream = (CLASSIC_GGA + "\r\n" + GYRO_HDT + "\n\r\n" + GYRO_ROT + "\r\n").encode()
    splitter = LineSplitter()
    lines = []
    rng = random.Random(3)
    at = 0
    while at < len(stream):
        step = rng.randint(1, 9)
        lines += splitter.feed(stream[at:at + step])
        at += step
    assert lines == [CLASSIC_GGA.encode(), GYRO_HDT.encode(), GYRO_ROT.encode()]
    assert splitter.feed(b"$HEHDT,1") == [] and splitter.feed(b"0.0,T*29\r\n") == [b"$HEHDT,10.0,T*29"]


def test_splitter_discards_overlong_garbage():
    splitter = LineSplitter()
    assert splitter.feed(b"\xff" * 150) == []
    assert splitter.feed(b"\xfe" * 150) == []  # 300 bytes without LF: dropped, not kept
    assert splitter.feed(b"\xfd" * 5000) == []
    assert splitter.feed(b"end of garbage\r\n" + GYRO_HDT.encode() + b"\r\n") == [GYRO_HDT.encode()]
    assert splitter.feed(b"x" * 250 + b"\n" + GYRO_ROT.encode() + b"\n") == [GYRO_ROT.encode()]
    assert splitter.discarded == 2


# --- assembling the state -------------------------------------------------------------------------------

def steady_turn(u: float, v: float, r: float, theta0: float):
    """Constant body rates (u, v, r): the CG moves on a circle at speed hypot(u, v), course theta + atan2(v, u)."""
    speed, slip = math.hypot(u, v), math.atan2(v, u)

    def at(t: float):
        theta = theta0 + r * t
        course = theta + slip
        if r == 0.0:
            x, y = speed * t * math.cos(course), speed * t * math.sin(course)
        else:
            x = speed / r * (math.sin(course) - math.sin(theta0 + slip))
            y = -speed / r * (math.cos(course) - math.cos(theta0 + slip))
        return x, y, theta, u, v, r, speed, course

    return at


def speed_ramp(u0: float, accel: float, theta: float):
    def at(t: float):
        u = u0 + accel * t
        run = u0 * t + 0.5 * accel * t * t
        return run * math.cos(theta), run * math.sin(theta), theta, u, 0.0, 0.0, u, theta

    return at


def drive(motion, seconds, *, rate_hz=20.0, day_start_s=86398.0, jitter_s=0.0, with_rot=True, assembler=None,
          **options):
    """Feed the sentences of `motion` at rate_hz (crossing UTC midnight); yield (t, truth, solution)."""
    assembler = assembler or NavAssembler(ORIGIN, **options)
    rng = random.Random(7)
    for k in range(round(seconds * rate_hz) + 1):
        t = k / rate_hz
        x, y, theta, u, v, r, sog, course = motion(t)
        lat, lon, alt = pymap3d.ned2geodetic(x, y, 0.0, *ORIGIN)
        lines = [nmea_write.gga((day_start_s + t) % 86400.0, float(lat), float(lon), alt_m=float(alt), talker="GN"),
                 nmea_write.vtg(math.degrees(course) % 360.0, sog), nmea_write.hdt(math.degrees(theta) % 360.0)]
        if with_rot:
            lines.append(nmea_write.rot(math.degrees(r) * 60.0))
        now = 500.0 + t + rng.uniform(-jitter_s, jitter_s)
        for line in lines:
            assembler.feed(parse_sentence(line.encode()), now)
        yield t, (x, y, theta, u, v, r), assembler.solution(now)


def assert_tracks(motion, seconds, r_tol=1e-4, **options):
    """x, y within 1 cm (encoders resolve 0.2 mm); u, v within 1 mm/s; r within r_tol."""
    last = None
    for t, (x, y, theta, u, v, r), solution in drive(motion, seconds, **options):
        if t < 0.5:  # the heading-difference yaw rate needs a few samples
            continue
        assert solution is not None
        state, _ = solution
        assert (state.x, state.y) == (pytest.approx(x, abs=0.01), pytest.approx(y, abs=0.01))
        assert abs(math.remainder(state.theta - theta, 2 * math.pi)) < 1e-4
        assert -math.pi < state.theta <= math.pi
        assert (state.u, state.v) == (pytest.approx(u, abs=1e-3), pytest.approx(v, abs=1e-3))
        assert state.r == pytest.approx(r, abs=r_tol)
        last = solution
    return last


def test_straight_line_with_crab():
    _, accel = assert_tracks(steady_turn(1.5, -0.2, 0.0, math.radians(225.0)), 5.0)
    assert max(map(abs, (accel.u_dot, accel.v_dot, accel.r_dot))) < 2e-3


def test_circle_accelerations_settle_to_zero():
    motion = steady_turn(1.0, 0.1, 0.1, math.radians(350.0))  # 10 m radius, sideslip 5.7 deg
    assert_tracks(motion, 8.0)
    for t, _, solution in drive(motion, 8.0):
        if t >= 2.0:
            assert solution is not None
            accel = solution[1]
            # Steady turn: body rates are constant, so their derivatives vanish (not the centripetal u r).
            assert max(map(abs, (accel.u_dot, accel.v_dot, accel.r_dot))) < 2e-3, (t, accel)


def test_circle_yaw_rate_from_headings_without_rot():
    # 1e-3 deg heading steps over 50 ms give 3.5e-4 rad/s raw noise before the low-pass
    assert_tracks(steady_turn(1.0, 0.0, -0.15, 0.3), 6.0, r_tol=1e-3, with_rot=False)


@pytest.mark.parametrize("jitter_s", [0.0, 0.01])
def test_speed_ramp_gives_surge_acceleration(jitter_s):
    # Sentence times drive dt, so 10 ms of reception jitter must not matter; max_age allows the jitter.
    checked = 0
    for t, _, solution in drive(speed_ramp(0.3, 0.1, math.radians(30.0)), 4.0, jitter_s=jitter_s):
        assert solution is not None
        if t >= 2.0:
            accel = solution[1]
            assert accel.u_dot == pytest.approx(0.1, abs=0.005), t
            assert abs(accel.v_dot) < 0.005 and abs(accel.r_dot) < 0.005
            checked += 1
    assert checked == 41


def test_first_epochs_have_zero_acceleration_and_counters():
    assembler = NavAssembler(ORIGIN)
    accels = [solution[1] for _, _, solution in drive(speed_ramp(0.3, 0.1, 0.0), 0.1, assembler=assembler)]
    # Epoch 0 has no heading or speed yet when its GGA arrives, epoch 1 is the first sample, epoch 2 the
    # first difference: 0.1 m/s^2 through one low-pass step, alpha = 0.05 / (0.2 + 0.05).
    assert [a.u_dot for a in accels[:2]] == [0.0, 0.0]
    assert accels[2].u_dot == pytest.approx(0.2 * 0.1, abs=1e-3)
    assert (assembler.accepted, assembler.epochs) == (12, 3)


def feed_all(assembler: NavAssembler, lines: list[str], now: float) -> None:
    for line in lines:
        assembler.feed(parse_sentence(line), now)


GOOD = [nmea_write.gga(100.0, 47.2853, 8.5652, alt_m=406.0), nmea_write.vtg(10.0, 1.0), nmea_write.hdt(12.0),
        nmea_write.rot(6.0)]


def test_good_fix_then_problem_empty():
    assembler = NavAssembler(ORIGIN)
    assert assembler.solution(0.0) is None and "no position" in assembler.problem
    feed_all(assembler, GOOD, 1.0)
    solution = assembler.solution(1.2)
    assert solution is not None and assembler.problem == ""
    state, accel = solution
    assert abs(state.x) < 1e-6 and abs(state.y) < 1e-6
    assert state.r == pytest.approx(math.radians(0.1))  # 6 deg/min
    assert state.u == pytest.approx(math.cos(math.radians(2.0)), abs=1e-4)
    assert state.v == pytest.approx(-math.sin(math.radians(2.0)), abs=1e-4)  # course 2 deg left of heading
    assert (accel.u_dot, accel.v_dot, accel.r_dot) == (0.0, 0.0, 0.0)
    assert (assembler.accepted, assembler.epochs) == (4, 1)


@pytest.mark.parametrize(("position", "words"), [
    (nmea_write.gga(100.0, 47.2853, 8.5652, quality=0), ["fix", "quality 0"]),
    (UBLOX_NO_FIX, ["fix", "quality 0"]),
    (nmea_write.rmc(100.0, 47.2853, 8.5652, 1.0, 10.0, valid=False), ["fix", "RMC", "V"]),
])
def test_no_fix(position, words):
    assembler = NavAssembler(ORIGIN)
    feed_all(assembler, GOOD, 1.0)
    feed_all(assembler, [position], 1.1)
    assert assembler.solution(1.1) is None
    assert all(word in assembler.problem for word in words), assembler.problem
    assert assembler.epochs == 1


def test_min_quality_demands_rtk():
    assembler = NavAssembler(ORIGIN, min_quality=4)
    feed_all(assembler, GOOD, 1.0)
    assert assembler.solution(1.0) is None and "quality 1 is below the minimum 4" in assembler.problem
    feed_all(assembler, [nmea_write.rmc(100.0, 47.2853, 8.5652, 1.0, 10.0)], 1.0)  # RMC cannot say RTK: not used
    assert assembler.solution(1.0) is None
    feed_all(assembler, [nmea_write.gga(100.05, 47.2853, 8.5652, quality=4)], 1.05)
    assert assembler.solution(1.05) is not None


def test_stale_inputs_named():
    assembler = NavAssembler(ORIGIN, max_age_s=0.5)
    feed_all(assembler, GOOD, 1.0)
    assert assembler.solution(1.5) is not None
    assert assembler.solution(1.6) is None and assembler.problem == "position is 0.60 s old (limit 0.5 s)"
    feed_all(assembler, [nmea_write.gga(101.0, 47.2853, 8.5652)], 2.0)
    assert assembler.solution(2.0) is None and assembler.problem.startswith("heading is 1.00 s old")
    feed_all(assembler, [nmea_write.hdt(12.0)], 2.0)
    assert assembler.solution(2.0) is None and assembler.problem.startswith("speed over ground is")
    feed_all(assembler, [nmea_write.vtg(10.0, 1.0)], 2.0)
    assert assembler.solution(2.0) is None and "yaw rate" in assembler.problem  # old ROT, one heading since
    feed_all(assembler, [nmea_write.rot(6.0)], 2.0)
    assert assembler.solution(2.0) is not None


def test_missing_inputs_named():
    assembler = NavAssembler(ORIGIN)
    feed_all(assembler, [GOOD[0]], 1.0)
    assert assembler.solution(1.0) is None and "no heading" in assembler.problem
    feed_all(assembler, [GOOD[2]], 1.0)
    assert assembler.solution(1.0) is None and "no speed" in assembler.problem
    feed_all(assembler, [resign("GPVTG,,T,,M,2.0,N,,K")], 1.0)
    assert assembler.solution(1.0) is None and "no course" in assembler.problem
    feed_all(assembler, [resign("GPVTG,,T,,M,0.02,N,,K"), nmea_write.rot(0.0)], 1.0)  # too slow for a course: fine
    solution = assembler.solution(1.0)
    assert solution is not None and solution[0].v == 0.0 and solution[0].u == pytest.approx(0.02 * KNOT)


def test_rmc_alone_gives_position_speed_and_course():
    assembler = NavAssembler(ORIGIN)
    lat, lon, _ = pymap3d.ned2geodetic(30.0, -40.0, 0.0, *ORIGIN)
    feed_all(assembler, [nmea_write.rmc(5.0, float(lat), float(lon), 2.0, 90.0), nmea_write.hdt(90.0),
                         nmea_write.rot(0.0)], 3.0)
    solution = assembler.solution(3.0)
    assert solution is not None
    state = solution[0]
    assert (state.x, state.y) == (pytest.approx(30.0, abs=0.01), pytest.approx(-40.0, abs=0.01))
    assert state.theta == pytest.approx(math.pi / 2) and state.u == pytest.approx(2.0, abs=1e-4)


def test_bad_construction():
    for origin in ((91.0, 0.0, 0.0), (0.0, math.nan, 0.0)):
        with pytest.raises(InputError):
            NavAssembler(origin)
    with pytest.raises(InputError):
        NavAssembler(ORIGIN, max_age_s=0.0)


# --- INS packet -----------------------------------------------------------------------------------------

F32 = st.floats(-1e3, 1e3, width=32)
packets = st.builds(InsPacket, st.floats(-1e9, 1e9), st.booleans(), LAT, LON, st.floats(-360.0, 360.0),
                    st.floats(-100.0, 5000.0, width=32), F32, F32, F32, F32, F32, F32)


@given(packets)
def test_ins_round_trip(packet):
    data = ins.pack_ins(packet)
    assert len(data) == ins.INS_STRUCT.size == 68
    assert ins.unpack_ins(data) == packet  # float32 fields drawn at float32 precision: exact


def test_ins_layout_by_hand():
    packet = InsPacket(12.5, True, 47.0, 8.5, 90.0, 400.0, 1.0, -0.5, 0.25, 0.1, 0.0, -0.1)
    data = ins.pack_ins(packet)
    assert data[:8] == b"USVI\x01\x01\x00\x00"
    assert struct.unpack_from("<dddd", data, 8) == (12.5, 47.0, 8.5, 90.0)
    assert struct.unpack_from("<f", data, 40)[0] == 400.0
    assert struct.unpack_from("<f", data, 64)[0] == pytest.approx(-0.1)


def test_ins_rejects_bad_packets():
    good = ins.pack_ins(InsPacket(0.0, True, 47.0, 8.5, 90.0, 400.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    bad = {
        "bytes long": [good[:-1], good + b"\x00", b""],
        "not b'USVI'": [b"USVJ" + good[4:]],
        "version 2": [good[:4] + b"\x02" + good[5:]],
        "non-finite": [good[:8] + struct.pack("<d", math.nan) + good[16:],
                       good[:48] + struct.pack("<f", math.inf) + good[52:]],
        "lat_deg": [good[:16] + struct.pack("<d", 90.5) + good[24:]],
        "lon_deg": [good[:24] + struct.pack("<d", -181.0) + good[32:]],
    }
    for words, datas in bad.items():
        for data in datas:
            with pytest.raises(PacketError, match=words):
                ins.unpack_ins(data)
    with pytest.raises(PacketError):
        ins.pack_ins(InsPacket(0.0, True, 47.0, 8.5, 90.0, 400.0, 1e39, 0.0, 0.0, 0.0, 0.0, 0.0))
    with pytest.raises(PacketError):
        ins.pack_ins(InsPacket(0.0, True, math.nan, 8.5, 90.0, 400.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))


def test_ins_solution():
    lat, lon, alt = pymap3d.ned2geodetic(-12.0, 7.0, 0.0, *ORIGIN)
    packet = InsPacket(1.0, True, float(lat), float(lon), 270.0, float(alt), 1.2, 0.1, -0.05, 0.2, 0.0, 0.01)
    state, accel = ins.ins_solution(ins.unpack_ins(ins.pack_ins(packet)), ORIGIN)
    assert (state.x, state.y) == (pytest.approx(-12.0, abs=0.01), pytest.approx(7.0, abs=0.01))
    assert state.theta == pytest.approx(-math.pi / 2)
    assert (state.u, state.v, state.r) == pytest.approx((1.2, 0.1, -0.05), abs=1e-6)
    assert (accel.u_dot, accel.v_dot, accel.r_dot) == pytest.approx((0.2, 0.0, 0.01), abs=1e-6)
    with pytest.raises(PacketError, match="fix is not valid"):
        ins.ins_solution(InsPacket(1.0, False, 47.0, 8.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), ORIGIN)


def test_course_ignored_below_slow_speed():
    # At 0.02 m/s the course over ground is noise: a course 90 deg off the heading must not become sway.
    assembler = NavAssembler(ORIGIN)
    feed_all(assembler, [GOOD[0], nmea_write.vtg(90.0, 0.02), nmea_write.hdt(0.0), nmea_write.rot(0.0)], 1.0)
    solution = assembler.solution(1.0)
    assert solution is not None
    assert (solution[0].u, solution[0].v) == (pytest.approx(0.02, abs=1e-4), 0.0)
    feed_all(assembler, [nmea_write.vtg(90.0, 0.2)], 1.0)  # at 0.2 m/s it is pure sway
    solution = assembler.solution(1.0)
    assert solution is not None
    assert (solution[0].u, solution[0].v) == (pytest.approx(0.0, abs=1e-4), pytest.approx(0.2, abs=1e-4))
