"""The messages' layouts (swarm.wire.layout): the one-pass decoder compiled from each agrees with the
field-by-field one on every message with each field in turn set to odd values, and every refusal
names the field at fault."""

from __future__ import annotations

import math

import msgpack
import pytest

from swarm.wire import codec
from swarm.wire.kinds import Spread
from swarm.wire.layout import Layout, Rows
from swarm.wire.messages import LAYOUTS
from tests.test_wire_bytes import GIVEN_AS_INTS, samples

ODD = [0, 1, -1, 2**62, 2**62 + 1, 2**64 - 1, 1.5, -0.0, 1e30, -1e30, math.nan, math.inf, -math.inf, True, False,
       None, "", "x", "formation", "lost", "L1" * 40, b"\x00", [], [1.0], [1.0, math.nan], [0.5] * 15, {}, {"L1": 1.0},
       {1: 1.0}, {"L1": "x"}, [["lost", "F2"]], [[]]]
ODD += ["x" * n for n in (16, 17, 64, 65, 100, 101, 1000, 1001, 2000, 2001)]  # each text limit, and one over
BY_TAG = {layout.tag: layout for layout in LAYOUTS}


def _outcome(layout: Layout, items: list) -> object:
    """What `decode` makes of the items: the message's bytes (so that an int is not a float and NaN is
    itself), or the error."""
    try:
        return codec.encode(layout.decode(items))
    except codec.WireError as exc:
        return f"refused: {exc}"


def _variants(items: list, start: int) -> list[list]:
    """`items` with each item from `start` on set to each odd value in turn."""
    return [[*items[:i], odd, *items[i + 1:]] for i in range(start, len(items)) for odd in ODD]


@pytest.mark.parametrize("name", sorted(samples()))
def test_the_quick_decoder_gives_what_the_general_one_gives_or_steps_aside(name):
    msg = samples()[name]
    items = msgpack.unpackb(codec.encode(msg))
    layout = BY_TAG[items[0]]
    if name not in GIVEN_AS_INTS:  # the common case goes the quick way
        assert codec.encode(layout.quick(items)) == codec.encode(msg)
    taken = 0
    for case in [items, *_variants(items, 2)]:
        quick = layout.quick(case)
        if quick is not None:
            taken += 1
            assert codec.encode(quick) == _outcome(layout, case), case
    assert taken >= 1 or name in GIVEN_AS_INTS


@pytest.mark.parametrize("name", ["truth", "traffic", "formation"])
def test_rows_decode_the_same_either_way(name):
    items = msgpack.unpackb(codec.encode(samples()[name]))
    layout = BY_TAG[items[0]]
    rows_at = [2 + i for i, kind in enumerate(layout.kinds.values()) if isinstance(kind, Rows)]
    taken = 0
    for at in rows_at:
        for row in [items[at][0], *_variants(items[at][0], 0)]:
            case = [*items[:at], [row, *items[at][1:]], *items[at + 1:]]
            quick = layout.quick(case)
            if quick is not None:
                taken += 1
                assert codec.encode(quick) == _outcome(layout, case), row
    assert taken >= len(rows_at)


@pytest.mark.parametrize("layout", LAYOUTS, ids=lambda layout: layout.tag)
def test_every_refusal_names_its_field(layout):
    msg = next(m for m in samples().values() if type(m) is layout.cls)
    items = msgpack.unpackb(codec.encode(msg))
    at = 2
    for name, kind in layout.kinds.items():
        names = list(kind.parts) if isinstance(kind, Spread) else [name]
        for k, item_name in enumerate(names):
            case = [*items[:at + k], object(), *items[at + k + 1:]]  # no kind takes an object
            with pytest.raises(codec.WireError) as refused:
                layout.decode(case)
            assert (item_name if name != "state_payload" else "state") in str(refused.value), (name, refused.value)
            assert layout.quick(case) is None
        at += len(names)


def test_each_message_type_has_one_layout_and_tag():
    assert len({layout.tag for layout in LAYOUTS}) == len({layout.cls for layout in LAYOUTS}) == len(LAYOUTS) == 12
    for layout in LAYOUTS:
        assert "def quick(items)" in layout.quick_source and "def items(msg)" in layout.items_source
