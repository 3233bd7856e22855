"""The transition to a new slot (`vessel.control.paths`, `vessel.control.transition`): its speed
envelope and ramp against independent answers, and a column opening to line abreast in flight.

The 7-vessel line abreast to column and back is bench/bench_transitions.py (docs/performance.md)."""

from __future__ import annotations

import math
import random
from dataclasses import replace

import numpy as np
import pytest

from formation_config.fileformat import formation_from_mapping
from formation_config.live import SWITCH_DELAY_S
from formation_config.shapes import generate
from formation_config.steady import steady_at
from sim_harness.engine import MODES, RunSettings, run
from sim_harness.environment import Event
from vessel.control.modes import Mode
from vessel.control.paths import Ramp, TransitionSettings, peak_rate, transition_time
from vessel.control.table import PAPER
from vessel.control.transition import Transition, planned_outputs

SETTINGS = TransitionSettings()


def _in_envelope(vx: float, vy: float, slot: tuple[float, float], st: TransitionSettings) -> bool:
    speed = math.hypot(vx, vy)
    off = abs(math.remainder(math.atan2(vy, vx) - math.atan2(slot[1], slot[0]), math.tau))
    return st.steerage_mps - 1e-9 <= speed <= st.max_speed_mps + 1e-9 and off <= st.max_course_offset_rad + 1e-9


def test_the_peak_rate_keeps_the_boat_in_its_envelope_and_no_faster_one_does():
    """Closed forms (astern: V - steerage; ahead: top - V), then sampled: along any direction every
    relative speed up to the peak keeps speed and course in the envelope, and 2 % more leaves it."""
    v = (0.5, 0.0)
    assert peak_rate((-1.0, 0.0), v, SETTINGS) == pytest.approx(0.25)
    assert peak_rate((1.0, 0.0), v, SETTINGS) == pytest.approx(0.4)
    rng = random.Random(3)
    for _ in range(300):
        course = rng.uniform(-math.pi, math.pi)
        slot = (0.5 * math.cos(course), 0.5 * math.sin(course))
        a = rng.uniform(-math.pi, math.pi)
        u = (math.cos(a), math.sin(a))
        peak = peak_rate(u, slot, SETTINGS)
        assert all(_in_envelope(slot[0] + r * u[0], slot[1] + r * u[1], slot, SETTINGS)
                   for r in np.linspace(0.0, peak, 200))
        beyond = 1.02 * peak
        if peak < SETTINGS.max_speed_mps:  # (the top speed also caps the relative speed itself)
            assert not all(_in_envelope(slot[0] + r * u[0], slot[1] + r * u[1], slot, SETTINGS)
                           for r in np.linspace(peak, beyond, 20))
    # 20 m straight astern of the slot at 0.25 m/s, plus the ramp; a short move takes the floor
    assert transition_time((0.0, 0.0), ((-20.0, 0.0), v), SETTINGS) == pytest.approx((20.0, 90.0))
    assert transition_time((0.0, 0.0), ((1.0, 0.0), v), SETTINGS) == pytest.approx((1.0, 60.0))


def test_the_ramp_and_the_planned_outputs_have_the_derivatives_they_claim():
    """sigma' and sigma'' against central differences of sigma, the plateau at 1 / (T - ramp); the
    planned (l, psi) and their rates against differences of the planned point's polar coordinates."""
    ramp = Ramp(5.0, 40.0, 10.0)
    h = 1e-4
    for t in np.linspace(4.0, 46.0, 211):
        _, s_dot, s_ddot = ramp.sample(float(t))
        lo, hi = ramp.sample(float(t) - h), ramp.sample(float(t) + h)
        assert s_dot == pytest.approx((hi[0] - lo[0]) / (2 * h), abs=1e-6)
        assert s_ddot == pytest.approx((hi[1] - lo[1]) / (2 * h), abs=1e-5)
    assert ramp.sample(25.0)[1] == pytest.approx(1.0 / 30.0) and ramp.sample(45.0) == (1.0, 0.0, 0.0)
    slot, offset = (-1.0, 0.0), (3.0, -3.0)
    for t in np.linspace(6.0, 44.0, 77):
        (dist, psi), (l_dot, psi_dot), (l_ddot, psi_ddot) = planned_outputs(slot, offset, ramp.sample(float(t)))
        at = [planned_outputs(slot, offset, ramp.sample(float(t) + k * h))[0] for k in (-1, 1)]
        s_now = ramp.sample(float(t))[0]
        point = (slot[0] + (1 - s_now) * offset[0], slot[1] + (1 - s_now) * offset[1])
        assert (dist, psi) == pytest.approx((math.hypot(*point), math.atan2(point[1], point[0])))
        assert l_dot == pytest.approx((at[1][0] - at[0][0]) / (2 * h), abs=1e-6)
        assert psi_dot == pytest.approx(math.remainder(at[1][1] - at[0][1], math.tau) / (2 * h), abs=1e-6)
        rates = [planned_outputs(slot, offset, ramp.sample(float(t) + k * h))[1] for k in (-1, 1)]
        assert l_ddot == pytest.approx((rates[1][0] - rates[0][0]) / (2 * h), abs=1e-5)
        assert psi_ddot == pytest.approx((rates[1][1] - rates[0][1]) / (2 * h), abs=1e-5)


