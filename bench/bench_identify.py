"""Identification over many hulls drawn inside Table 2's box: how often `calibrate` meets the
acceptance (m22, d11, d22, d33, K_t within 3 %, m33 within 10 %, every truth inside its bound) with
each shipped plan. Prints JSON.

    .venv/bin/python bench/bench_identify.py [HULLS]
"""

from __future__ import annotations

import json
import sys
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

from sim_harness.plant import plant_params
from sim_harness.trial import run_trial
from swarm.trial_log import read_trial
from vessel.analysis.calibration import calibrate
from vessel.analysis.identification import NAMES
from vessel.analysis.trial_plan import load_plan
from vessel.errors import InputError
from vessel.model.params import paper_boat


def main(hulls: int) -> dict[str, object]:
    base = paper_boat()
    out: dict[str, object] = {"hulls": hulls}
    with tempfile.TemporaryDirectory() as tmp:
        for plan_name in ("paper", "zigzag"):
            path = Path(str(resources.files("vessel").joinpath(f"data/trial-{plan_name}.toml")))
            plan = load_plan(path)
            passed = inside = refused = 0
            worst = dict.fromkeys(NAMES, 0.0)
            m33_bounds = []
            for seed in range(1, hulls + 1):
                hull = plant_params(base, "random", np.random.default_rng(1000 + seed))
                rec_path = Path(tmp) / "t.mcap"
                run_trial(plan, "", hull, rec_path, seed=seed, recorded_params=base)
                try:
                    cal = calibrate([("t", read_trial(rec_path).record)], base, hull.m11)
                except InputError:  # a parameter came out not positive: counted as failed
                    refused += 1
                    continue
                idd = cal.identified
                errors = {n: abs(x / getattr(hull, n) - 1.0) for n, x in zip(NAMES, idd.estimate, strict=True)}
                worst = {n: max(worst[n], errors[n]) for n in NAMES}
                ok = all(e < (0.10 if n == "m33" else 0.03) for n, e in errors.items())
                holds = all(abs(x - getattr(hull, n)) <= b for n, x, b in zip(NAMES, idd.estimate, idd.bound,
                                                                               strict=True))
                passed += ok
                inside += holds
                m33_bounds.append(idd.relative_bound[1])
            out[plan_name] = {"refused": refused, "within_tolerance": passed, "truth_inside_bounds": inside,
                              "worst_error_pct": {n: round(100 * e, 2) for n, e in worst.items()},
                              "m33_bound_median_pct":
                                  round(100 * float(np.median(m33_bounds)), 1) if m33_bounds else None}
    return out


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]) if len(sys.argv) > 1 else 20), indent=2))
