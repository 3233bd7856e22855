"""Layering: the vessel core imports no transport, serial or plotting code (DESIGN.md)."""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import vessel

FORBIDDEN = ("zenoh", "msgpack", "serial", "matplotlib")


def test_importing_vessel_pulls_in_no_io_or_plotting():
    modules = sorted(
        m.name for m in pkgutil.walk_packages(vessel.__path__, "vessel.")
        if not m.name.startswith("vessel.hw")
    )
    assert "vessel.model.io_models" in modules and "vessel.analysis.zero_dynamics" in modules
    code = (
        "import importlib, json, sys\n"
        f"for name in {modules!r}: importlib.import_module(name)\n"
        "from vessel.model.params import paper_boat\n"
        "from vessel.analysis.zero_dynamics import sweep\n"
        "sweep('numeric', paper_boat(), 'kappa', 0.0, 5.0, 0.5, points=11)\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    loaded = json.loads(out)
    leaks = [m for m in loaded if m.split(".")[0] in FORBIDDEN]
    assert leaks == []


def test_import_linter_contracts_hold():
    root = Path(__file__).resolve().parents[1]
    linter = Path(sys.executable).with_name("lint-imports")
    proc = subprocess.run([str(linter), "--no-cache"], cwd=root, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # layers, three forbidden, two inside vessel, the rooms of swarm and its ground floor
    assert "Contracts: 8 kept, 0 broken" in proc.stdout


def test_no_import_cycle_among_the_project_modules():
    """No module imports itself through others (lazy imports inside functions count too)."""
    import grimp

    graph = grimp.build_graph("swarm", "vessel", "formation_config", "sim_harness")
    modules = set(graph.modules)
    edges = {m: graph.find_modules_directly_imported_by(m) & modules for m in modules}
    cycles = []
    for start in sorted(modules):  # a cycle through `start`: `start` reachable from one of its imports
        seen, frontier = set(), list(edges[start])
        while frontier:
            m = frontier.pop()
            if m == start:
                cycles.append(start)
                break
            if m not in seen:
                seen.add(m)
                frontier.extend(edges[m])
    assert cycles == []


def test_no_module_is_over_400_lines():
    root = Path(__file__).resolve().parents[1]
    long = {str(p.relative_to(root)): n for pkg in ("swarm", "vessel", "formation_config", "sim_harness")
            for p in (root / pkg).rglob("*.py") if (n := len(p.read_text(encoding="utf-8").splitlines())) > 400}
    assert long == {}


def test_swarm_is_in_rooms_each_saying_what_it_is_for():
    """`swarm/` holds the command line and its rooms; each room's package says its purpose."""
    import ast

    root = Path(__file__).resolve().parents[1] / "swarm"
    top = sorted(p.name for p in root.glob("*.py"))
    assert top == ["__init__.py", "__main__.py", "cli.py"]
    rooms = sorted(p.name for p in root.iterdir() if (p / "__init__.py").is_file())
    assert rooms == ["commands", "core", "observe", "roles", "runtime", "site", "testing", "wire"]
    for room in rooms:
        doc = ast.get_docstring(ast.parse((root / room / "__init__.py").read_text(encoding="utf-8")))
        assert doc and len(doc) > 20, room
