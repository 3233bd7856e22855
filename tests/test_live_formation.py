"""Live formations in the in-process engine (`formation_config.live`): repair after a loss, a boat that
comes back at the tail, and versions that are applied or refused.

The repair and join rules themselves are `tests/test_repair.py`; here the fleet flies them."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from formation_config.checks import check_formation, has_errors
from formation_config.fileformat import formation_from_mapping
from formation_config.model import LL, LPsi
from formation_config.shapes import generate
from sim_harness.engine import MODES, RunSettings, run
from sim_harness.environment import Event
from vessel.control.modes import Mode

FORMATION = MODES.index(Mode.FORMATION)


def _wedge():
    return formation_from_mapping({"fleet": "w", "rate_hz": 20.0, **generate("wedge", 7, 3.0)}, "w.toml")


def _closest(r, after_s: float = 0.0) -> float:
    out = np.inf
    for a, b in itertools.combinations(r.series, 2):
        sa, sb = r.series[a], r.series[b]
        use = sa["t"] >= after_s
        out = min(out, float(np.hypot(sa["x"] - sb["x"], sa["y"] - sb["y"])[use].min()))
    return out


@pytest.mark.slow
def test_a_lost_vessel_is_repaired_around_and_comes_back_at_the_tail():
    """F2 of the wedge killed at 20 s: at 23 s (the repair delay) its follower F4 follows its
    stand-in (F3 follows L2 and F1, and is left as it is), the graph passes check, and every
    remaining follower is under 0.10 m by 80 s; no two hulls (the drifting F2 included) come nearer
    than the minimum separation. Restarted at 40 s, F2 joins behind a tail and gets there."""
    f = _wedge()
    r = run(f, RunSettings(duration_s=260.0, repair=True,
                           events=(Event(20.0, kill="F2"), Event(40.0, restart="F2"))))
    repairs = [e for e in r.log if "lost" in e.text]
    assert repairs and repairs[0].t == pytest.approx(20.0 + f.repair_delay_s)
    assert "F4: now" in repairs[0].text and "F3" not in repairs[0].text
    joins = [e for e in r.log if "joined" in e.text]
    assert joins and joins[0].t == pytest.approx(40.0)
    assert not has_errors(check_formation(r.formation))  # the version in force at the end
    for vid, s in r.series.items():
        if vid == "F2":
            continue
        late = s["t"] >= 80.0
        assert np.all(s["mode"][late] == FORMATION), vid
        assert float(np.max(s["error"][late])) < 0.10, vid
    back = r.series["F2"]
    assert float(back["error"][-1]) < 0.10
    assert _closest(r) >= f.checks.min_separation_m


def test_a_version_that_fails_its_checks_is_refused_and_nothing_changes():
    """A version whose F1 follows L1 and L1 again (a singular l-l pair) is refused with its finding
    at 5 s, and one where F1 follows F2, which follows F1 (a cycle), at 6 s; every track equals, to
    the bit, the run without the requests."""
    f = _wedge()
    f1 = f.vessel("F1")
    assert isinstance(f1.follow, LL) and "F1" in f.vessel("F2").follow.leaders
    bad = replace(f, vessels=tuple(replace(v, follow=LL(("L1", "L1"), f1.follow.l_m, "right")) if v.id == "F1" else v
                                   for v in f.vessels))
    cycle = replace(f, vessels=tuple(replace(v, follow=LPsi("F2", 3.0, np.pi)) if v.id == "F1" else v
                                     for v in f.vessels))
    plain = run(f, RunSettings(duration_s=12.0))
    asked = run(f, RunSettings(duration_s=12.0, events=(Event(5.0, apply=bad), Event(6.0, apply=cycle))))
    assert [e.level for e in asked.log] == ["error", "error"] and all("refused" in e.text for e in asked.log)
    assert "F1" in asked.log[0].text
    assert "cycle" in asked.log[1].text, asked.log[1].text
    for vid in plain.series:
        for channel in ("x", "y", "theta", "n_cmd", "alpha_cmd"):
            assert np.array_equal(plain.series[vid][channel], asked.series[vid][channel]), (vid, channel)


def test_two_versions_asked_for_in_a_row_are_two_numbers_and_a_refusal_after_them_the_next():
    """Two applies before the first has switched: versions 1 and 2, in force in turn; a refusal
    asked for right after names 3, not a number already given out."""
    from formation_config.live import SWITCH_DELAY_S, LiveFormation

    f = _wedge()
    farther = replace(f, vessels=tuple(replace(v, follow=replace(v.follow, l_m=v.follow.l_m + 0.5))
                                       if isinstance(v.follow, LPsi) else v for v in f.vessels))
    live = LiveFormation(f, f)
    assert live.apply(farther, 10.0, {}, problems=[]) and live.apply(f, 10.5, {}, problems=[])
    assert not live.apply(f, 10.6, {}, problems=["a made-up problem"])
    assert [e.text.split(",")[0].split(":")[0] for e in live.log] == [
        "version 1 announced", "version 2 announced", "version 3 refused"]
    live.tick(10.0 + SWITCH_DELAY_S)
    assert live.version == 1 and live.current is farther
    live.tick(10.5 + SWITCH_DELAY_S)
    assert live.version == 2 and live.current is f and live.next_version() == 3
