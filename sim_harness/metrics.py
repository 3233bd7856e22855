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
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim_harness.engine import MODES, RunResult
from vessel.control.modes import Mode

CONVERGED_M = 0.1


def follower_metrics(result: RunResult, vessel_id: str, convergence_window_s: float = 30.0) -> dict[str, Any]:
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
    }


def run_metrics(result: RunResult, convergence_window_s: float = 30.0) -> dict[str, dict[str, Any]]:
    return {vid: follower_metrics(result, vid, convergence_window_s) for vid in result.series}
