"""The compiled hot path (vessel/native.py): the same results as pure Python, never a stale build.

The runs compare a child process with `USV_SWARM_PURE=1` against one that uses the tree's build
(`make` compiles it; without one those tests are skipped, the guard's are not): every recorded
channel of paper-straight and of a 7-vessel wedge, as bytes. The guard's tests build nothing: they
write manifests of their own over a copy of the sources' records.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import importlib.util
import inspect
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from vessel import native

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import hashlib, json, sys
from formation_config.fileformat import formation_from_mapping
from formation_config.shapes import generate
from sim_harness.engine import RunSettings, run
from sim_harness.scenarios import built_in
import sim_harness.engine, vessel.control.stack, vessel.native

straight = built_in("paper-straight")
wedge = formation_from_mapping({"fleet": "wedge-7", "rate_hz": 20.0, **generate("wedge", 7, 3.0)}, "wedge-7")
digests = {}
for name, formation, seconds in (("paper-straight", straight.formation, 30.0), ("wedge-7", wedge, 15.0)):
    series = run(formation, RunSettings(duration_s=seconds, environment=straight.environment)).series
    digests[name] = {f"{v}/{c}": hashlib.sha256(series[v][c].tobytes()).hexdigest()
                     for v in sorted(series) for c in sorted(series[v])}
compiled = [vessel.native.compiled(sim_harness.engine), vessel.native.compiled(vessel.control.stack)]
print(json.dumps({"compiled": compiled, "digests": digests}))
"""


def _child(pure: bool, code: str = CHILD) -> dict[str, object]:
    env = {k: v for k, v in os.environ.items() if k != native.PURE_ENV}
    if pure:
        env[native.PURE_ENV] = "1"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    got: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    return got


def _built() -> bool:
    return not os.environ.get(native.PURE_ENV) and native.state()[0]


@pytest.mark.slow
@pytest.mark.skipif(not _built(), reason="no usable native build (make builds one)")
def test_compiled_runs_equal_pure_runs_to_the_bit():
    pure, compiled = _child(pure=True), _child(pure=False)
    assert pure["compiled"] == [False, False] and compiled["compiled"] == [True, True]
    for case in ("paper-straight", "wedge-7"):
        a, b = pure["digests"][case], compiled["digests"][case]  # type: ignore[index]
        assert a.keys() == b.keys() and len(a) > 20
        assert [k for k in a if a[k] != b[k]] == []


PICKLES = """
import pickle, sys
from formation_config.fileformat import formation_from_mapping
from formation_config.shapes import generate
from vessel.model.dynamics import HullState
import vessel.native, vessel.model.dynamics
formation = formation_from_mapping({"fleet": "w", "rate_hz": 20.0, **generate("wedge", 3, 3.0)}, "w")
values = [HullState(1.0, 2.0, 3.0, 0.5, -0.25, 0.125), formation]
if sys.argv[1:] == ["load"]:
    got = pickle.loads(bytes.fromhex(sys.stdin.read()))
    assert got == values and type(got[1].vessels[0].settings.params).__module__ == "vessel.model.params"
print(pickle.dumps(values).hex())
"""


@pytest.mark.skipif(not _built(), reason="no usable native build (make builds one)")
def test_pickles_cross_between_pure_and_compiled_processes():
    def dump(pure: bool) -> str:
        env = {**os.environ, native.PURE_ENV: "1" if pure else ""}
        return subprocess.run([sys.executable, "-c", PICKLES], cwd=ROOT, env=env, capture_output=True, text=True,
                              timeout=120, check=True).stdout.strip()

    def load(pure: bool, data: str) -> None:
        env = {**os.environ, native.PURE_ENV: "1" if pure else ""}
        subprocess.run([sys.executable, "-c", PICKLES, "load"], cwd=ROOT, env=env, input=data, capture_output=True,
                       text=True, timeout=120, check=True)

    pure, compiled = dump(True), dump(False)
    assert pure == compiled  # the same bytes: a compiled slotted dataclass pickles as its .py does
    load(False, pure)
    load(True, compiled)


