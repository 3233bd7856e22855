"""Whether the virtual leaders fly one plan time: the supervisor's check of a leader restarted
without `--epoch` (it flies its plan again from t = 0, hundreds of metres back, and its followers
would report formation with a 200 m error).

Each virtual leader's state gives where it is at its sender time t (wall clock). Its own plan time
tau is found by a search along its trajectory (the nearest point, `plan_time_of`). The leader
furthest along its plan sets the fleet's epoch, t - tau (a restarted leader starts again from 0);
every other leader must be, at its sender time, where that epoch puts it on its own trajectory,
within `TOLERANCE_M` plus the distance it covers in `LAG_S` (the leaders' ticks are not
simultaneous). Held leaders (mode idle: before their start, after a stop) keep no time and are
left out, and so is lockstep, where a leader's states go out ahead of the world's clock.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from formation_config.model import Formation
from formation_config.trajectories import Trajectory

SEARCH_SPAN_S = 4 * 3600.0  # how far along its plan a leader is looked for [s]
SEARCH_STEP_S = 0.5  # the coarse search's step [s], refined to REFINE_STEP_S around the best
REFINE_STEP_S = 0.005
TOLERANCE_M = 1.0
LAG_S = 0.25


# The coarse samples of each trajectory searched, by its identity: a plan does not change, and the
# supervisor looks every half second (sampling 28,800 points is most of a search's cost).
_COARSE: dict[int, tuple[Trajectory, float, np.ndarray, np.ndarray, np.ndarray]] = {}


def _coarse(trajectory: Trajectory, span_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    kept = _COARSE.get(id(trajectory))
    if kept is None or kept[0] is not trajectory or kept[1] != span_s:
        t = np.arange(0.0, span_s + SEARCH_STEP_S, SEARCH_STEP_S)
        p = trajectory.sample(t)
        if len(_COARSE) > 64:  # formations come and go in a long-lived process: keep the newest few
            _COARSE.clear()
        kept = _COARSE[id(trajectory)] = (trajectory, span_s, t, np.asarray(p.x), np.asarray(p.y))
    return kept[2], kept[3], kept[4]


def plan_time_of(trajectory: Trajectory, x: float, y: float, span_s: float = SEARCH_SPAN_S) -> float:
    """The plan time [s] at which `trajectory` passes nearest to (x, y) within [0, span_s] (the
    earliest such time, on a path that comes back to the same place)."""
    coarse, cx, cy = _coarse(trajectory, span_s)
    distance = np.hypot(cx - x, cy - y)
    # The earliest of the nearest: a circle passes the same place once a lap.
    best = float(coarse[int(np.argmax(distance <= distance.min() + 1e-3))])
    fine = np.arange(max(0.0, best - SEARCH_STEP_S), best + SEARCH_STEP_S + REFINE_STEP_S, REFINE_STEP_S)
    q = trajectory.sample(fine)
    return float(fine[int(np.argmin(np.hypot(q.x - x, q.y - y)))])


def plan_time_problems(formation: Formation, states: Mapping[str, tuple[float, float, float]]
                       ) -> dict[str, str]:
    """Leader id -> the sentence of its problem, for the virtual leaders (of `states`: id -> (sender
    time, x, y) of the moving ones) that do not fly the fleet's plan time."""
    leaders = {x.id: x.trajectory for x in formation.leaders if x.id in states}
    if len(leaders) < 2:
        return {}
    taus = {i: plan_time_of(traj, states[i][1], states[i][2]) for i, traj in leaders.items()}
    ref = max(taus, key=lambda i: (taus[i], i))
    epoch = states[ref][0] - taus[ref]
    problems: dict[str, str] = {}
    for i, traj in leaders.items():
        if i == ref:
            continue
        t, x, y = states[i]
        expected = t - epoch
        p = traj.sample(np.array([max(0.0, expected)]))
        off = math.hypot(float(p.x[0]) - x, float(p.y[0]) - y)
        if off > TOLERANCE_M + float(p.speed[0]) * LAG_S:
            problems[i] = (f"{i} is {off:.1f} m from where the fleet's plan time puts it: it flies t = "
                           f"{taus[i]:.1f} s of its plan, {ref} t = {taus[ref]:.1f} s (a leader started "
                           "without --epoch?)")
    return problems
