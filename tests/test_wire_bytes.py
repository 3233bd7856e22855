"""The bytes on the wire, held still: a sample of every message encodes to the very bytes wire version
9 has always written (stored below as hex; `ContactReport`, tag O, joined version 9 later, its bytes
held from then on), and decoding those bytes gives the message back."""

from __future__ import annotations

import math

import pytest

from swarm.wire import codec
from vessel.model.dynamics import BodyAcceleration, HullState


def samples() -> dict[str, codec.Message]:
    """A message of every kind, with the optional parts both present and absent."""
    hull, accel = HullState(12.5, -3.25, 0.7, 0.5, -0.01, 0.02), BodyAcceleration(0.01, 0.0, -0.001)
    ints = HullState(1, 2, 0, 0, 0, 0), BodyAcceleration(0, 0, 0)  # as a caller may build them: ints stay ints
    ref = tuple(i * 0.25 - 1.0 for i in range(codec.REF_NUMBERS))
    state = codec.VesselState("L1", 1234, 1766000000.125, hull, accel, "formation", 8, ref, 2**52 + 17)
    act = codec.Act("F2", 7, 30.0, 0.1, "formation", 17, (1.0, 2.0), (1.5, math.nan), (0.1, 0.2), (3.0, 4.0), 0.05,
                    ref, codec.encode(state), (12.0, -3.5))
    return {
        "state": state,
        "state_plain": codec.VesselState("F1", 0, 0.0, *ints),
        "telemetry": codec.Telemetry("F1", 99, 12.5, "formation", "ok", 30.0, 0.1, (1.0, 2.0), (1.1, math.nan),
                                     (0.1, 0.2), (3.0, 4.0), 0.05, 1, 3, {"L1": 0.05, "L2": math.nan},
                                     (1.0, 2.0, 0.3), 0.2, (1.0, 2.0, 0.1, 0.5, 0.0, 0.01)),
        "telemetry_plain": codec.Telemetry("F1", 1, 0.5, "init", "", 0.0, 0.0, codec.NAN_PAIR, codec.NAN_PAIR,
                                           codec.NAN_PAIR, codec.NAN_PAIR, math.nan, 0, 0),
        "alert": codec.Alert("F1", 3.5, "warning", "leader.stale", "L1's state is 0.8 s old"),
        "formation": codec.FormationMessage("lake", 'fleet = "lake"\n', 3, 61.0, (("lost", "F2"), ("joined", "F3"))),
        "formation_plain": codec.FormationMessage("lake", ""),
        "command": codec.CommandMessage("clear", "*", 9.0, "operator", "F2"),
        "ack": codec.Ack("F1", "start", True, "formation", "started"),
        "nav": codec.Nav("F1", 42, 2.1, hull, accel),
        "act": act,
        "act_plain": codec.Act("F1", 3, 1.0, 0.0),
        "clock": codec.Clock(42, 2.1),
        "truth": codec.WorldTruth(7, 0.35, (codec.Nav("F1", 7, 0.35, hull, accel),
                                            codec.Nav("F2", 7, 0.35, hull, accel)),
                                  (codec.Act("F1", 7, 0.0, 0.0), codec.Act("F2", 7, 29.5, 0.09)), (act,)),
        "traffic": codec.Traffic(None, 5.0, (codec.Advisory("F1", "F2", 4.9, hull, 3.5, 12.0, 17, 1.5, False),)),
        "traffic_tick": codec.Traffic(8, 0.4, ()),
        "contact": codec.ContactReport("ais-211000001", 1766000000.5, 120.5, -40.25, 3.0, 1.5, 4.5, 1.8, "ais-A",
                                       "ferry"),
        "contact_cleared": codec.ContactReport("kayak", 12.0, 1.0, 2.0, 0.0, 0.0, cleared=True),
    }