def _manifest(tmp_path: Path, root: Path = ROOT) -> Path:
    """A manifest recording `root`'s sources as they are now, for a build with no modules."""
    manifest = tmp_path / "manifest.json"
    sources = {name: native.file_record(root / name) for name in native.source_files(root)}
    manifest.write_text(json.dumps({"suffix": native.SUFFIX, "mypy": "test", "modules": {}, "sources": sources,
                                    "slotted": {}}))
    return manifest


def _tree(tmp_path: Path) -> Path:
    root = tmp_path / "tree"
    for name in native.source_files(ROOT):
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes((ROOT / name).read_bytes())
    return root


def test_a_build_of_the_same_sources_is_used(tmp_path, monkeypatch):
    monkeypatch.delenv(native.PURE_ENV, raising=False)
    root = _tree(tmp_path)
    usable, why = native.state(_manifest(tmp_path, root), root)
    assert usable, why
    os.utime(root / "vessel" / "values.py")  # touched, not changed: still the same build
    assert native.state(tmp_path / "manifest.json", root)[0]


def test_a_changed_source_makes_the_whole_build_unused(tmp_path, monkeypatch):
    monkeypatch.delenv(native.PURE_ENV, raising=False)
    root = _tree(tmp_path)
    manifest = _manifest(tmp_path, root)
    with (root / "formation_config" / "model.py").open("a") as f:
        f.write("\n# one more line\n")
    usable, why = native.state(manifest, root)
    assert not usable and "formation_config/model.py changed" in why
    (root / "sim_harness" / "extra.py").write_text("")
    assert "set of source files changed" in native.state(manifest, root)[1]


def test_a_build_for_another_interpreter_or_none_is_not_used(tmp_path, monkeypatch):
    monkeypatch.delenv(native.PURE_ENV, raising=False)
    manifest = _manifest(tmp_path)
    data = json.loads(manifest.read_text())
    manifest.write_text(json.dumps({**data, "suffix": ".cpython-39-x86_64-linux-gnu.so"}))
    assert not native.state(manifest)[0]
    assert native.state(tmp_path / "none.json") == (False, "no native build (make builds one)")


def test_the_pure_switch_wins_over_a_matching_build(tmp_path, monkeypatch):
    manifest = _manifest(tmp_path)
    monkeypatch.setenv(native.PURE_ENV, "1")
    assert native.state(manifest) == (False, f"{native.PURE_ENV} is set: pure Python")


def test_a_pure_child_imports_no_compiled_module():
    code = ("import json, sys, sim_harness.engine, vessel.native; "
            "print(json.dumps([vessel.native.installed() is None, "
            "[m for m, v in sys.modules.items() if vessel.native.compiled(v)]]))")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env={**os.environ, native.PURE_ENV: "1"},
                          capture_output=True, text=True, timeout=120, check=True)
    assert json.loads(done.stdout) == [True, []]


def test_pickle_as_pure_reads_both_forms():
    @dataclass(frozen=True, slots=True)
    class Pair:
        a: float
        b: tuple[int, ...] = ()

    native.pickle_as_pure(Pair)
    pair = Pair(0.1, (2, 3))
    assert pair.__getstate__() == [0.1, (2, 3)]  # type: ignore[attr-defined]
    for state in ([0.1, (2, 3)], {"a": 0.1, "b": (2, 3)}):  # the .py's form and mypyc's own
        fresh = object.__new__(Pair)
        fresh.__setstate__(state)  # type: ignore[attr-defined]
        assert fresh == pair


