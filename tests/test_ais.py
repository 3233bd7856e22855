"""AIS contacts: sentences pyais encodes (types 1, 18 and the two-part 5) sent over loopback UDP
become contacts at their position within 1e-4 deg, with their course, speed and size; a malformed
sentence is counted and told, and the reader goes on; contacts age out with their class's reporting
interval (a moored class A vessel is kept between its 3-minute reports)."""

from __future__ import annotations

import math
import socket

import pymap3d
from pyais.encode import encode_dict

from swarm.core.contacts import KNOT_MPS, AisContacts
from swarm.roles.ais import AisReceiver
from tests.zenoh_helpers import wait_until

ORIGIN = (47.28, 8.56, 0.0)


def _sentences(**fields: object) -> list[str]:
    return encode_dict(fields, talker_id="AI", radio_channel="A")


def test_sentences_over_udp_become_contacts_and_a_bad_one_is_told_not_fatal():
    alerts: list[tuple[str, str, str]] = []
    rx = AisReceiver("127.0.0.1", 0, ORIGIN, alert=lambda *a: alerts.append(a))
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        ferry = _sentences(type=1, mmsi=211000001, lat=47.2812, lon=8.5634, course=90.0, speed=6.0, heading=91,
                           status=0)
        kayak = _sentences(type=18, mmsi=211000002, lat=47.2795, lon=8.5588, course=180.0, speed=2.5, heading=181)
        size = _sentences(type=5, mmsi=211000001, shipname="FERRY", to_bow=20, to_stern=10, to_port=4,
                          to_starboard=5)
        assert len(size) == 2  # type 5 takes two sentences
        for line in [*ferry, *kayak, "!AIVDM,1,1,,A,13u?etPv2;0n:dDPwUM1U1Cb069D,0*FF", "not nmea at all", *size]:
            out.sendto(line.encode(), ("127.0.0.1", rx.port))
        assert wait_until(lambda: rx.book.received >= 6 and len(rx.contacts()) == 2
                          and getattr(rx.book.contacts.get("ais-211000001"), "length_m", None) is not None, 10.0)
        got = {c.id: c for c in rx.contacts()}
        f, k = got["ais-211000001"], got["ais-211000002"]
        assert abs(f.lat_deg - 47.2812) < 1e-4 and abs(f.lon_deg - 8.5634) < 1e-4
        assert abs(k.lat_deg - 47.2795) < 1e-4 and abs(k.lon_deg - 8.5588) < 1e-4
        north, east, _ = pymap3d.geodetic2ned(47.2812, 8.5634, 0.0, *ORIGIN)
        assert math.hypot(f.x - north, f.y - east) < 0.2  # 1e-4 deg of latitude is 11 m: well within
        assert f.source == "ais-A" and k.source == "ais-B"
        assert math.isclose(f.course_rad, math.radians(90.0)) and math.isclose(f.speed_mps, 6.0 * KNOT_MPS)
        assert (f.name, f.length_m, f.beam_m) == ("FERRY", 30.0, 9.0) and k.length_m is None
        assert rx.book.malformed == 2 and alerts and alerts[0][1] == "ais.malformed"
        assert "AIS sentence(s) not read" in alerts[0][2]
    finally:
        out.close()
        rx.close()


def test_contacts_age_out_by_their_class_and_state():
    book = AisContacts(ORIGIN)
    moored = _sentences(type=1, mmsi=211000003, lat=47.28, lon=8.56, course=0.0, speed=0.0, heading=0, status=5)
    under_way = _sentences(type=1, mmsi=211000004, lat=47.281, lon=8.56, course=0.0, speed=5.0, heading=0, status=0)
    slow_b = _sentences(type=18, mmsi=211000005, lat=47.282, lon=8.56, course=0.0, speed=1.0, heading=0)
    for line in [*moored, *under_way, *slow_b]:
        book.feed(line.encode(), 1000.0)
    assert len(book.fresh(1000.0 + 29.0)) == 3
    assert {c.id for c in book.fresh(1000.0 + 31.0)} == {"ais-211000003", "ais-211000005"}  # 3 x 10 s
    assert {c.id for c in book.fresh(1000.0 + 539.0)} == {"ais-211000003", "ais-211000005"}  # 3 x 3 min
    assert book.fresh(1000.0 + 541.0) == []


def test_hw_ais_monitor_prints_the_contacts_it_hears():
    import subprocess
    import sys
    import threading

    from swarm.runtime.processes import free_udp_port
    from tests.zenoh_helpers import ROOT

    port = free_udp_port()
    argv = [sys.executable, "-m", "swarm", "hw", "ais", "monitor", "--udp", f"127.0.0.1:{port}",
            "--origin", "47.28,8.56", "--seconds", "30", "--rate-hz", "5"]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    lines: list[str] = []
    seen = threading.Event()

    def read() -> None:
        for line in p.stdout or []:
            lines.append(line)
            if line.startswith("ais-211000001 -:"):
                seen.set()

    threading.Thread(target=read, daemon=True).start()
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sentence = _sentences(type=1, mmsi=211000001, lat=47.2812, lon=8.5634, course=90.0, speed=6.0, heading=91)
        while not seen.wait(0.2) and p.poll() is None:  # until it listens and has printed the contact
            out.sendto(sentence[0].encode(), ("127.0.0.1", port))
    finally:
        out.close()
        p.terminate()
        p.wait(timeout=20)
    line = next(x for x in lines if x.startswith("ais-211000001"))
    assert "course 90 deg, 3.09 m/s (ais-A)" in line, line


def test_hw_ais_monitor_refuses_a_rate_of_zero(capsys):
    from swarm.cli import main

    assert main(["hw", "ais", "monitor", "--udp", "127.0.0.1:1", "--origin", "47,8", "--rate-hz", "0"]) == 2
    assert "--rate-hz must be a positive number" in capsys.readouterr().err
