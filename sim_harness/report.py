"""Writing a run: time series as CSV, metrics as JSON, and figures in the manner of the paper's
Figs. 11-24 (trajectory with hulls, desired against actual outputs, inputs n and alpha, states of
the CG) per follower, and two of the whole fleet: every hull's track with its slot in the steady
formation (`fleet.png`), and every follower's formation error against time (`errors.png`).
Matplotlib is imported here only."""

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
from formation_config.steady import steady_tracks
from sim_harness.engine import CHANNELS, MODES, RunResult
from vessel.control.modes import Mode

HULL = np.array([[0.4, 0.0], [0.08, 0.15], [-0.4, 0.15], [-0.4, -0.15], [0.08, -0.15]])


def finite(value: Any) -> Any:
    """`value` with every NaN or infinity (a metric without a value) as None, for JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    return value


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
    """The four figures of one follower: its trajectory, outputs, inputs and states."""
    # A vessel lost during the run (a kill) has no place in the version in force at the end: its
    # figures are drawn all the same, with its leaders unknown and its outputs by number.
    vessel = next((v for v in result.formation.vessels if v.id == vid), None)
    leaders: tuple[str, ...]
    if vessel is None:
        names, leaders, gone = ("output 1", "output 2"), (), " (not in the formation at the end)"
    else:
        names = ("l13", "l23") if vessel.follow.scheme == "l-l" else ("l", "psi")
        leaders, gone = vessel.follow.leaders, ""
    return [_plot_trajectory(result, vid, leaders, gone, out), _plot_outputs(result, vid, names, out),
            _plot_inputs(result, vid, out), _plot_states(result, vid, out)]


STRETCH_OVER = 4.0  # a plan this many times longer than wide is drawn stretched across, and says so


def _scale(ax: Any) -> None:
    """Axes in metres, to scale where the plan is compact; a long thin one (a straight run: 80 m by
    a few) drawn to fill the figure instead, the labels saying the axes are not to scale."""
    width, height = ax.dataLim.width, ax.dataLim.height
    if min(width, height) > 0.0 and max(width, height) <= STRETCH_OVER * min(width, height):
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("East y [m]")
        ax.set_ylabel("North x [m]")
        return
    ax.set_aspect("auto")
    ax.set_xlabel("East y [m] (not to scale: stretched across a long, narrow run)")
    ax.set_ylabel("North x [m]")


def _plot_trajectory(result: RunResult, vid: str, leaders: tuple[str, ...], gone: str, out: Path) -> Path:
    """Figs. 11, 17, 22: the leaders, the CG, the control point and its desired point, hulls every 10 s."""
    s = result.series[vid]
    t = s["t"]
    fig, ax = plt.subplots(figsize=(7, 7))
    for leader in result.formation.leaders:
        tr = leader.trajectory.sample(t)
        ax.plot(tr.y, tr.x, "--", lw=0.8, label=f"{leader.id} (virtual)")
    for other, so in result.series.items():
        if other != vid and other in leaders:
            ax.plot(so["y"], so["x"], "--", lw=0.8, label=f"{other} CG")
    ax.plot(s["y"], s["x"], lw=1.0, label=f"{vid} CG")
    ax.plot(s["py"], s["px"], lw=1.0, label=f"{vid} control point")
    ax.plot(s["pdy"], s["pdx"], ":", lw=1.0, label="desired control point")
    for k in range(0, len(t), int(10 * result.formation.rate_hz)):
        c, sn = math.cos(s["theta"][k]), math.sin(s["theta"][k])
        north = s["x"][k] + HULL[:, 0] * c - HULL[:, 1] * sn
        east = s["y"][k] + HULL[:, 0] * sn + HULL[:, 1] * c
        ax.fill(east, north, fc="none", ec="k", lw=0.7)
    _scale(ax)
    ax.set_title(f"{result.formation.fleet}: {vid} trajectory{gone}")
    ax.legend(fontsize=7)
    path = out / f"{vid}_trajectory.png"
    _save(fig, path)
    return path


def _plot_outputs(result: RunResult, vid: str, names: tuple[str, str], out: Path) -> Path:
    """Figs. 12, 19, 23: the desired (planner) and actual outputs of formation control."""
    s = result.series[vid]
    t = s["t"]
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
    return path


def _plot_inputs(result: RunResult, vid: str, out: Path) -> Path:
    """Figs. 13, 18, 21: the commanded inputs hold over their tick (steps); the actual propeller
    speed lags its command (motor) and the rudder follows at its rate limit."""
    s = result.series[vid]
    t = s["t"]
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, (cmd, act, scale, label) in zip(axes, (("n_cmd", "n", 60.0, "n [rpm]"),
                                                    ("alpha_cmd", "alpha", math.degrees(1.0), "alpha [deg]")),
                                            strict=True):
        ax.step(t, s[cmd] * scale, where="post", lw=0.7, label="commanded")
        if np.isfinite(s[act]).any():
            ax.plot(t, s[act] * scale, lw=1.0, label="actual (plant)")
        else:
            ax.plot([], [], " ", label="actual: not in the recording")
        ax.set_ylabel(label)
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.legend(fontsize=8)
    axes[0].set_title(f"{vid}: inputs")
    path = out / f"{vid}_inputs.png"
    _save(fig, path)
    return path


def _plot_states(result: RunResult, vid: str, out: Path) -> Path:
    """Figs. 14, 20, 24: the states of the CG, and the modes the vessel was in."""
    s = result.series[vid]
    t = s["t"]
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
    return path


def plot_fleet(result: RunResult, out: Path) -> Path:
    """Every hull's control point (solid) against its slot in the steady formation (dotted), its CG
    (faint) with hull outlines, and the virtual leaders' trajectories (dashed)."""
    ids = list(result.series)
    t = result.series[ids[0]]["t"]
    tracks = steady_tracks(result.formation, t)
    fig, ax = plt.subplots(figsize=(9, 8))
    for leader in result.formation.leaders:
        tr = leader.trajectory.sample(t)
        ax.plot(tr.y, tr.x, "--", lw=0.8, color="0.4")
        ax.annotate(leader.id, (float(tr.y[-1]), float(tr.x[-1])), fontsize=8, color="0.3")
    every = max(1, int(20 * result.formation.rate_hz))
    for k, vid in enumerate(ids):
        s = result.series[vid]
        color = f"C{k % 10}"
        ax.plot(s["y"], s["x"], lw=0.6, alpha=0.5, color=color)
        ax.plot(s["py"], s["px"], lw=1.0, color=color, label=vid)
        slot = tracks.get(vid)
        if slot is not None and slot.t.shape == s["t"].shape:
            ax.plot(np.where(slot.realisable, slot.point_y, np.nan), np.where(slot.realisable, slot.point_x, np.nan),
                    ":", lw=1.0, color=color)
        finite = np.flatnonzero(np.isfinite(s["x"]))
        for i in [*finite[::every], *finite[-1:]]:
            c, sn = math.cos(s["theta"][i]), math.sin(s["theta"][i])
            ax.fill(s["y"][i] + HULL[:, 0] * sn + HULL[:, 1] * c, s["x"][i] + HULL[:, 0] * c - HULL[:, 1] * sn,
                    fc="none", ec=color, lw=0.7)
        if finite.size:
            ax.annotate(vid, (float(s["y"][finite[-1]]), float(s["x"][finite[-1]])), fontsize=8, color=color)
    ax.plot([], [], "-", lw=0.6, alpha=0.5, color="0.3", label="CG")
    ax.plot([], [], ":", color="0.3", label="slot of the control point (steady formation)")
    ax.plot([], [], "--", color="0.4", label="virtual leaders")
    _scale(ax)
    ax.set_title(f"{result.formation.fleet}: every control point and its slot; hulls every 20 s")
    ax.legend(fontsize=7, ncol=2)
    path = out / "fleet.png"
    _save(fig, path)
    return path


