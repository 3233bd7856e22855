"""The repair and join rules (`formation_config.repair`): pure, deterministic, slot-keeping, checked."""

from __future__ import annotations

import itertools
import math

import pytest

from formation_config.checks import check_formation, has_errors
from formation_config.fileformat import formation_from_mapping
from formation_config.model import LL, LPsi
from formation_config.repair import join, repair
from formation_config.shapes import generate
from formation_config.steady import steady_at


def _shape(name: str, count: int = 7):
    return formation_from_mapping({"fleet": "w", "rate_hz": 20.0, **generate(name, count, 3.0)}, "w.toml")


@pytest.mark.parametrize("shape", ["wedge", "column", "line-abreast", "diamond"])
def test_losing_any_one_or_two_vessels_leaves_a_checked_graph_with_every_slot_kept(shape):
    f = _shape(shape)
    before = steady_at(f, 0.0)
    ids = [v.id for v in f.vessels]
    for lost in [*((x,) for x in ids), *itertools.combinations(ids[:4], 2)]:
        repaired, changes = repair(f, lost)
        assert {v.id for v in repaired.vessels} == set(ids) - set(lost)
        assert not has_errors(check_formation(repaired)), (shape, lost)
        after = steady_at(repaired, 0.0)
        for v in repaired.vessels:  # the steady formation of the rest is unchanged: slots kept
            assert math.dist(after[v.id].point, before[v.id].point) < 1e-9, (lost, v.id)
        moved = {c.vessel for c in changes} - set(lost)
        assert moved == {v.id for v in f.vessels if v.id not in lost and set(v.follow.leaders) & set(lost)}


def test_the_rule_depends_only_on_the_set_of_lost_ids():
    f = _shape("wedge")
    a, _ = repair(f, ["F2", "F4"])
    b, _ = repair(f, ("F4", "F2", "F4", "nobody"))
    assert a == b
    assert repair(f, [])[0] is f


def test_a_stand_in_is_the_first_surviving_ancestor():
    """Wedge: F4 follows F2 (l-psi), F2 follows L1 and F1. With F2 lost F4 follows L1; with F1 and F2
    lost, F3 (which followed L2 and F2) follows L2 and L1, seen well apart from its slot: l-l."""
    f = _shape("wedge")
    r, _ = repair(f, ["F2"])
    assert isinstance(r.vessel("F4").follow, LPsi) and r.vessel("F4").follow.leader == "L1"
    r, _ = repair(f, ["F1", "F2"])
    follow = r.vessel("F3").follow
    assert isinstance(follow, LL) and set(follow.leaders) == {"L1", "L2"}


def test_a_boat_that_comes_back_joins_at_the_tail_and_the_graph_checks():
    f = _shape("wedge")
    repaired, _ = repair(f, ["F2"])
    got = join(repaired, f.vessel("F2"), 3.0)
    assert got is not None
    joined, change = got
    assert not has_errors(check_formation(joined))
    follow = joined.vessel("F2").follow
    assert isinstance(follow, LPsi) and follow.leader in {"F6", "F7"}  # a deepest tail
    assert join(repaired, f.vessel("F2"), 3.0) == got  # deterministic
    assert "joined" in change.text
