"""Keys and the wire codec: round trips, and every kind of bad payload rejected."""

from __future__ import annotations

import contextlib
import math
import random

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.wire import codec, keys, messages
from vessel.errors import InputError
from vessel.model.dynamics import BodyAcceleration, HullState

FINITE = st.floats(-1e3, 1e3, allow_nan=False)
ACCEL = st.floats(-100, 100)
IDS = st.from_regex(r"[A-Za-z0-9_\-]{1,12}", fullmatch=True)
MODES = st.sampled_from(sorted(codec.MODES))


def test_keys():
    assert keys.state("lake", "F1") == "swarm/lake/vessel/F1/state"
    assert keys.cmd("lake", "F1") == "swarm/lake/vessel/F1/cmd"
    assert keys.alive("lake", "F1") == "swarm/lake/alive/F1"
    assert keys.formation("lake") == "swarm/lake/formation"
    assert keys.sim_nav("lake", "F1") == "swarm/lake/sim/F1/nav"
    assert keys.all_states("lake") == "swarm/lake/vessel/*/state"
    assert keys.id_from_key("swarm/lake/vessel/F1/telemetry") == "F1"
    assert keys.id_from_key("swarm/lake/formation") is None
    for bad in ("F/1", "F*", "**", "", "a$b", "x?y", "@admin", "a#b"):
        with pytest.raises(InputError):
            keys.state("lake", bad)


hulls = st.builds(HullState, FINITE, FINITE, FINITE, st.floats(-20, 20), st.floats(-20, 20), st.floats(-5, 5))
accels = st.builds(BodyAcceleration, ACCEL, ACCEL, ACCEL)
refs = st.none() | st.tuples(*[FINITE] * codec.REF_NUMBERS)
states = st.builds(codec.VesselState, IDS, st.integers(0, 2**40), FINITE, hulls, accels, MODES,
                   st.integers(0, 15), refs, st.integers(0, codec.EPOCH_LIMIT))


@given(states)
def test_state_round_trip(msg):
    assert codec.decode(codec.encode(msg), "S", msg.id) == msg


@given(st.builds(codec.Telemetry, IDS, st.integers(0, 1000), FINITE, MODES, st.text(max_size=50),
                 st.floats(0, 132), st.floats(-0.6, 0.6), st.tuples(FINITE, FINITE),
                 st.tuples(FINITE, FINITE), st.tuples(FINITE, FINITE), st.tuples(FINITE, FINITE),
                 st.floats(0, 100), st.integers(0, 7), st.integers(0, 10**6),
                 st.dictionaries(IDS, st.floats(0, 100), max_size=2), st.tuples(FINITE, FINITE, FINITE),
                 st.floats(0, 100)))
def test_telemetry_round_trip(msg):
    assert codec.decode(codec.encode(msg), "T", msg.id) == msg


def test_a_reference_must_be_nil_or_all_its_numbers():
    good = codec.VesselState("F1", 1, 0.0, HullState(0, 0, 0, 0, 0, 0), BodyAcceleration(0, 0, 0), "idle", 0,
                             tuple(float(i) for i in range(codec.REF_NUMBERS)))
    assert codec.decode(codec.encode(good), "S").ref == good.ref
    for bad in (good.ref[:-1], (*good.ref[:-1], math.nan), (*good.ref[:-1], "x")):
        items = msgpack.unpackb(codec.encode(good))
        items[-1] = list(bad)
        with pytest.raises(codec.WireError, match="ref"):
            codec.decode(msgpack.packb(items))


@given(st.one_of(
    st.builds(codec.Alert, IDS, FINITE, st.sampled_from(codec.LEVELS), st.text(max_size=20),
              st.text(max_size=100)),
    st.builds(codec.CommandMessage, st.sampled_from(sorted(codec.COMMANDS)), IDS, FINITE, IDS),
    st.builds(codec.Ack, IDS, st.sampled_from(sorted(codec.COMMANDS)), st.booleans(), MODES,
              st.text(max_size=50)),
    st.builds(codec.FormationMessage, IDS, st.text(max_size=300)),
    st.builds(codec.Act, IDS, st.integers(0, 10**6), st.floats(0, 132), st.floats(-0.6, 0.6), MODES,
              st.integers(0, 31), *[st.tuples(FINITE, FINITE)] * 4, st.floats(0, 100), refs,
              st.none() | st.binary(max_size=300), st.none() | st.tuples(FINITE, FINITE)),
    st.builds(codec.Clock, st.integers(0, 10**6), FINITE),
    st.builds(codec.Nav, IDS, st.integers(0, 10**6), FINITE, hulls, accels),
))
def test_other_messages_round_trip(msg):
    assert codec.decode(codec.encode(msg)) == msg


