"""Metrics of a run, per follower, as the paper reads its figures.

- error: distance between the follower's control point and where its relation puts it, from the
  true states (not the measurements).
- rms_error_m, max_error_m: over the run after `convergence_window_s` past the entry into formation
  control (from the start for course-keeping runs).
- converged_s: from the entry into formation control until the error first drops below 0.1 m.
- saturated_fraction: share of formation-control ticks in that same window with a saturated
  actuator (the entry transient and a leader's step in speed are not counted).
- heading_final_deg: mean heading over the last 10 s.
- lateral_drift_m: the largest sideways offset of the control point from its place (normal to the
  desired path) within the first 60 s.
- sliding_violations: ticks on which the sliding-condition alert was raised.
- min_separation_m: the smallest CG distance to any other vessel (None for a lone follower).
- shape_error_rms_m, shape_error_max_m: distance of the control point from its slot in the steady
  formation of the virtual leaders at the same time (`formation_config.steady`, evaluated vectorised
  over the whole series), over the window of rms_error_m; samples where the slot is not realisable
  are left out. A run whose formation changed (a repair, a new version: `RunResult.log`) takes the
  engine's own per-tick shape error instead, against the version in force at each tick; wrong_side_s
  is then judged against the relation of the last version.
- wrong_side_s: l-l only (None for l-psi): the time after the entry into formation control during
  which the control point lies on the other side of the line from the first leader to the second
  than the relation's `side` (true leader positions: trajectories, or the leaders' own series).
- zero_thrust_formation_s: the longest unbroken stretch in formation mode with a commanded propeller
  speed below 1 rev/s.

Times are sums of the sample periods (each tick holds for the period up to the next one).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation_config.model import LL
from formation_config.steady import Track, steady_tracks
from sim_harness.engine import MODES, RunResult
from vessel.control.modes import Mode

CONVERGED_M = 0.1
ZERO_THRUST_RPS = 1.0  # a commanded propeller speed below this counts as no thrust
FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def sample_periods(t: FloatArray) -> FloatArray:
    """How long each sample holds: the gap to the next one (the last one: the median gap)."""
    if t.size < 2:
        return np.zeros_like(t)
    gaps = np.diff(t)
    return np.append(gaps, np.median(gaps))


def right_of_line(q1x: FloatArray, q1y: FloatArray, q2x: FloatArray, q2y: FloatArray,
                  px: FloatArray, py: FloatArray) -> FloatArray:
    """Signed distance of p from the line q1 -> q2 [m]: positive to its right (NED: x North, y East),
    the side `vessel.model.relation.desired_point` calls "right"."""
    ex, ey = q2x - q1x, q2y - q1y
    base = np.hypot(ex, ey)
    cross = ex * (py - q1y) - ey * (px - q1x)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(base > 1e-9, cross / np.where(base > 1e-9, base, 1.0), np.nan)


def longest_run(mask: BoolArray, periods: FloatArray) -> float:
    """The longest total of `periods` over an unbroken stretch of True in `mask`."""
    best = current = 0.0
    for on, dt in zip(mask.tolist(), periods.tolist(), strict=True):
        current = current + dt if on else 0.0
        best = max(best, current)
    return best


def _leader_xy(result: RunResult, leader_id: str, t: FloatArray) -> tuple[FloatArray, FloatArray] | None:
    for leader in result.formation.leaders:
        if leader.id == leader_id:
            s = leader.trajectory.sample(t)  # the numbers `instant.body_state` gives, vectorised
            return np.asarray(s.x, dtype=float), np.asarray(s.y, dtype=float)
    series = result.series.get(leader_id)
    if series is None or series["x"].shape != t.shape:
        return None
    return series["x"], series["y"]


def wrong_side_s(result: RunResult, vessel_id: str, entry: float | None) -> float | None:
    """Time after `entry` with the control point on the wrong side of its l-l leaders' line."""
    try:
        follow = result.formation.vessel(vessel_id).follow
    except KeyError:
        return None
    if not isinstance(follow, LL) or len(follow.leaders) != 2:
        return None
    s = result.series[vessel_id]
    t = s["t"]
    first, second = _leader_xy(result, follow.leaders[0], t), _leader_xy(result, follow.leaders[1], t)
    if first is None or second is None:
        return None
    if entry is None:
        return 0.0
    signed = right_of_line(*first, *second, s["px"], s["py"])
    wrong = signed < 0.0 if follow.side == "right" else signed > 0.0
    return float(np.sum(sample_periods(t)[(t >= entry) & wrong]))


