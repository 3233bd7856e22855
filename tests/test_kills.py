"""A boat with followers killed in a deep formation: no hull, the dead one included, comes within the
minimum separation, and the repaired formation flies again.

The 9-boat diamond of the shape generator (3.5 m) with F2 killed, and the 7-vessel wedge (3 m) with
F1 killed, each at 60 s of a 180 s in-process run under 3 N from 45 and from 225 deg, worst-corner
plant, noise on. The dead hull drifts on in the simulation; the traffic rule predicts its drift
from its last disturbance estimate (`swarm.core.lost`) and every boat keeps the room of its doubt.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from formation_config.fileformat import formation_from_mapping
from formation_config.shapes import generate
from sim_harness.engine import RunSettings, run
from sim_harness.environment import EnvironmentSpec, Event

KILL_AT_S = 60.0
CASES = [("diamond", 9, 3.5, "F2", 45.0), ("diamond", 9, 3.5, "F2", 225.0),
         ("wedge", 7, 3.0, "F1", 45.0), ("wedge", 7, 3.0, "F1", 225.0)]


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "count", "spacing", "kill", "from_deg"), CASES,
                         ids=[f"{k}-{n}-{v}-{int(d)}" for k, n, _, v, d in CASES])
def test_no_hull_comes_within_the_separation_and_the_rest_fly_again(kind, count, spacing, kill, from_deg):
    f = formation_from_mapping({"fleet": kind, "rate_hz": 20.0, **generate(kind, count, spacing)}, f"{kind}.toml")
    r = run(f, RunSettings(duration_s=180.0, environment=EnvironmentSpec(3.0, from_deg=from_deg),
                           events=(Event(KILL_AT_S, kill=kill),)))
    s = r.series
    after = s[kill]["t"] >= KILL_AT_S
    closest = min(float(np.hypot(s[a]["x"] - s[b]["x"], s[a]["y"] - s[b]["y"])[after].min())
                  for a, b in itertools.combinations([v.id for v in f.vessels], 2))
    assert closest >= f.checks.min_separation_m, closest
    repaired = KILL_AT_S + f.repair_delay_s
    late = 0.0  # how long after the repair a remaining follower was last more than 0.10 m off its slot
    for v in f.vessels:
        if v.id == kill:
            continue
        t, e = s[v.id]["t"], s[v.id]["error"]
        off = (t >= repaired) & ~(e <= 0.10)
        assert np.isfinite(e[t >= repaired]).all(), v.id  # a follower always has a slot, or the point it is born at
        if off.any():
            late = max(late, float(t[off][-1]) - repaired)
    assert late <= 60.0, late