def test_world_truth_round_trip_and_a_plain_act_keeps_its_nans():
    hull, accel = HullState(1, 2, 0.1, 0.5, 0.0, 0.01), BodyAcceleration(0.1, 0.0, 0.0)
    own = codec.encode(codec.VesselState("F2", 7, 0.35, hull, accel, "formation", 1))  # F2's state, in its act
    record = codec.Act("F2", 7, 30.0, 0.1, "formation", 17, (1.0, 2.0), (1.5, 2.5), (0.1, 0.2), (3.0, 4.0), 0.05,
                       tuple(float(i) for i in range(codec.REF_NUMBERS)), own)
    truth = codec.WorldTruth(7, 0.35, (codec.Nav("F1", 7, 0.35, hull, accel), codec.Nav("F2", 7, 0.35, hull, accel)),
                             (codec.Act("F1", 7, 0.0, 0.0), codec.Act("F2", 7, 29.5, 0.09)), (record,))
    assert codec.decode(codec.encode(truth), "W") == truth
    plain = codec.decode(codec.encode(codec.Act("F1", 3, 1.0, 0.0)), "X", "F1")
    assert isinstance(plain, codec.Act) and plain.mode == "idle" and plain.ref is None
    assert math.isnan(plain.error_m) and all(math.isnan(x) for x in (*plain.outputs, *plain.s))
    items = msgpack.unpackb(codec.encode(truth))
    for i, bad in ((4, [["F1", 1.0]]), (5, [["F1", 1.0, "x"]]), (6, [["F2", 1.0]]), (6, "x")):
        broken = list(items)
        broken[i] = bad
        with pytest.raises(codec.WireError):
            codec.decode(msgpack.packb(broken), "W")
    # An act's embedded state is nil or bytes (text, a list or a number is refused), in an act or a record.
    act = msgpack.unpackb(codec.encode(record))
    assert act[-1] == own and codec.decode(codec.encode(record), "X", "F2").state_payload == own
    for bad in ("state", [1, 2], 3):
        with pytest.raises(codec.WireError, match="state is not nil or bytes"):
            codec.decode(msgpack.packb([*act[:-1], bad], use_bin_type=True), "X", "F2")
        broken = list(items)
        broken[6] = [[*items[6][0][:-1], bad]]
        with pytest.raises(codec.WireError, match="state is not nil or bytes"):
            codec.decode(msgpack.packb(broken, use_bin_type=True), "W")


VALID = codec.encode(codec.VesselState("L1", 5, 1.0, HullState(1, 2, 0.1, 0.5, 0.0, 0.0), BodyAcceleration(0, 0, 0),
                                       "formation", 8, None, 2**63 + 7))


def test_version_2_is_refused_with_an_error_naming_both_versions():
    items = msgpack.unpackb(VALID)
    assert items[:4] == ["S", codec.VERSION, "L1", 2**63 + 7]  # the epoch follows the id
    old = ["S", 2, *items[2:3], *items[4:]]  # a version-2 state: no epoch
    with pytest.raises(codec.WireError, match=f"version 2: this node speaks version {codec.VERSION}"):
        codec.decode(msgpack.packb(old), "S", "L1")
    for bad in (-1, -(2**63), 1.5, True, "1", None):  # msgpack cannot carry 2**64 or more
        items[3] = bad
        with pytest.raises(codec.WireError, match="epoch"):
            codec.decode(msgpack.packb(items), "S", "L1")


def test_flat_keeps_every_field_and_adds_the_epoch():
    msg = codec.decode(VALID, "S", "L1")
    flat = codec.flat(msg)
    assert flat["epoch"] == 2**63 + 7 and flat["seq"] == 5 and flat["x"] == 1.0 and flat["u"] == 0.5
    assert {"id", "seq", "t", "x", "y", "theta", "u", "v", "r", "u_dot", "v_dot", "r_dot", "mode", "flags",
            "ref"} < set(flat)