def _fleet(shape: str):
    return formation_from_mapping({"fleet": "w", "rate_hz": 20.0, **generate(shape, 3, 3.0)}, f"{shape}.toml")


def _quick(context):
    """The transition with a 20 s floor, so that the test is short (the envelope still decides)."""
    return Transition(replace(context, transition=replace(context.transition, min_duration_s=20.0)))


@pytest.mark.slow
def test_a_column_opens_to_line_abreast_on_straight_paths_where_the_planner_fell_to_failsafe():
    """Three boats in column, line abreast applied at 8 s: F3's new relation (l-l on L2 and F1)
    starts on the line of its leaders. Re-entered through the planner it cannot fly formation there
    (singular geometry: failsafe, or rejoin towards where its slot is born). With the transition both
    followers fly straight (seen from the formation) to their slots with the propeller turning, and
    are under 0.10 m when it ends."""
    column, line = _fleet("column"), _fleet("line-abreast")
    old = run(column, RunSettings(duration_s=13.0 + SWITCH_DELAY_S, controller=PAPER.without(Mode.TRANSITION),
                                  events=(Event(8.0, apply=line),), traffic=False))  # (the rule: rejoin first)
    switch = 8.0 + SWITCH_DELAY_S
    after_old = old.series["F3"]["mode"][old.series["F3"]["t"] > switch]
    assert {MODES.index(Mode.FAILSAFE), MODES.index(Mode.REJOIN)} & set(after_old.tolist())
    table = PAPER.with_entry(Mode.TRANSITION, "l-l", _quick).with_entry(Mode.TRANSITION, "l-psi", _quick)
    r = run(column, RunSettings(duration_s=34.0 + switch, controller=table, events=(Event(8.0, apply=line),)))
    for vid in ("F2", "F3"):
        s = r.series[vid]
        after = s["t"] >= switch
        modes = s["mode"][after]
        flown = [MODES[int(m)] for k, m in enumerate(modes) if k == 0 or m != modes[k - 1]]
        assert flown == [Mode.TRANSITION, Mode.FORMATION], vid
        i_end = int(np.flatnonzero(after)[0] + np.flatnonzero(modes == MODES.index(Mode.FORMATION))[0])
        assert float(np.max(s["error"][i_end:])) < 0.10, vid
        moving = after & (s["t"] > switch + 0.2) & (s["t"] < s["t"][i_end])  # the first ticks re-seed the law
        assert float(np.min(s["n_cmd"][moving])) > 5.0, vid
        # Seen from the formation the control point moves on the segment to its slot.
        offsets = []
        for k in np.flatnonzero(after)[: i_end - int(np.flatnonzero(after)[0]): 20]:
            slot = steady_at(line, float(s["t"][k]))[vid].point
            offsets.append((s["px"][k] - slot[0], s["py"][k] - slot[1]))
        start = np.array(offsets[0])
        unit = start / np.linalg.norm(start)
        across = [abs(float(unit[0] * o[1] - unit[1] * o[0])) for o in offsets]
        assert max(across) < 0.3, (vid, max(across))
    sa, sb, sc = (r.series[x] for x in ("F1", "F2", "F3"))
    gaps = [np.hypot(p["x"] - q["x"], p["y"] - q["y"]) for p, q in ((sa, sb), (sa, sc), (sb, sc))]
    assert float(np.min(gaps)) >= column.checks.min_separation_m
