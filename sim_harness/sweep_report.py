"""What a sweep leaves: `sweep.json` (settings and every run), the pass-rate table and the polar figure
of the worst follower's rms error by disturbance direction (matplotlib loaded only to draw it)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

from formation_config.files import write_atomically, write_text_atomically
from formation_config.text import table
from sim_harness.scenarios import Scenario
from sim_harness.sweep import SweepSpec, grid

CHECK_ORDER = ("rms_error_m", "max_error_m", "shape_error_max_m", "converged_s", "wrong_side_s", "min_separation_m",
               "saturated_fraction", "zero_thrust_formation_s", "rejoin_longest_s", "error")


def settings_of(scenario: Scenario, spec: SweepSpec, duration_s: float) -> dict[str, Any]:
    points = grid(spec.directions, spec.forces_n, spec.seeds)
    return {
        "formation": scenario.name, "source": scenario.formation.source,
        "directions_deg": sorted({p.direction_deg for p in points if p.direction_deg is not None}),
        "forces_n": list(spec.forces_n), "seeds": list(range(1, spec.seeds + 1)), "plant": spec.plant,
        "noise": scenario.noise, "duration_s": duration_s, "runs": len(points),
        "criteria": {**asdict(spec.criteria),
                     "min_separation_m": scenario.formation.checks.min_separation_m},
    }


def worst_rms(run: dict[str, Any]) -> float:
    """The largest rms error of any follower of a run (NaN if none has one)."""
    values = [m["rms_error_m"] for m in run["followers"].values() if m["rms_error_m"] is not None]
    return max(values) if values else math.nan


def _worst(runs: list[dict[str, Any]], key: str) -> float | None:
    values = [m[key] for r in runs for m in r["followers"].values() if m[key] is not None]
    return max(values) if values else None


def summary(runs: list[dict[str, Any]], forces_n: tuple[float, ...]) -> dict[str, Any]:
    """The pass rate overall and per force, the worst errors per force and which checks failed."""

    def rate(rows: list[dict[str, Any]]) -> dict[str, Any]:
        passed = sum(1 for r in rows if r["pass"])
        checks: dict[str, int] = {}
        for r in rows:
            failed = {f["check"] for f in r["failures"]} | ({"error"} if "error" in r else set())
            for name in failed:
                checks[name] = checks.get(name, 0) + 1
        checks = {name: checks[name] for name in CHECK_ORDER if name in checks}
        return {"runs": len(rows), "passed": passed, "pass_rate": passed / len(rows) if rows else None,
                "worst_rms_error_m": _worst(rows, "rms_error_m"), "worst_max_error_m": _worst(rows, "max_error_m"),
                "worst_shape_error_max_m": _worst(rows, "shape_error_max_m"), "runs_failing_check": checks}

    return {**rate(runs), "per_force": {f"{force:g}": rate([r for r in runs if r["force_n"] == force])
                                        for force in forces_n}}


def write_json(path: Path, document: dict[str, Any]) -> None:
    write_text_atomically(path, json.dumps(document, indent=2, allow_nan=False) + "\n")


def write_polar(path: Path, runs: list[dict[str, Any]], forces_n: tuple[float, ...], title: str,
                rms_limit_m: float) -> None:
    """Worst follower rms error [m] by the direction the disturbance comes from, a line per force
    (the worst over the seeds; force 0, which has no direction, as a dashed circle). The radius turns
    logarithmic when the largest error is over ten times the limit."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.projections.polar import PolarAxes

    fig = plt.figure(figsize=(6.4, 6.4))
    ax = fig.add_subplot(projection="polar")
    assert isinstance(ax, PolarAxes)
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)  # compass bearings, clockwise from North
    ring = np.linspace(0.0, 2.0 * math.pi, 181)
    for force in forces_n:
        rows = [r for r in runs if r["force_n"] == force]
        if not rows:
            continue
        if force == 0.0:
            value = max((worst_rms(r) for r in rows), default=math.nan)
            ax.plot(ring, np.full_like(ring, value), "--", label="0 N")
            continue
        directions = sorted({r["direction_deg"] for r in rows})
        worst = [max(worst_rms(r) for r in rows if r["direction_deg"] == d) for d in directions]
        angles = np.radians([*directions, directions[0]])
        ax.plot(angles, [*worst, worst[0]], "o-", label=f"{force:g} N")
    ax.plot(ring, np.full_like(ring, rms_limit_m), ":", color="grey", label=f"limit {rms_limit_m:g} m")
    values = [worst_rms(r) for r in runs]
    finite = [v for v in values if math.isfinite(v) and v > 0.0]
    if finite and max(finite) > 10.0 * rms_limit_m:  # a log radius keeps the small errors readable
        ax.set_rscale("log")
        ax.set_rlim(min(0.5 * min(finite), 0.5 * rms_limit_m), 2.0 * max(finite))
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    fig.tight_layout()
    write_atomically(path, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    plt.close(fig)


SHORT = {"rms_error_m": "rms", "max_error_m": "max", "shape_error_max_m": "shape", "converged_s": "converged",
         "wrong_side_s": "wrong side", "min_separation_m": "separation", "saturated_fraction": "saturated",
         "zero_thrust_formation_s": "zero thrust", "rejoin_longest_s": "rejoin", "error": "error"}


def _fmt(x: Any, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def summary_table(result: dict[str, Any]) -> str:
    """The pass rate per force and overall, with the worst errors and the checks that failed."""
    rows = []
    parts = [(f"{force} N", s) for force, s in result["per_force"].items()] + [("all", result)]
    for name, s in parts:
        failing = ", ".join(f"{SHORT.get(check, check)} {count}" for check, count in s["runs_failing_check"].items())
        rows.append([name, s["runs"], s["passed"], "-" if s["pass_rate"] is None else f"{100 * s['pass_rate']:.0f} %",
                     _fmt(s["worst_rms_error_m"]), _fmt(s["worst_max_error_m"]), _fmt(s["worst_shape_error_max_m"]),
                     failing or "-"])
    return table(["force", "runs", "passed", "pass rate", "worst rms [m]", "worst max [m]", "worst shape [m]",
                  "runs failing each check"], rows)
