"""Where the in-process engine's time goes: a cProfile of one run, as shares of the run; prints JSON.

Each part is a function's cumulative time (what it calls included) over the profiled run; the
parts do not overlap, and "other" is the engine's own loop and what no part covers. cProfile adds
a cost to every call, so the shares of parts made of many small calls come out larger than they
are unprofiled; compare shares between trees, not with wall times. (On Python 3.11 it also misses
some calls of the dataclasses' generated `__init__`, whose time then lands in the caller's.)
`--timers` instead times the same parts unprofiled (perf_counter around each, the run otherwise as
it is) and prints microseconds a vessel and tick: the absolute figures to compare with a run's.
Run: python bench/profile_engine.py [--case paper-straight|wedge-20] [--duration S] [--timers]
(PYTHONPATH=<tree> profiles another tree of the project: bench/bench_engine.py extracts one.)

Both modes profile the pure-Python path, which `.venv` runs. The compiled wheel (`make fast`,
`.venv-fast`) calls its modules' functions in C, where neither cProfile nor a patched module
attribute sees them: run there, only the whole run and what is left in Python show (for the
compiled parts, `perf record` on the run and `perf report --sort symbol`: mypyc names them
CPyDef_<module>___<function>).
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
    "leaders as seen (seen_leader, seen_reference)": ("leaders.py", "seen_leader|seen_reference"),
    "measurement (SimWorld.measure)": ("engine.py", "measure"),
    "truth (SimWorld.truth)": ("engine.py", "truth"),
    "control stacks (ControlStack.tick)": ("stack.py", "tick"),
    "recording (record_telemetry)": ("engine.py", "record_telemetry"),
    "plants and environment (SimWorld.integrate)": ("engine.py", "integrate"),
}


TIMED = {  # the parts for --timers: (module, class or "", attribute) of what the engine's loop calls
    "references": ("sim_harness.engine", "", "formation_references"),
    "virtual leaders (samples and states)": ("sim_harness.engine", "", "leader_samples|virtual_kinematics"),
    "leaders as seen": ("sim_harness.engine", "", "_seen"),
    "measurement": ("sim_harness.engine", "SimWorld", "measure"),
    "truth": ("sim_harness.engine", "SimWorld", "truth"),
    "control stacks": ("vessel.control.stack", "ControlStack", "tick"),
    "recording": ("sim_harness.engine", "SimWorld", "record_telemetry"),
    "plants and environment": ("sim_harness.engine", "SimWorld", "integrate"),
}


def _timed(spent: dict[str, float]) -> None:
    """Wrap every part of `TIMED` so that its wall time adds up in `spent`."""
    import importlib
    import time

    for part, (module, owner_name, attrs) in TIMED.items():
        spent[part] = 0.0
        owner = importlib.import_module(module)
        owner = getattr(owner, owner_name) if owner_name else owner
        for attr in attrs.split("|"):
            inner = getattr(owner, attr)

            def timed(*args, _inner=inner, _part=part, **kwargs):  # type: ignore[no-untyped-def]
                t0 = time.perf_counter()
                try:
                    return _inner(*args, **kwargs)
                finally:
                    spent[_part] += time.perf_counter() - t0

            setattr(owner, attr, timed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", choices=("paper-straight", "wedge-20"), default="paper-straight")
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--timers", action="store_true", help="time the parts unprofiled (us a vessel and tick)")
    args = parser.parse_args()
    from formation_config.fileformat import formation_from_mapping
    from formation_config.shapes import generate
    from sim_harness.engine import RunSettings, run
    from sim_harness.scenarios import built_in

    straight = built_in("paper-straight")
    formation = straight.formation if args.case == "paper-straight" else formation_from_mapping(
        {"fleet": "wedge-20", "rate_hz": 20.0, **generate("wedge", 20, 3.0)}, "wedge-20")
    if args.timers:
        import time

        spent: dict[str, float] = {}
        _timed(spent)
        t0 = time.perf_counter()
        run(formation, RunSettings(duration_s=args.duration, environment=straight.environment))
        wall = time.perf_counter() - t0
        per = 1e6 / (len(formation.vessels) * (round(args.duration * formation.rate_hz) + 1))
        parts = {k: round(v * per, 1) for k, v in spent.items()}
        parts["other (the engine's loop)"] = round((wall - sum(spent.values())) * per, 1)
        print(json.dumps({"case": args.case, "simulated_s": args.duration, "wall_s": round(wall, 3),
                          "us_per_vessel_tick": round(wall * per, 1), "parts_us_per_vessel_tick": parts}, indent=2))
        return
    profile = cProfile.Profile()
    profile.enable()
    run(formation, RunSettings(duration_s=args.duration, environment=straight.environment))
    profile.disable()
    stats = pstats.Stats(profile).stats
    total = max(ct for (_, _, name), (_, _, _, ct, _) in stats.items() if name == "run")
    shares = {}
    for part, (file, func) in PARTS.items():
        # a part named by alternatives ("a|b": a tree calls one or the other, or one through the
        # other) counts the larger
        cum = max(sum(ct for (path, _, name), (_, _, _, ct, _) in stats.items() if name == f and path.endswith(file))
                  for f in func.split("|"))
        if cum > 0.0:
            shares[part] = round(cum / total, 3)
    shares["other"] = round(1.0 - sum(shares.values()), 3)
    print(json.dumps({"case": args.case, "simulated_s": args.duration, "profiled_s": round(total, 3),
                      "shares": shares}, indent=2))


if __name__ == "__main__":
    main()
