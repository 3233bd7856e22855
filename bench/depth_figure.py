"""Error against depth in the graph: a 7-vessel column (an l-psi chain six deep) and the 7-vessel
wedge, in calm water and under 6 N from the East, with and without references; prints JSON and
draws the figure of docs/model.md.

Each run is the in-process engine (worst-corner plant, Table 2 noise, 240 s); per follower: the rms
of the error against its actual leaders and of the shape error (against its slot in the steady
formation of the virtual leaders) after the 30 s window past formation entry, and the saturated
share of formation ticks.

Run: python bench/depth_figure.py [--duration S] [--out docs/figures/error-vs-depth.png]
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
from pathlib import Path

import numpy as np

from formation_config.fileformat import formation_from_mapping
from formation_config.shapes import generate
from sim_harness.engine import RunSettings, run
from sim_harness.environment import EnvironmentSpec
from sim_harness.metrics import run_metrics

CASES = (("calm", 0.0), ("6 N from 90 deg", 6.0))


def depths(formation) -> dict[str, int]:  # type: ignore[no-untyped-def]
    """Each vessel's depth: 1 behind virtual leaders only, one more for each vessel leader above."""
    out: dict[str, int] = {}
    for v in formation.vessels:  # the generators list vessels leader first
        out[v.id] = 1 + max((out.get(x, 0) for x in v.follow.leaders), default=0)
    return out


def study(shape: str, duration_s: float) -> dict[str, object]:
    f = formation_from_mapping({"fleet": shape, "rate_hz": 20.0, **generate(shape, 7, 3.0)}, shape)
    depth = depths(f)
    rows: dict[str, object] = {}
    for name, force in CASES:
        for references in (True, False):
            r = run(f, RunSettings(duration_s=duration_s, environment=EnvironmentSpec(force, 90.0),
                                   references=references))
            m = run_metrics(r)
            per = {}
            for vid, s in r.series.items():
                after = (s["t"] > (m[vid]["formation_entry_s"] or 0.0) + 30.0) & np.isfinite(s["shape"])
                per[vid] = {"depth": depth[vid], "rms_error_m": m[vid]["rms_error_m"],
                            "shape_rms_m": float(np.sqrt(np.mean(s["shape"][after] ** 2))),
                            "shape_max_m": float(np.max(s["shape"][after])),
                            "saturated_fraction": m[vid]["saturated_fraction"]}
            rows[f"{name}, {'references' if references else 'measured leaders'}"] = per
    return rows


def draw(results: dict[str, dict[str, object]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    for col, (shape, rows) in enumerate(results.items()):
        for label, per in rows.items():
            assert isinstance(per, dict)
            by_depth: dict[int, list[tuple[float, float]]] = {}
            for v in per.values():
                by_depth.setdefault(v["depth"], []).append((v["rms_error_m"] or np.nan, v["shape_rms_m"]))
            d = sorted(by_depth)
            style = "-o" if "references" in label else "--x"
            axes[0][col].semilogy(d, [max(e for e, _ in by_depth[k]) for k in d], style, label=label)
            axes[1][col].semilogy(d, [max(s for _, s in by_depth[k]) for k in d], style, label=label)
        axes[0][col].set_title(f"{shape}-7: worst rms error against the actual leaders")
        axes[1][col].set_title(f"{shape}-7: worst rms shape error (against the slot)")
        axes[1][col].set_xlabel("depth in the graph")
        for row in axes:
            row[col].set_ylabel("m")
            row[col].grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=240.0)
    parser.add_argument("--out", type=Path, default=Path("docs/figures/error-vs-depth.png"))
    args = parser.parse_args()
    results = {shape: study(shape, args.duration) for shape in ("column", "wedge")}
    draw(results, args.out)
    print(json.dumps({"benchmark": "error-against-depth",
                      "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                      "python": platform.python_version(), "duration_s": args.duration, "figure": str(args.out),
                      "results": results}, indent=2))


if __name__ == "__main__":
    main()
