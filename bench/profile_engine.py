"""Where the in-process engine's time goes: a cProfile of one run, as shares of the run; prints JSON.

Each part is a function's cumulative time (what it calls included) over the profiled run; the
parts do not overlap, and "other" is the engine's own loop and what no part covers. cProfile adds
a cost to every call, so the shares of parts made of many small calls come out larger than they
are unprofiled; compare shares between trees, not with wall times.
Run: python bench/profile_engine.py [--case paper-straight|wedge-20] [--duration S]
(PYTHONPATH=<tree> profiles another tree of the project: bench/bench_engine.py extracts one.)
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats

PARTS = {
    "references (formation_references)": ("references.py", "formation_references"),
    "virtual leaders' states (virtual_kinematics, body_state)": ("engine.py", "virtual_kinematics"),
    "leaders' trajectory samples (leader_samples)": ("engine.py", "leader_samples"),
    "leaders as seen (seen_leader)": ("leaders.py", "seen_leader"),
    "measurement (SimWorld.measure)": ("engine.py", "measure"),
    "truth (SimWorld.truth)": ("engine.py", "truth"),
    "control stacks (ControlStack.tick)": ("stack.py", "tick"),
    "recording (record_telemetry)": ("engine.py", "record_telemetry"),
    "plants and environment (SimWorld.integrate)": ("engine.py", "integrate"),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", choices=("paper-straight", "wedge-20"), default="paper-straight")
    parser.add_argument("--duration", type=float, default=30.0)
    args = parser.parse_args()
    from formation_config.fileformat import formation_from_mapping
    from formation_config.shapes import generate
    from sim_harness.engine import RunSettings, run
    from sim_harness.scenarios import built_in

    straight = built_in("paper-straight")
    formation = straight.formation if args.case == "paper-straight" else formation_from_mapping(
        {"fleet": "wedge-20", "rate_hz": 20.0, **generate("wedge", 20, 3.0)}, "wedge-20")
    profile = cProfile.Profile()
    profile.enable()
    run(formation, RunSettings(duration_s=args.duration, environment=straight.environment))
    profile.disable()
    stats = pstats.Stats(profile).stats
    total = max(ct for (_, _, name), (_, _, _, ct, _) in stats.items() if name == "run")
    shares = {}
    for part, (file, func) in PARTS.items():
        cum = sum(ct for (path, _, name), (_, _, _, ct, _) in stats.items() if name == func and path.endswith(file))
        if cum > 0.0:
            shares[part] = round(cum / total, 3)
    shares["other"] = round(1.0 - sum(shares.values()), 3)
    print(json.dumps({"case": args.case, "simulated_s": args.duration, "profiled_s": round(total, 3),
                      "shares": shares}, indent=2))


if __name__ == "__main__":
    main()
