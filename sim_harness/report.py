"""Writing a run: time series as CSV, metrics as JSON, and figures in the manner of the paper's
Figs. 11-24 (trajectory with hulls, desired against actual outputs, inputs n and alpha, states of
the CG). Matplotlib is imported here only."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from formation_config.files import write_atomically, write_text_atomically
from sim_harness.engine import CHANNELS, MODES, RunResult

HULL = np.array([[0.4, 0.0], [0.08, 0.15], [-0.4, 0.15], [-0.4, -0.15], [0.08, -0.15]])


def write_series(result: RunResult, out: Path) -> list[Path]:
    paths = []
    for vid, s in result.series.items():
        path = out / f"{vid}.csv"

        def write(tmp: Path, s: dict[str, np.ndarray] = s) -> None:
            with tmp.open("w", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh)
                w.writerow(CHANNELS)
                for row in zip(*(s[c] for c in CHANNELS), strict=True):
                    w.writerow([f"{x:.9g}" for x in row])

        write_atomically(path, write)
        paths.append(path)
    return paths


def _save(fig: Any, path: Path) -> None:
    fig.tight_layout()
    write_atomically(path, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    plt.close(fig)


def plot_follower(result: RunResult, vid: str, out: Path) -> list[Path]:
    s = result.series[vid]
    t = s["t"]
    vessel = result.formation.vessel(vid)
    names = ("l13", "l23") if vessel.follow.scheme == "l-l" else ("l", "psi")
    paths = []
    # Trajectory (Figs. 11, 17, 22): leaders, CG, control point, hulls every 10 s.
    fig, ax = plt.subplots(figsize=(7, 7))
    for leader in result.formation.leaders:
        tr = leader.trajectory.sample(t)
        ax.plot(tr.y, tr.x, "--", lw=0.8, label=f"{leader.id} (virtual)")
    for other, so in result.series.items():
        if other != vid and other in vessel.follow.leaders:
            ax.plot(so["y"], so["x"], "--", lw=0.8, label=f"{other} CG")
    ax.plot(s["y"], s["x"], lw=1.0, label=f"{vid} CG")
    ax.plot(s["py"], s["px"], lw=1.0, label=f"{vid} control point")
    ax.plot(s["pdy"], s["pdx"], ":", lw=1.0, label="desired control point")
    for k in range(0, len(t), int(10 * result.formation.rate_hz)):
        c, sn = math.cos(s["theta"][k]), math.sin(s["theta"][k])
        north = s["x"][k] + HULL[:, 0] * c - HULL[:, 1] * sn
        east = s["y"][k] + HULL[:, 0] * sn + HULL[:, 1] * c
        ax.fill(east, north, fc="none", ec="k", lw=0.7)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("East y [m]")
    ax.set_ylabel("North x [m]")
    ax.set_title(f"{result.formation.fleet}: {vid} trajectory")
    ax.legend(fontsize=7)
    path = out / f"{vid}_trajectory.png"
    _save(fig, path)
    paths.append(path)
    # Outputs (Figs. 12, 19, 23).
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k, ax in enumerate(axes):
        scale = math.degrees(1.0) if names[k] == "psi" else 1.0
        ax.plot(t, s[f"y{k + 1}"] * scale, label=f"{names[k]} actual")
        ax.plot(t, s[f"yd{k + 1}"] * scale, "--", label=f"{names[k]} desired (planner)")
        ax.set_ylabel(f"{names[k]} [{'deg' if names[k] == 'psi' else 'm'}]")
        ax.legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    axes[0].set_title(f"{vid}: desired and actual outputs (formation control)")
    path = out / f"{vid}_outputs.png"
    _save(fig, path)
    paths.append(path)
    # Inputs (Figs. 13, 18, 21).
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    axes[0].plot(t, s["n_cmd"] * 60.0, lw=0.6, label="commanded")
    axes[0].plot(t, s["n"] * 60.0, lw=1.0, label="actual")
    axes[0].set_ylabel("n [rpm]")
    axes[1].plot(t, np.degrees(s["alpha_cmd"]), lw=0.6, label="commanded")
    axes[1].plot(t, np.degrees(s["alpha"]), lw=1.0, label="actual")
    axes[1].set_ylabel("alpha [deg]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.legend(fontsize=8)
    axes[0].set_title(f"{vid}: inputs")
    path = out / f"{vid}_inputs.png"
    _save(fig, path)
    paths.append(path)
    # States of the CG (Figs. 14, 20, 24).
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    panels = [("x", "x [m]", 1.0), ("y", "y [m]", 1.0), ("theta", "theta [deg]", math.degrees(1.0)),
              ("u", "u [m/s]", 1.0), ("v", "v [m/s]", 1.0), ("r", "r [deg/s]", math.degrees(1.0))]
    for ax, (key, label, scale) in zip(axes.T.flat, panels, strict=True):
        values = np.unwrap(s[key]) if key == "theta" else s[key]
        ax.plot(t, values * scale, lw=0.8)
        ax.set_ylabel(label)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{vid}: state of the CG; modes {', '.join(sorted({MODES[int(m)] for m in s['mode']}))}")
    path = out / f"{vid}_states.png"
    _save(fig, path)
    paths.append(path)
    return paths


def write_run(result: RunResult, metrics: dict[str, Any], out: Path, plots: bool = True) -> list[Path]:
    """Everything of a run into `out` (created if needed)."""
    out.mkdir(parents=True, exist_ok=True)
    paths = write_series(result, out)
    metrics_path = out / "metrics.json"
    write_text_atomically(metrics_path, json.dumps(metrics, indent=2) + "\n")
    paths.append(metrics_path)
    if plots:
        for vid in result.series:
            paths.extend(plot_follower(result, vid, out))
    return paths