def _shape_error(s: dict[str, FloatArray], track: Track | None, window: BoolArray,
                 recorded: bool = False) -> tuple[float | None, float | None]:
    if recorded:  # the engine's own, tick by tick against the version in force at the time
        dist = s["shape"]
        use = window & np.isfinite(dist)
    else:
        if track is None:
            return None, None
        dist = np.hypot(s["px"] - track.point_x, s["py"] - track.point_y)
        use = window & track.realisable & np.isfinite(dist)
    if not use.any():
        return None, None
    return float(np.sqrt(np.mean(dist[use] ** 2))), float(np.max(dist[use]))


def steady_slots(result: RunResult, vessel_id: str) -> Track | None:
    """The vessel's track in the steady formation at the times of its series (None if it has none)."""
    return steady_tracks(result.formation, result.series[vessel_id]["t"]).get(vessel_id)


def follower_metrics(result: RunResult, vessel_id: str, convergence_window_s: float = 30.0,
                     slots: Track | None = None) -> dict[str, Any]:
    """The metrics of one follower; `slots` is its `steady_slots` (computed here if not given)."""
    s = result.series[vessel_id]
    t = s["t"]
    err = s["error"]
    formation_ticks = np.isin(s["mode"], [MODES.index(Mode.FORMATION), MODES.index(Mode.DEGRADED)])
    entry = float(t[np.argmax(formation_ticks)]) if formation_ticks.any() else None
    start = (entry if entry is not None else 0.0) + convergence_window_s
    window = (t >= start) & np.isfinite(err)
    after = err[window]
    converged = None
    if entry is not None:
        below = (t >= entry) & (err < CONVERGED_M)
        if below.any():
            converged = float(t[np.argmax(below)] - entry)
    last = t >= t[-1] - 10.0
    heading = math.degrees(math.atan2(np.mean(np.sin(s["theta"][last])), np.mean(np.cos(s["theta"][last]))))
    early = (t <= 60.0) & np.isfinite(s["lateral"])
    others = [v for v in result.series if v != vessel_id]
    separation = None
    if others:
        separation = float(min(
            np.min(np.hypot(s["x"] - result.series[o]["x"], s["y"] - result.series[o]["y"]))
            for o in others))
    end = t >= t[-1] - 5.0
    if result.log:  # the formation changed during the run: the steady formation of one version will not do
        shape_rms, shape_max = _shape_error(s, None, window, recorded=True)
    else:
        shape_rms, shape_max = _shape_error(s, steady_slots(result, vessel_id) if slots is None else slots, window)
    zero_thrust = (s["mode"] == MODES.index(Mode.FORMATION)) & (np.abs(s["n_cmd"]) < ZERO_THRUST_RPS)
    return {
        "rms_error_m": float(np.sqrt(np.mean(after**2))) if after.size else None,
        "max_error_m": float(np.max(after)) if after.size else None,
        "error_end_m": float(np.nanmean(err[end])),
        "converged_s": converged,
        "formation_entry_s": entry,
        "saturated_fraction": float(np.mean(s["saturated"][window & formation_ticks]))
        if (window & formation_ticks).any() else 0.0,
        "heading_final_deg": heading,
        "lateral_drift_m": float(np.max(np.abs(s["lateral"][early]))) if early.any() else None,
        "sliding_violations": int(np.sum(s["violation"])),
        "min_separation_m": separation,
        "mean_rpm_after_window": float(np.mean(s["n"][window]) * 60.0) if window.any() else None,
        "mean_alpha_deg_after_window": float(np.degrees(np.mean(s["alpha"][window])))
        if window.any() else None,
        "shape_error_rms_m": shape_rms,
        "shape_error_max_m": shape_max,
        "wrong_side_s": wrong_side_s(result, vessel_id, entry),
        "zero_thrust_formation_s": longest_run(zero_thrust, sample_periods(t)),
        "rejoin_longest_s": longest_run(s["mode"] == MODES.index(Mode.REJOIN), sample_periods(t)),
    }


def run_metrics(result: RunResult, convergence_window_s: float = 30.0) -> dict[str, dict[str, Any]]:
    """`follower_metrics` of every vessel with a series; the steady formation is evaluated once."""
    out = {}
    tracks: dict[str, Track] = {}
    times = {vid: s["t"] for vid, s in result.series.items()}
    shared = next(iter(times.values()), None)
    if shared is not None and all(t.shape == shared.shape and np.array_equal(t, shared) for t in times.values()):
        tracks = steady_tracks(result.formation, shared)  # one evaluation for the whole fleet
    for vid in result.series:
        slots = tracks.get(vid) if tracks else steady_slots(result, vid)
        out[vid] = follower_metrics(result, vid, convergence_window_s, slots)
    return out
