"""Where the benchmarks run the project: the pure tree, the compiled wheel, or another revision's tree.

- `pure`: this tree's sources in `.venv` (the editable install `make` makes), run from the tree.
- `compiled`: the wheel `make fast` builds and installs into `.venv-fast`, run from a directory
  outside the tree, so that `import vessel` finds the installed wheel and not the sources beside it.
- `baseline`: a tree extracted from git (`bench_engine._extract`), run by this interpreter with
  that tree first on the path.

Each run is a child process: `run` starts `module.function(*args)` (a module of bench/) in the
side's interpreter and returns the JSON object the child printed last. The child says which
package it imported and whether the engine it ran is compiled (`imported`), and `run` refuses a
side that imported something else. Standard library only.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "bench"
PURE_VENV = ROOT / ".venv"
FAST_VENV = ROOT / ".venv-fast"
PACKAGES = ("vessel", "formation_config", "swarm", "sim_harness")
BOOT = ("import sys; sys.path.insert(0, sys.argv[1]); import importlib; "
        "getattr(importlib.import_module(sys.argv[2]), sys.argv[3])(*sys.argv[4:])")


@dataclass(frozen=True)
class Side:
    name: str
    python: str
    cwd: Path | None  # None: a fresh empty directory (the compiled side)
    path: Path | None  # the tree put first on PYTHONPATH, or None: the interpreter's installed package
    compiled: bool  # what its engine must be


def pure() -> Side:
    python = PURE_VENV / "bin" / "python"
    return Side("pure", str(python) if python.exists() else sys.executable, ROOT, ROOT, False)


def compiled() -> Side | None:
    """The compiled wheel's side, or None when `.venv-fast` has no interpreter (`make fast` makes it)."""
    python = FAST_VENV / "bin" / "python"
    return Side("compiled", str(python), None, None, True) if python.exists() else None


MISSING = "no compiled wheel: .venv-fast has no python (make fast builds and installs it)"


def baseline(tree: Path, rev: str) -> Side:
    return Side(f"baseline {rev}", sys.executable, tree, tree, False)


def imported() -> dict[str, object]:
    """What a child reports of itself (after its runs): where its packages are, whether its engine is compiled."""
    import sim_harness.engine
    import vessel

    engine = str(sim_harness.engine.__file__)
    return {"python": sys.executable, "packages": str(Path(str(vessel.__file__)).parent.parent),
            "compiled": not engine.endswith(".py")}


def run(side: Side, module: str, function: str, *args: str, timeout_s: float = 1800.0) -> dict[str, object]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if side.path is not None:
        env["PYTHONPATH"] = str(side.path)
    with tempfile.TemporaryDirectory(prefix="bench-side-") as empty:
        done = subprocess.run([side.python, "-c", BOOT, str(BENCH), module, function, *args],
                              cwd=side.cwd or empty, env=env, capture_output=True, text=True,
                              timeout=timeout_s, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{module}.{function}{args} on the {side.name} side failed: "
                         f"{done.stderr.strip().splitlines()[-1:]}")
    got: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    me = got.get("imported")
    if not isinstance(me, dict) or me.get("compiled") is not side.compiled or (
            side.path is not None and Path(str(me["packages"])).resolve() != side.path.resolve()):
        raise SystemExit(f"the {side.name} side ran something else: {me}")
    return got


def _digests(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for package in PACKAGES for p in sorted((root / package).rglob("*.py"))}


def wheel_matches_tree(packages: str) -> tuple[bool, str]:
    """Whether the `.py` files installed at `packages` (the compiled side's site-packages) are this
    tree's: the wheel holds each compiled module's source beside its extension. (bool, the first
    file that differs, or '')."""
    installed, tree = _digests(Path(packages)), _digests(ROOT)
    for name in sorted(set(installed) | set(tree)):
        if installed.get(name) != tree.get(name):
            return False, name
    return True, ""