# The bytes of each sample as wire version 9 writes them.
EXPECTED = {
    "state": (
        "dc0012a15309a24c31cf0010000000000011cd04d2cb41da50c160080000cb4029000000000000cbc00a000000000000"
        "cb3fe6666666666666cb3fe0000000000000cbbf847ae147ae147bcb3f947ae147ae147bcb3f847ae147ae147bcb0000"
        "000000000000cbbf50624dd2f1a9fca9666f726d6174696f6e089fcbbff0000000000000cbbfe8000000000000cbbfe0"
        "000000000000cbbfd0000000000000cb0000000000000000cb3fd0000000000000cb3fe0000000000000cb3fe8000000"
        "000000cb3ff0000000000000cb3ff4000000000000cb3ff8000000000000cb3ffc000000000000cb4000000000000000"
        "cb4002000000000000cb4004000000000000"
    ),
    "state_plain": "dc0012a15309a246310000cb0000000000000000010200000000000000a469646c6500c0",
    "telemetry": (
        "dc0014a15409a2463163cb4029000000000000a9666f726d6174696f6ea26f6bcb403e000000000000cb3fb999999999"
        "999a92cb3ff0000000000000cb400000000000000092cb3ff199999999999acb7ff800000000000092cb3fb999999999"
        "999acb3fc999999999999a92cb4008000000000000cb4010000000000000cb3fa999999999999a010382a24c31cb3fa9"
        "99999999999aa24c32cb7ff800000000000093cb3ff0000000000000cb4000000000000000cb3fd3333333333333cb3f"
        "c999999999999a96cb3ff0000000000000cb4000000000000000cb3fb999999999999acb3fe0000000000000cb000000"
        "0000000000cb3f847ae147ae147b"
    ),
    "telemetry_plain": (
        "dc0014a15409a2463101cb3fe0000000000000a4696e6974a0cb0000000000000000cb000000000000000092cb7ff800"
        "0000000000cb7ff800000000000092cb7ff8000000000000cb7ff800000000000092cb7ff8000000000000cb7ff80000"
        "0000000092cb7ff8000000000000cb7ff8000000000000cb7ff800000000000000008093cb0000000000000000cb0000"
        "000000000000cb0000000000000000cb7ff8000000000000c0"
    ),
    "alert": (
        "97a14109a24631cb400c000000000000a77761726e696e67ac6c65616465722e7374616c65b74c312773207374617465"
        "20697320302e382073206f6c64"
    ),
    "formation": (
        "97a14609a46c616b65af666c656574203d20226c616b65220a03cb404e8000000000009292a46c6f7374a2463292a66a"
        "6f696e6564a24633"
    ),
    "formation_plain": "97a14609a46c616b65a000cb000000000000000090",
    "command": "97a14309a5636c656172a12acb4022000000000000a86f70657261746f72a24632",
    "ack": "97a14b09a24631a57374617274c3a9666f726d6174696f6ea773746172746564",
    "nav": (
        "9ea14e09a246312acb4000cccccccccccdcb4029000000000000cbc00a000000000000cb3fe6666666666666cb3fe000"
        "0000000000cbbf847ae147ae147bcb3f947ae147ae147bcb3f847ae147ae147bcb0000000000000000cbbf50624dd2f1"
        "a9fc"
    ),
    "act": (
        "dc0010a15809a2463207cb403e000000000000cb3fb999999999999aa9666f726d6174696f6e1192cb3ff00000000000"
        "00cb400000000000000092cb3ff8000000000000cb7ff800000000000092cb3fb999999999999acb3fc999999999999a"
        "92cb4008000000000000cb4010000000000000cb3fa999999999999a9fcbbff0000000000000cbbfe8000000000000cb"
        "bfe0000000000000cbbfd0000000000000cb0000000000000000cb3fd0000000000000cb3fe0000000000000cb3fe800"
        "0000000000cb3ff0000000000000cb3ff4000000000000cb3ff8000000000000cb3ffc000000000000cb400000000000"
        "0000cb4002000000000000cb400400000000000092cb4028000000000000cbc00c000000000000c50102dc0012a15309"
        "a24c31cf0010000000000011cd04d2cb41da50c160080000cb4029000000000000cbc00a000000000000cb3fe6666666"
        "666666cb3fe0000000000000cbbf847ae147ae147bcb3f947ae147ae147bcb3f847ae147ae147bcb0000000000000000"
        "cbbf50624dd2f1a9fca9666f726d6174696f6e089fcbbff0000000000000cbbfe8000000000000cbbfe0000000000000"
        "cbbfd0000000000000cb0000000000000000cb3fd0000000000000cb3fe0000000000000cb3fe8000000000000cb3ff0"
        "000000000000cb3ff4000000000000cb3ff8000000000000cb3ffc000000000000cb4000000000000000cb4002000000"
        "000000cb4004000000000000"
    ),
    "act_plain": (
        "dc0010a15809a2463103cb3ff0000000000000cb0000000000000000a469646c650092cb7ff8000000000000cb7ff800"
        "000000000092cb7ff8000000000000cb7ff800000000000092cb7ff8000000000000cb7ff800000000000092cb7ff800"
        "0000000000cb7ff8000000000000cb7ff8000000000000c0c0c0"
    ),
    "clock": "94a15a092acb4000cccccccccccd",
    "truth": (
        "97a1570907cb3fd6666666666666929aa24631cb4029000000000000cbc00a000000000000cb3fe6666666666666cb3f"
        "e0000000000000cbbf847ae147ae147bcb3f947ae147ae147bcb3f847ae147ae147bcb0000000000000000cbbf50624d"
        "d2f1a9fc9aa24632cb4029000000000000cbc00a000000000000cb3fe6666666666666cb3fe0000000000000cbbf847a"
        "e147ae147bcb3f947ae147ae147bcb3f847ae147ae147bcb0000000000000000cbbf50624dd2f1a9fc9293a24631cb00"
        "00000000000000cb000000000000000093a24632cb403d800000000000cb3fb70a3d70a3d70a919da24632cb403e0000"
        "00000000cb3fb999999999999aa9666f726d6174696f6e1192cb3ff0000000000000cb400000000000000092cb3ff800"
        "0000000000cb7ff800000000000092cb3fb999999999999acb3fc999999999999a92cb4008000000000000cb40100000"
        "00000000cb3fa999999999999a9fcbbff0000000000000cbbfe8000000000000cbbfe0000000000000cbbfd000000000"
        "0000cb0000000000000000cb3fd0000000000000cb3fe0000000000000cb3fe8000000000000cb3ff0000000000000cb"
        "3ff4000000000000cb3ff8000000000000cb3ffc000000000000cb4000000000000000cb4002000000000000cb400400"
        "000000000092cb4028000000000000cbc00c000000000000c50102dc0012a15309a24c31cf0010000000000011cd04d2"
        "cb41da50c160080000cb4029000000000000cbc00a000000000000cb3fe6666666666666cb3fe0000000000000cbbf84"
        "7ae147ae147bcb3f947ae147ae147bcb3f847ae147ae147bcb0000000000000000cbbf50624dd2f1a9fca9666f726d61"
        "74696f6e089fcbbff0000000000000cbbfe8000000000000cbbfe0000000000000cbbfd0000000000000cb0000000000"
        "000000cb3fd0000000000000cb3fe0000000000000cb3fe8000000000000cb3ff0000000000000cb3ff4000000000000"
        "cb3ff8000000000000cb3ffc000000000000cb4000000000000000cb4002000000000000cb4004000000000000"
    ),
    "traffic": (
        "95a15909c0cb4014000000000000919ea24631a24632cb401399999999999a11cb4029000000000000cbc00a00000000"
        "0000cb3fe6666666666666cb3fe0000000000000cbbf847ae147ae147bcb3f947ae147ae147bcb400c000000000000cb"
        "4028000000000000cb3ff8000000000000c2"
    ),
    "traffic_tick": "95a1590908cb3fd999999999999a90",
    "contact": (
        "9da14f09ad6169732d323131303030303031cb41da50c160200000cb405e200000000000cbc044200000000000cb4008000000"
        "000000cb3ff8000000000000cb4012000000000000cb3ffccccccccccccda56169732d41a56665727279c2"
    ),
    "contact_cleared": (
        "9da14f09a56b6179616bcb4028000000000000cb3ff0000000000000cb4000000000000000cb0000000000000000cb00000000"
        "00000000cb7ff8000000000000cb7ff8000000000000a86f70657261746f72a0c3"
    ),
}
# Samples whose numbers were given as ints: decoding gives floats, equal but written otherwise.
GIVEN_AS_INTS = {"state_plain"}


def test_every_message_kind_has_a_sample():
    kinds = {type(msg) for msg in samples().values()}
    assert kinds == set(codec.Message.__args__)  # type: ignore[attr-defined]


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_the_bytes_are_those_of_the_wire_version(name):
    msg = samples()[name]
    assert codec.encode(msg).hex() == "".join(EXPECTED[name])


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_the_stored_bytes_decode_to_the_message(name):
    payload = bytes.fromhex("".join(EXPECTED[name]))
    decoded = codec.decode(payload)
    if name in GIVEN_AS_INTS:
        assert decoded == samples()[name]  # no NaN in these: equality holds field by field
    else:
        assert codec.encode(decoded) == payload  # NaN is not equal to itself; its bytes are