def mutations(rng: random.Random) -> bytes:
    """An invalid payload for L1's state key, of one of many kinds."""
    import msgpack

    fields = ["S", codec.VERSION, "L1", 9, 5, 1.0, 1.0, 2.0, 0.1, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, "formation", 8, None]
    kind = rng.randrange(11)
    if kind == 0:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(0, 80)))
    if kind == 1:
        return VALID[: rng.randrange(0, len(VALID))]
    if kind == 2:
        fields[rng.randrange(5, 15)] = rng.choice([math.nan, math.inf, -math.inf, 1e30, "x", None, [], True])
    elif kind == 3:
        fields[2] = rng.choice(["F1", "L2", "", "L1/x"])
    elif kind == 4:
        fields[0] = rng.choice(["T", "A", "s", 5])
    elif kind == 5:
        fields[1] = rng.choice([0, 2, "3", None, True])
    elif kind == 6:
        fields = fields[: rng.randrange(0, 17)] if rng.random() < 0.5 else [*fields, 0]
    elif kind == 7:
        fields[15] = rng.choice(["flying", "", 3])
    elif kind == 8:
        fields[3] = rng.choice([-1, 1.5, "5", None])  # the epoch
    elif kind == 9:
        fields[4] = rng.choice([-1, 1.5, "5", 2**62 + 1])  # the sequence number
    else:
        return msgpack.packb({"S": fields})
    return msgpack.packb(fields, use_bin_type=True)


def test_every_mutation_is_rejected_with_wire_error():
    rng = random.Random(1)
    for _ in range(5000):
        with pytest.raises(codec.WireError):
            codec.decode(mutations(rng), "S", "L1")


@given(st.binary(max_size=200))
def test_random_bytes_never_raise_anything_else(data):
    with contextlib.suppress(codec.WireError):
        codec.decode(data)


def test_a_formation_carries_its_version_switch_time_and_changes():
    msg = codec.FormationMessage("w", 'fleet = "w"\n', 3, 61.0, (("lost", "F2"), ("joined", "F2")))
    assert codec.decode(codec.encode(msg), "F") == msg
    items = msgpack.unpackb(codec.encode(msg))
    for index, bad, what in ((4, -1, "version"), (6, [["gone", "F2"]], "kind"), (6, [["lost"]], "kind"),
                             (6, "F2", "list"), (5, float("nan"), "switch_at")):
        wrong = list(items)
        wrong[index] = bad
        with pytest.raises(codec.WireError, match=what):
            codec.decode(msgpack.packb(wrong), "F")


ODD_VALUES = [0, 1, -1, 2**62, 2**62 + 1, 2**64, 1.5, -0.0, 1e30, -1e30, math.nan, math.inf, True, False, None, "x",
              "formation", "L1" * 40, [], [1.0] * codec.REF_NUMBERS, 7.0]


def test_the_quick_state_path_takes_what_the_general_one_takes_and_no_more():
    """The state's one-pass decoder (`quick`, compiled from its layout) against its field-by-field
    `decode`: for a field set to each odd value in turn, the quick path gives the same message or
    steps aside."""
    layout = messages.STATE_WIRE
    base = ["S", codec.VERSION, "L1", 9, 5, 1.0, 1.0, 2.0, 0.1, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, "formation", 8,
            [0.5] * codec.REF_NUMBERS]
    cases = [base, [*base[:-1], None]]
    rng = random.Random(3)
    for i in range(2, len(base)):
        cases += [[*base[:i], odd, *base[i + 1:]] for odd in ODD_VALUES]
    cases += [[*base[:-1], [rng.choice(ODD_VALUES[5:13]) for _ in range(codec.REF_NUMBERS)]] for _ in range(30)]
    quick_taken = 0
    for items in cases:
        try:
            general = layout.decode(items)
        except codec.WireError:
            general = None
        quick = layout.quick(items)
        if quick is not None:
            quick_taken += 1
            assert quick == general, items
            assert [type(getattr(quick, f)) for f in ("id", "seq", "t", "ref")] == \
                [type(getattr(general, f)) for f in ("id", "seq", "t", "ref")]
    assert quick_taken >= 30  # the valid cases do go the quick way
