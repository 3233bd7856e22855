"""The encounter suite's summary, its table and its figure (`sim_harness.encounters`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from sim_harness.encounters import passes


def _count(rows: list[dict[str, Any]], key: str) -> int:
    return sum(1 for r in rows if r.get(key) is True)


def _judged(rows: list[dict[str, Any]], key: str) -> str:
    judged = [r for r in rows if r.get(key) is not None]
    return f"{_count(judged, key)}/{len(judged)}"


def summary(runs: list[dict[str, Any]], min_separation_m: float) -> dict[str, Any]:
    """Counts with the rule and without; with it, how many runs pass and each judged item."""
    out: dict[str, Any] = {}
    for label, rule in (("with_rule", True), ("without_rule", False)):
        rows = [r for r in runs if r["colregs"] is rule]
        if not rows:
            continue
        part: dict[str, Any] = {
            "runs": len(rows), "encounters": _count(rows, "encounter"), "near_misses": _count(rows, "near_miss"),
            "collisions": _count(rows, "collision"), "least_cpa_m": min(r["cpa_m"] for r in rows)}
        if rule:
            part.update({"passed": sum(1 for r in rows if passes(r, min_separation_m)),
                         "turned_starboard": _judged(rows, "turned_starboard"),
                         "stood_on": _judged(rows, "stood_on"), "reformed": _judged(rows, "reformed"),
                         "last_moment": _count(rows, "last_moment")})
        out[label] = part
    return out


def table(runs: list[dict[str, Any]]) -> str:
    """Least closest approach [m] by bearing and closing speed (the least over the aims), with the
    rule and without (`with / without`)."""
    bearings = sorted({r["bearing_deg"] for r in runs})
    speeds = sorted({r["closing_mps"] for r in runs})

    def least(rule: bool, b: float, k: float) -> str:
        got = [r["cpa_m"] for r in runs if r["colregs"] is rule and r["bearing_deg"] == b and r["closing_mps"] == k]
        return f"{min(got):.1f}" if got else "-"

    lines = ["| bearing | " + " | ".join(f"{k:g} m/s" for k in speeds) + " |",
             "|---|" + "---|" * len(speeds)]
    for b in bearings:
        lines.append(f"| {b:g} deg | " + " | ".join(f"{least(True, b, k)} / {least(False, b, k)}" for k in speeds)
                     + " |")
    return "\n".join(lines)


def write_figure(path: Path, runs: list[dict[str, Any]], min_separation_m: float, title: str) -> None:
    """Closest approach by bearing, one panel per closing speed, with the rule and without."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = sorted({r["closing_mps"] for r in runs})
    fig, axes = plt.subplots(1, len(speeds), figsize=(4.0 * len(speeds), 3.6), sharey=True, squeeze=False)
    for ax, k in zip(axes[0], speeds, strict=True):
        for rule, marker, colour, label in ((True, "o", "tab:blue", "with the rule"),
                                            (False, "x", "tab:red", "without")):
            rows = [r for r in runs if r["colregs"] is rule and r["closing_mps"] == k]
            if not rows:
                continue
            ax.scatter([r["bearing_deg"] for r in rows], [r["cpa_m"] for r in rows], marker=marker, c=colour,
                       label=label, s=18)
            bad = [r for r in rows if rule and not passes(r, min_separation_m)]
            if bad:
                ax.scatter([r["bearing_deg"] for r in bad], [r["cpa_m"] for r in bad], marker="s", facecolors="none",
                           edgecolors="k", s=60, label="fails a rule item")
        ax.axhline(min_separation_m, color="k", lw=0.8, ls="--", label="minimum separation")
        ax.axhline(min_separation_m + 1.0, color="k", lw=0.8, ls=":", label="separation + 1 m")
        ax.set_title(f"closing {k:g} m/s")
        ax.set_xlabel("contact's relative bearing [deg]")
        ax.set_xticks(sorted({r["bearing_deg"] for r in runs}))
    axes[0][0].set_ylabel("closest approach [m]")
    axes[0][-1].legend(fontsize=7, loc="upper right")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def failures(runs: list[dict[str, Any]], min_separation_m: float) -> list[str]:
    """One line for each run with the rule that does not pass."""
    out = []
    for r in runs:
        if r["colregs"] and not passes(r, min_separation_m):
            items = [k for k in ("turned_starboard", "stood_on", "reformed") if r.get(k) is False]
            cpa = r["cpa_m"]
            close = "" if cpa >= min_separation_m + 1.0 else f" closest {cpa:.2f} m ({r['cpa_vessel']})"
            out.append(f"bearing {r['bearing_deg']:g} deg, closing {r['closing_mps']:g} m/s, aim {r['aim']}:"
                       f"{close}{' ' + ', '.join(items) + ' not held' if items else ''}"
                       + ("" if r.get("reformed_s") is None or not math.isfinite(r["reformed_s"])
                          else f" (re-formed {r['reformed_s']:.0f} s after)"))
    return out
