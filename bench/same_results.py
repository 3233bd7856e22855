"""Whether the compiled wheel's in-process runs equal the pure tree's to the bit, every recorded channel; prints JSON.

By default the two sides are this tree in `.venv` (pure Python) and the wheel `make fast` built
and installed into `.venv-fast` (its per-tick modules compiled with mypyc), each in a child
process of its own (bench/sides.py). Each side runs 60 s of paper-straight and of the 7-vessel
wedge (`formation_config.shapes.generate("wedge", 7, 3.0)`), and with `--more` 80 s of
paper-circle, 60 s of paper-zigzag, the wedge with a vessel killed at 35 s (its followers repair
the graph) and the wedge with no observer, no smoothing and no noise; it reports the SHA-256 of
every channel of every vessel's series (the float64 bytes), and the two sides' digests are
compared. Each side also pickles the values a tick builds and a sweep sends to its workers, and
reads them back (`pickles`). `wheel_matches_tree` says whether the wheel was built from the
sources as they are now (its `.py` files against the tree's); a stale wheel is reported, not
rebuilt. Without `.venv-fast` it prints one line of JSON saying so and exits 2.

`--baseline REV` compares this tree (pure) against a git revision's tree instead (extracted by
`git archive`, run by this interpreter): a speed-up of the engine or the control path must leave
every number the same.
Run: python bench/same_results.py [--more] [--baseline REV]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import pickle
import sys
import tempfile
from pathlib import Path

import sides
from bench_engine import _extract


def _cases(more: bool):  # type: ignore[no-untyped-def]
    from formation_config.fileformat import formation_from_mapping
    from formation_config.shapes import generate
    from sim_harness.engine import RunSettings
    from sim_harness.environment import Event
    from sim_harness.scenarios import built_in

    straight = built_in("paper-straight")
    wedge = formation_from_mapping({"fleet": "wedge-7", "rate_hz": 20.0, **generate("wedge", 7, 3.0)}, "wedge-7")
    cases = {"paper-straight": (straight.formation, RunSettings(duration_s=60.0, environment=straight.environment)),
             "wedge-7": (wedge, RunSettings(duration_s=60.0, environment=straight.environment))}
    if more:
        circle, zigzag = built_in("paper-circle"), built_in("paper-zigzag")
        cases["paper-circle"] = (circle.formation, RunSettings(duration_s=80.0, environment=circle.environment))
        cases["paper-zigzag"] = (zigzag.formation, RunSettings(duration_s=60.0, environment=zigzag.environment))
        cases["wedge-7-kill"] = (wedge, RunSettings(duration_s=60.0, environment=straight.environment,
                                                    events=(Event(at_s=35.0, kill=wedge.vessels[1].id),)))
        cases["wedge-7-plain"] = (wedge, RunSettings(duration_s=40.0, environment=straight.environment,
                                                     observer=False, smoothing=False, noise=False))
    return cases


def _pickles(formation, settings, result) -> list[str]:  # type: ignore[no-untyped-def]
    """Round trips through pickle of a tick's values and of a sweep's job and result: the names of
    those that came back equal."""
    import math

    from vessel.control.base import ControlContext
    from vessel.control.modes import Command
    from vessel.control.stack import ControlStack
    from vessel.control.table import PAPER
    from vessel.model.dynamics import BodyAcceleration, BodyForces, HullState
    from vessel.model.geometry import PointKinematics
    from vessel.model.relation import FollowSpec

    params = formation.vessels[0].settings.params
    stack = ControlStack(ControlContext(params, FollowSpec("l-psi", (3.0, math.pi))), PAPER)
    leader = PointKinematics(0.0, 0.0, 0.5, 0.0, 0.0, 0.0)
    report = stack.tick(0.0, 0.05, HullState(-3.0, 0.0, 0.0, 0.5, 0.0, 0.0), BodyAcceleration(0.0, 0.0, 0.0),
                        (leader,), Command.START)
    values = [HullState(1.0, 2.0, 3.0, 0.5, -0.25, 0.125), BodyForces(1.0, -2.0, 0.5), leader, report,
              report.output, params, formation, settings]
    fine = [type(v).__name__ for v in values if pickle.loads(pickle.dumps(v)) == v]
    back = pickle.loads(pickle.dumps(result))
    if back.formation == formation and all(back.series[v][c].tobytes() == result.series[v][c].tobytes()
                                           for v in result.series for c in result.series[v]):
        fine.append(type(result).__name__)
    return fine


def record(more: str, pickles: str = "1") -> None:
    """Run the cases in this interpreter (whichever package it imports); print the digests of every
    channel (and with `pickles` "1", which values pickle: an older tree may lack what that builds)."""
    from sim_harness.engine import run

    cases: dict[str, dict[str, list[object]]] = {}
    fine: list[str] = []
    for name, (formation, settings) in _cases(more == "1").items():
        result = run(formation, settings)
        cases[name] = {f"{vid}/{channel}": [hashlib.sha256(values.tobytes()).hexdigest(), int(values.size)]
                       for vid, channels in sorted(result.series.items())
                       for channel, values in sorted(channels.items())}
        if name == "wedge-7" and pickles == "1":
            fine = _pickles(formation, settings, result)
    print(json.dumps({"cases": cases, "pickles": fine, "imported": sides.imported()}))


def _compare(a: dict[str, dict[str, list[object]]], b: dict[str, dict[str, list[object]]]) -> dict[str, object]:
    cases: dict[str, object] = {}
    for name in sorted(set(a) | set(b)):
        one, two = a.get(name, {}), b.get(name, {})
        keys = sorted(set(one) | set(two))
        cases[name] = {"channels": len(keys), "values": sum(int(v[1]) for v in one.values()),  # type: ignore[call-overload]
                       "differ": [k for k in keys if one.get(k) != two.get(k)]}
    return cases


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", help="a git revision: compare this tree against it instead of the wheel")
    parser.add_argument("--more", action="store_true", help="four more cases (circle, zigzag, a kill, no filters)")
    args = parser.parse_args()
    more = "1" if args.more else "0"
    report: dict[str, object] = {"benchmark": "same-results"}
    with tempfile.TemporaryDirectory(prefix="same-results-") as tmp:
        first = sides.pure()
        if args.baseline:
            _extract(args.baseline, Path(tmp))
            second: sides.Side | None = sides.baseline(Path(tmp) / "tree", args.baseline)
        else:
            second = sides.compiled()
        if second is None:
            print(json.dumps({**report, "skipped": sides.MISSING}))
            return 2
        one = sides.run(first, "same_results", "record", more)
        two = sides.run(second, "same_results", "record", more, "0" if args.baseline else "1")
    cases = _compare(one["cases"], two["cases"])  # type: ignore[arg-type]
    report.update({"sides": {first.name: one["imported"], second.name: two["imported"]}})
    if not args.baseline:
        report["wheel_matches_tree"], differs = sides.wheel_matches_tree(str(two["imported"]["packages"]))  # type: ignore[index]
        if differs:
            report["wheel_differs_at"] = differs
        report["pickles"] = {first.name: one["pickles"], second.name: two["pickles"]}
    report["cases"] = cases
    report["identical"] = all(not c["differ"] for c in cases.values())  # type: ignore[index]
    print(json.dumps(report, indent=2))
    return 0 if report["identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