def test_a_vessel_process_does_not_load_openssl_to_check_the_build():
    """hashlib (OpenSSL, about 4 MB resident a process) is imported only when a file must be hashed:
    a vessel node's imports, with the build matching or absent, leave it out."""
    code = ("import sys, swarm.cli, swarm.commands.nodes, swarm.node, swarm.world_link, sim_harness.engine; "
            "print(sorted(m for m in sys.modules if m in ('hashlib', '_hashlib')))")
    for pure in ("", "1"):
        out = subprocess.run([sys.executable, "-c", code], cwd=native.ROOT, capture_output=True, text=True,
                             timeout=120, env={**os.environ, native.PURE_ENV: pure})
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip() == "[]", (pure, out.stdout)


def _build_script():  # scripts/ is not a package: load the build script by its path
    spec = importlib.util.spec_from_file_location("build_native", ROOT / "scripts" / "build_native.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_compiled_init_of_each_value_type_is_its_dataclass_init_and_no_line_moves():
    """The build gives each class that a compiled module hands to quick_init an `__init__` of its
    own: the dataclass's parameters, in order, with the same defaults (and its `__post_init__`)."""
    build = _build_script()
    checked = 0
    for name in build.MODULES:
        text = (ROOT / name).read_text()
        changed = build.compiled_inits(text)
        assert changed.count("\n") == text.count("\n"), name  # tracebacks of compiled code keep their lines
        module = importlib.import_module(name[:-3].replace("/", "."))
        wanted = build._quick_init_classes(ast.parse(text))
        for node in ast.parse(changed).body:
            if not isinstance(node, ast.ClassDef) or node.name not in wanted:
                continue
            init = next(x for x in node.body if isinstance(x, ast.FunctionDef) and x.name == "__init__")
            cls = getattr(module, node.name)
            fields = dataclasses.fields(cls)
            assert [a.arg for a in init.args.args[1:]] == [f.name for f in fields], node.name
            defaults = [eval(ast.unparse(d), vars(module)) for d in init.args.defaults]
            expected = [f.default for f in fields if f.default is not dataclasses.MISSING]
            assert repr(defaults) == repr(expected), node.name  # (repr: some defaults are NaN)
            assert all(f.default_factory is dataclasses.MISSING for f in fields)
            posts = [ast.unparse(x) for x in init.body].count("self.__post_init__()")
            assert posts == (1 if hasattr(cls, "__post_init__") else 0), node.name
            checked += 1
    assert checked >= 18  # the value types of the per-tick path, HullState to TickReport


def test_a_class_the_build_cannot_give_an_init_keeps_the_interpreted_one():
    build = _build_script()
    text = """from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class Plain:
    a: float
    b: int = 2


@dataclass(frozen=True, slots=True)
class Made:
    a: tuple[int, ...] = field(default_factory=tuple)


@dataclass(frozen=True, slots=True)
class Spelled:
    a: tuple[int, ...] = dataclasses.field(default_factory=tuple)


quick_init(Plain)
quick_init(Made)
quick_init(Spelled)
"""
    changed = build.compiled_inits(text)
    assert "@dataclass(frozen=True, slots=True, init=False)\nclass Plain:" in changed
    init = "    def __init__(self, a: float, b: int = 2) -> None: self.a = a; self.b = b  # type: ignore[misc]"
    assert init in changed
    assert changed.split("class Made:")[1] == text.split("class Made:")[1]  # default factories: left alone
    assert changed.count("\n") == text.count("\n")


@pytest.mark.skipif(not _built(), reason="no usable native build (make builds one)")
def test_in_the_build_the_value_types_are_made_by_compiled_code():
    from vessel.control.stack import TickReport
    from vessel.model.dynamics import HullState

    for cls in (HullState, TickReport):
        assert native.compiled(sys.modules[cls.__module__]) and not inspect.isfunction(cls.__init__)
        assert cls.__dataclass_params__.frozen  # type: ignore[attr-defined]
    state = HullState(1.0, 2.0, 3.0, 0.5, -0.25, 0.125)
    with pytest.raises(dataclasses.FrozenInstanceError):
        state.x = 0.0  # type: ignore[misc]
    assert dataclasses.replace(state, x=4.0) == HullState(4.0, 2.0, 3.0, 0.5, -0.25, 0.125)
