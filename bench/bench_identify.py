"""Identification over many hulls drawn inside Table 2's box: how often `calibrate` meets the
acceptance (m22, d11, d22, d33, K_t within 3 %, m33 within 10 %, every truth inside its bound) with
each shipped plan, from the navigation's accelerations (an INS) and from the smoothing
differentiator of the velocities (NMEA navigation gives no accelerations), on the same recordings.
Also how often m33 is warned about, and the median of m33's reported bound. Prints JSON.

    .venv/bin/python bench/bench_identify.py [HULLS]
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

import numpy as np

from sim_harness.plant import plant_params
from sim_harness.trial import run_trial
from swarm.observe.trial_log import read_trial
from vessel.analysis.calibration import calibrate
from vessel.analysis.identification import NAMES
from vessel.analysis.trial_plan import load_plan
from vessel.errors import InputError
from vessel.model.params import paper_boat

MODES = {"navigation": True, "smoothing": False}


def _tally() -> dict[str, object]:
    return {"refused": 0, "within_tolerance": 0, "truth_inside_bounds": 0, "m33_warned": 0,
            "worst_error_pct": dict.fromkeys(NAMES, 0.0), "m33_bounds": []}


def main(hulls: int) -> dict[str, object]:
    base = paper_boat()
    out: dict[str, object] = {"hulls": hulls}
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for plan_name in ("paper", "zigzag"):
            path = Path(str(resources.files("vessel").joinpath(f"data/trial-{plan_name}.toml")))
            plan = load_plan(path)
            tallies = {mode: _tally() for mode in MODES}
            for seed in range(1, hulls + 1):
                hull = plant_params(base, "random", np.random.default_rng(1000 + seed))
                rec_path = Path(tmp) / "t.mcap"
                run_trial(plan, "", hull, rec_path, seed=seed, recorded_params=base)
                record = read_trial(rec_path).record
                for mode, navigation in MODES.items():
                    t: dict = tallies[mode]
                    try:
                        cal = calibrate([("t", record)], base, hull.m11, use_navigation_accelerations=navigation)
                    except InputError:  # a parameter came out not positive: counted as failed
                        t["refused"] += 1
                        continue
                    idd = cal.identified
                    errors = {n: abs(x / getattr(hull, n) - 1.0) for n, x in zip(NAMES, idd.estimate, strict=True)}
                    t["worst_error_pct"] = {n: max(t["worst_error_pct"][n], errors[n]) for n in NAMES}
                    t["within_tolerance"] += all(e < (0.10 if n == "m33" else 0.03) for n, e in errors.items())
                    t["truth_inside_bounds"] += all(abs(x - getattr(hull, n)) <= b for n, x, b in
                                                    zip(NAMES, idd.estimate, idd.bound, strict=True))
                    t["m33_warned"] += any(w.parameter == "m33" for w in cal.warnings)
                    t["m33_bounds"].append(idd.relative_bound[1])
            for t in tallies.values():
                bounds = t.pop("m33_bounds")
                t["worst_error_pct"] = {n: round(100 * e, 2) for n, e in t["worst_error_pct"].items()}
                t["m33_bound_median_pct"] = round(100 * float(np.median(bounds)), 1) if bounds else None
            out[plan_name] = tallies
    out["wall_s"] = round(time.perf_counter() - start, 1)
    return out


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]) if len(sys.argv) > 1 else 20), indent=2))
