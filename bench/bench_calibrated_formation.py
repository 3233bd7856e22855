"""A formation flown with identified parameters against the same formation flown with the true
ones: for the paper's boat and two hulls drawn inside Table 2's box (seeds 11 and 12, as in
tests/test_identification.py), a simulated zig-zag trial of each is identified (`swarm identify`),
then `swarm sim run SCENARIO --params FILE --hull TRUE` flies the scenario twice on the true hull,
once with the true parameters (Table 2's uncertainty, the baseline) and once with the identified
file. Prints JSON: each follower's rms error [m] of both runs and their difference.

    .venv/bin/python bench/bench_calibrated_formation.py [SCENARIO]   # default paper-straight
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

from sim_harness.plant import plant_params
from sim_harness.trial import run_trial
from swarm.cli import main as swarm
from vessel.analysis.trial_plan import load_plan
from vessel.model.params import paper_boat
from vessel.model.params_text import format_params


def _json(args: list[str]) -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        assert swarm(args) == 0, args
    return dict(json.loads(out.getvalue()))


def main(scenario: str) -> dict[str, object]:
    base = paper_boat()
    plan_path = Path(str(resources.files("vessel").joinpath("data/trial-zigzag.toml")))
    hulls = {"paper": base, **{f"random-{s}": plant_params(base, "random", np.random.default_rng(s)) for s in (11, 12)}}
    out: dict[str, object] = {"scenario": scenario, "plan": "zigzag"}
    with tempfile.TemporaryDirectory() as tmp:
        for seed, (name, hull) in enumerate(hulls.items(), start=1):
            true_file, rec, identified = (Path(tmp) / f"{name}-{x}" for x in ("true.toml", "trial.mcap", "id.toml"))
            true_file.write_text(format_params(hull))
            run_trial(load_plan(plan_path), plan_path.read_text(), hull, rec, seed=seed, recorded_params=base)
            _json(["identify", str(rec), "--mass", f"{hull.m11:g}", "-o", str(identified), "--json"])
            rms = {}
            for label, params in (("true", true_file), ("identified", identified)):
                run = _json(["sim", "run", scenario, "--params", str(params), "--hull", str(true_file), "--json"])
                rms[label] = {f: m["rms_error_m"] for f, m in run["followers"].items()}
            out[name] = {"rms_true_m": rms["true"], "rms_identified_m": rms["identified"],
                         "difference_m": {f: rms["identified"][f] - rms["true"][f] for f in rms["true"]}}
    return out


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1] if len(sys.argv) > 1 else "paper-straight"), indent=2))