def plot_errors(result: RunResult, out: Path) -> Path:
    """Every follower's formation error (its relation) and shape error (its slot) against time."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for k, (vid, s) in enumerate(result.series.items()):
        for ax, key in zip(axes, ("error", "shape"), strict=True):
            values = np.where(s[key] > 0.0, s[key], np.nan)  # log axis
            ax.plot(s["t"], values, lw=0.8, color=f"C{k % 10}", label=vid)
        entered = np.isin(s["mode"], [MODES.index(Mode.FORMATION), MODES.index(Mode.DEGRADED)])
        if entered.any():
            axes[0].axvline(float(s["t"][np.argmax(entered)]), color=f"C{k % 10}", lw=0.5, ls=":")
    axes[0].set_ylabel("error to the relation [m]")
    axes[1].set_ylabel("distance to the slot [m]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.set_yscale("log")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=7, ncol=4)
    axes[0].set_title(f"{result.formation.fleet}: formation error of every follower (dotted: entry into formation)")
    path = out / "errors.png"
    _save(fig, path)
    return path


def write_run(result: RunResult, metrics: dict[str, Any], out: Path, plots: bool = True) -> list[Path]:
    """Everything of a run into `out` (created if needed)."""
    out.mkdir(parents=True, exist_ok=True)
    paths = write_series(result, out)
    metrics_path = out / "metrics.json"
    write_text_atomically(metrics_path, json.dumps(finite(metrics), indent=2) + "\n")
    paths.append(metrics_path)
    if plots and result.series:
        for vid in result.series:
            paths.extend(plot_follower(result, vid, out))
        paths += [plot_fleet(result, out), plot_errors(result, out)]
    return paths
