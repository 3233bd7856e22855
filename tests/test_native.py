"""Pure Python is what the tree runs; the compiled wheel is a packaging step (`make fast`, setup.py).

Nothing here builds the wheel (minutes of mypyc): `bench/same_results.py` holds the wheel to the
pure tree bit for bit and `bench/bench_engine.py` times both. These tests hold what the tree itself
must keep for that: importing the packages installs no import hook and loads no build machinery,
the sources branch on nothing about how they were built, the gain bound has one algorithm, the
value types of the per-tick path pickle, and a plain `pip install` builds a pure wheel.
"""

from __future__ import annotations

import ast
import json
import math
import pickle
import random
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vessel.control import gains

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("vessel", "swarm", "formation_config", "sim_harness")

IMPORTS = """
import json, sys
hooks = [type(f).__module__ + "." + type(f).__qualname__ for f in sys.meta_path]
import vessel, swarm, formation_config, sim_harness
import sim_harness.engine, swarm.cli, swarm.roles.node, swarm.roles.world_link
after = [type(f).__module__ + "." + type(f).__qualname__ for f in sys.meta_path]
build = sorted(m for m in sys.modules if m.split(".")[0] in ("mypy", "mypyc", "setuptools", "distutils")
               or m.endswith("__mypyc") or m == "vessel.native")
print(json.dumps({"before": hooks, "after": after, "build": build, "engine": sim_harness.engine.__file__}))
"""


def test_importing_the_packages_installs_no_import_hook_and_no_build_module():
    done = subprocess.run([sys.executable, "-c", IMPORTS], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got["after"] == got["before"]
    assert got["build"] == []
    assert got["engine"].endswith(".py")  # the tree's sources, not a compiled module


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_init_imports_nothing(package):
    tree = ast.parse((ROOT / package / "__init__.py").read_text())
    assert [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom, ast.Call))] == []


def test_no_source_knows_how_it_was_built():
    """The acceptance check of issue 24, and no module choosing its code by the file it was loaded from."""
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            text = path.read_text()
            found += [f"{path.relative_to(ROOT)}: {word}" for word in
                      ("meta_path", "COMPILED", "compiled_inits", "__mypyc", "__file__.endswith")
                      if word in text]
    assert found == []
    assert not (ROOT / "vessel" / "native.py").exists() and not (ROOT / "scripts" / "build_native.py").exists()


def test_the_gain_bound_has_one_algorithm_the_array_form():
    assert not hasattr(gains, "COMPILED") and not hasattr(gains, "gain_bound_loop")
    from dataclasses import replace

    from vessel.model.dynamics import HullState
    from vessel.model.params import paper_boat

    boat = paper_boat()
    rng = random.Random(24)
    for k in range(60):
        params = boat if k % 7 else replace(boat, m22=boat.m11)  # the second: some corners' D singular
        state = HullState(0.0, 0.0, 0.0, rng.uniform(-0.2, 1.5), rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5))
        gamma = (rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi))
        rows = gains.output_rows(gamma, 0.3, None if k % 2 else (rng.uniform(0.5, 12.0),) * 2)
        args = (params, state, rows, (rng.uniform(-2, 2), rng.uniform(-2, 2)), (3.5, 3.5, 0.0), (1.4, 1.4))
        bound, per_corner = gains.gain_bound(*args), gains.corner_gains(*args)
        if per_corner is None or not all(np.all(np.isfinite(x)) for x in per_corner):
            assert bound == gains.GainBound((math.inf, math.inf), (0, 0), False)
            continue
        i1, i2 = int(np.argmax(per_corner[0])), int(np.argmax(per_corner[1]))
        assert bound == gains.GainBound((float(per_corner[0][i1]), float(per_corner[1][i2])), (i1, i2), True)


def test_the_values_of_the_per_tick_path_pickle():
    """What a sweep sends to its workers and back (run settings, formations, results) and the
    values a tick builds, each a round trip to an equal value of the same class."""
    from formation_config.fileformat import formation_from_mapping
    from formation_config.shapes import generate
    from sim_harness.engine import RunSettings, run
    from vessel.control.base import ControlContext
    from vessel.control.modes import Command
    from vessel.control.stack import ControlStack
    from vessel.control.table import PAPER
    from vessel.model.dynamics import BodyAcceleration, BodyForces, HullState
    from vessel.model.geometry import PointKinematics
    from vessel.model.params import paper_boat
    from vessel.model.relation import FollowSpec

    stack = ControlStack(ControlContext(paper_boat(), FollowSpec("l-psi", (3.0, math.pi))), PAPER)
    leader = PointKinematics(0.0, 0.0, 0.5, 0.0, 0.0, 0.0)
    report = stack.tick(0.0, 0.05, HullState(-3.0, 0.0, 0.0, 0.5, 0.0, 0.0), BodyAcceleration(0.0, 0.0, 0.0),
                        (leader,), Command.START)
    formation = formation_from_mapping({"fleet": "w", "rate_hz": 20.0, **generate("wedge", 3, 3.0)}, "w")
    settings = RunSettings(duration_s=2.0)
    values = [HullState(1.0, 2.0, 3.0, 0.5, -0.25, 0.125), BodyForces(1.0, -2.0, 0.5), leader, report,
              report.output, formation, settings]
    for value in values:
        back = pickle.loads(pickle.dumps(value))
        assert type(back) is type(value) and back == value, type(value).__name__
    result = run(formation, settings)
    back = pickle.loads(pickle.dumps(result))
    assert back.formation == formation and back.series.keys() == result.series.keys()
    assert all(back.series[v][c].tobytes() == result.series[v][c].tobytes()
               for v in result.series for c in result.series[v])


def _setup_modules() -> tuple[str, ...]:
    tree = ast.parse((ROOT / "setup.py").read_text())
    node = next(n for n in tree.body if isinstance(n, ast.Assign)
                and any(getattr(t, "id", "") == "MYPYC_MODULES" for t in n.targets))
    modules: tuple[str, ...] = ast.literal_eval(node.value)
    return modules


def test_the_compiled_modules_are_listed_once_and_exist():
    modules = _setup_modules()
    assert len(modules) == len(set(modules)) >= 30
    assert all((ROOT / m).is_file() and m.split("/")[0] in PACKAGES for m in modules)
    assert all(not m.endswith("__init__.py") for m in modules)  # a package's __init__ stays Python


def test_a_plain_build_is_a_pure_wheel(monkeypatch):
    """setup.py compiles only when asked (USV_SWARM_MYPYC=1): without it, no extension and no mypyc."""
    import setuptools

    got: dict[str, object] = {}
    monkeypatch.delenv("USV_SWARM_MYPYC", raising=False)
    monkeypatch.setattr(setuptools, "setup", lambda **kwargs: got.update(kwargs))
    before = set(sys.modules)
    runpy.run_path(str(ROOT / "setup.py"), run_name="__main__")
    assert got == {"ext_modules": []}
    assert not any(m.startswith("mypyc") for m in set(sys.modules) - before)
