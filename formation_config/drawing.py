"""Drawings of the steady formation. Imported only when a drawing is asked for (matplotlib)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from formation_config.checks import Finding
from formation_config.files import write_atomically
from formation_config.model import LL, Formation, LPsi
from formation_config.steady import steady_at, steady_tracks

BOAT_LENGTH_M = 0.8  # the paper's boat (Fig. 1)
BOAT_BEAM_M = 0.3


def _hull(x: float, y: float, heading: float) -> np.ndarray:
    """Hull outline (bow pointed) in the plot's (East, North) axes."""
    half, beam = 0.5 * BOAT_LENGTH_M, 0.5 * BOAT_BEAM_M
    body = np.array([[half, 0.0], [0.2 * half, beam], [-half, beam], [-half, -beam], [0.2 * half, -beam]])
    c, s = math.cos(heading), math.sin(heading)
    north = x + body[:, 0] * c - body[:, 1] * s
    east = y + body[:, 0] * s + body[:, 1] * c
    return np.column_stack([east, north])


def draw_formation(formation: Formation, findings: list[Finding], path: str | Path, t: float = 0.0) -> None:
    """Hulls, control points and links (labelled with l / psi) at time `t`, the planned paths over
    the check horizon, and the subjects of findings marked (errors red, warnings orange)."""
    flagged: dict[str, str] = {}
    for f in findings:
        for part in f.subject.replace("->", "~").split("~"):
            if f.severity == "error" or part not in flagged:
                flagged[part] = "red" if f.severity == "error" else "orange"
    states = steady_at(formation, t)
    horizon = np.linspace(0.0, formation.checks.horizon_s, 400)
    tracks = steady_tracks(formation, horizon)
    fig, ax = plt.subplots(figsize=(9, 9))
    for tr in tracks.values():
        ax.plot(tr.point_y, tr.point_x, lw=0.6, alpha=0.4, color="grey" if tr.virtual else "tab:blue")
    for node_id, s in states.items():
        colour = flagged.get(node_id, "black")
        if s.virtual:
            ax.plot(s.cg[1], s.cg[0], marker="^", color=colour, ms=9)
        else:
            ax.add_patch(Polygon(_hull(s.cg[0], s.cg[1], s.heading), closed=True, fc="none", ec=colour))
            ax.plot(s.point[1], s.point[0], "o", color=colour, ms=4)
            ax.plot([s.cg[1], s.point[1]], [s.cg[0], s.point[0]], color=colour, lw=0.5, ls=":")
        ax.annotate(node_id, (s.cg[1], s.cg[0]), textcoords="offset points", xytext=(6, -10),
                    fontsize=8, color=colour)
    for vessel in formation.vessels:
        me = states.get(vessel.id)
        if me is None:
            continue
        follow = vessel.follow
        for k, leader in enumerate(follow.leaders):
            lead = states.get(leader)
            if lead is None:
                continue
            ax.plot([lead.cg[1], me.point[1]], [lead.cg[0], me.point[0]], color="tab:green", lw=0.8)
            if isinstance(follow, LPsi):
                label = f"l {follow.l_m:.2f}, psi {math.degrees(follow.psi_rad):.0f}"
            elif isinstance(follow, LL) and k < len(follow.l_m):
                label = f"l {follow.l_m[k]:.2f}"
            else:
                label = ""
            mid = (0.5 * (lead.cg[1] + me.point[1]), 0.5 * (lead.cg[0] + me.point[0]))
            ax.annotate(label, mid, fontsize=7, color="tab:green")
    if findings:
        text = "\n".join(f"{f.severity}: {f.code} [{f.subject}]" for f in findings[:12])
        if len(findings) > 12:
            text += f"\n... and {len(findings) - 12} more"
        ax.text(0.01, 0.99, text, transform=ax.transAxes, va="top", fontsize=7,
                bbox={"fc": "white", "ec": "red", "alpha": 0.85})
    xs = [c for st in states.values() for c in (st.cg[1], st.point[1])]
    ys = [c for st in states.values() for c in (st.cg[0], st.point[0])]
    if xs:  # a square frame around the hulls, so that the aspect stays true
        half = 0.5 * max(max(xs) - min(xs), max(ys) - min(ys)) + 3.0
        cx, cy = 0.5 * (max(xs) + min(xs)), 0.5 * (max(ys) + min(ys))
        ax.set_xlim(cx - half, cx + half)
        ax.set_ylim(cy - half, cy + half)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("East [m]")
    ax.set_ylabel("North [m]")
    ax.set_title(f"{formation.fleet}: steady formation at t = {t:g} s "
                 f"(hulls, control points, links; paths over {formation.checks.horizon_s:g} s)")
    ax.grid(True, lw=0.3)
    fig.tight_layout()
    write_atomically(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
