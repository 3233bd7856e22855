"""Compile the per-tick modules with mypyc into build/native (see vessel/native.py); never required.

Run by `make` before the tests, the demo and the benchmarks: `python scripts/build_native.py`.
Nothing happens when the build already matches the sources (a second or less, the sources'
stats and hashes). Without mypyc, without a C compiler or the Python headers, with
`USV_SWARM_PURE=1`, or when the build fails, it says so in one line, removes any old build's
manifest (so that nothing stale is used) and exits 0: the project then runs as pure Python.
`--force` rebuilds; `--clean` removes the build; `--status` says whether it is used and why.

The build compiles a copy of the tree in which each value type given to `vessel.values.quick_init`
has an `__init__` of its own in the class body (`compiled_inits`): the same parameters, defaults
and `__post_init__` call as the dataclass's, setting the fields directly, which mypyc compiles to
C: the in-process engine ran 1.7 times as fast for it (docs/performance.md). The copy keeps
every line where it was, so that a traceback from compiled code points at the real source.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from vessel import native  # noqa: E402 - the tree's own paths and hashes, stdlib only

# The per-tick path: every module that a control period of the in-process engine (and a node's
# tick) spends its time in, and that mypyc compiles with no change to its behaviour.
MODULES = (
    "vessel/values.py",
    "vessel/model/dynamics.py", "vessel/model/geometry.py", "vessel/model/io_models.py",
    "vessel/model/reference.py", "vessel/model/relation.py", "vessel/model/propulsion.py",
    "vessel/model/params.py", "vessel/model/prediction.py",
    "vessel/control/smc.py", "vessel/control/gains.py", "vessel/control/observer.py",
    "vessel/control/stack.py", "vessel/control/modes.py", "vessel/control/smoothing.py",
    "vessel/control/base.py", "vessel/control/followers.py", "vessel/control/giveway.py",
    "vessel/control/pid.py", "vessel/control/planner.py", "vessel/control/paths.py",
    "vessel/control/station.py", "vessel/control/rejoin.py", "vessel/control/transition.py",
    "vessel/control/table.py",
    "formation_config/instant.py", "formation_config/references.py", "formation_config/model.py",
    "swarm/core/leaders.py", "swarm/core/traffic.py", "swarm/core/control.py",
    "sim_harness/plant.py", "sim_harness/environment.py", "sim_harness/engine.py",
    "swarm/core/node.py", "swarm/core/lockstep.py", "swarm/core/report.py", "swarm/world_link.py",
    "swarm/node.py",
)
GROUP = "usv_swarm"  # mypyc's shared library: usv_swarm__mypyc
LOG = native.BUILD / "build.log"


def _say(message: str) -> None:
    print(f"native build: {message}", flush=True)


def _up_to_date() -> bool:
    usable, _ = native.state()
    if not usable:
        return False
    data = json.loads(native.MANIFEST.read_text())
    if data.get("listed") != list(MODULES):
        return False
    # A file touched but not changed (a checkout) matches by its digest; record its new stats, so
    # that processes match by stats again and need not hash (and load OpenSSL) at every start.
    current = {name: native.file_record(ROOT / name) for name in native.source_files()}
    if any(current[n][2] != data["sources"][n][2] for n in current):
        return False  # changed since the check above: leave it to the next make
    if current != data["sources"]:
        data["sources"] = current
        tmp = native.MANIFEST.with_name("manifest.json.new")
        tmp.write_text(json.dumps(data, indent=1) + "\n")
        tmp.replace(native.MANIFEST)
    return True


def slotted_dataclasses(module_file: str) -> list[str]:
    """The module's top-level classes decorated `@dataclass(..., slots=True)` (see vessel.native.NativeLoader)."""
    found = []
    for node in ast.parse((ROOT / module_file).read_text()).body:
        if isinstance(node, ast.ClassDef):
            for d in node.decorator_list:
                if (isinstance(d, ast.Call) and getattr(d.func, "id", "") == "dataclass"
                        and any(k.arg == "slots" and getattr(k.value, "value", False) is True for k in d.keywords)):
                    found.append(node.name)
    return found


def _missing_tools() -> str:
    try:
        import mypyc.build  # noqa: F401
        import setuptools  # type: ignore[import-untyped]  # noqa: F401
    except ImportError as exc:
        return f"{exc.name} is not installed (pip install -e '.[native]')"
    compiler = (sysconfig.get_config_var("CC") or "cc").split()[0]
    if shutil.which(compiler) is None:
        return f"no C compiler ({compiler})"
    if not (Path(sysconfig.get_paths()["include"]) / "Python.h").is_file():
        return "no Python headers (Python.h)"
    return ""


def _quick_init_classes(tree: ast.Module) -> set[str]:
    """The names of the classes a module gives to `quick_init` at its top level, as
    `quick_init(A)` or `for _t in (A, B): quick_init(_t)`."""
    def calls(stmts: list[ast.stmt]) -> list[ast.Call]:
        return [x.value for x in stmts if isinstance(x, ast.Expr) and isinstance(x.value, ast.Call)
                and getattr(x.value.func, "id", "") == "quick_init" and len(x.value.args) == 1]

    found = {c.args[0].id for c in calls(tree.body) if isinstance(c.args[0], ast.Name)}
    for loop in (x for x in tree.body if isinstance(x, ast.For) and isinstance(x.target, ast.Name)):
        if isinstance(loop.iter, ast.Tuple) and any(getattr(c.args[0], "id", "") == loop.target.id
                                                      for c in calls(loop.body)):
            found |= {e.id for e in loop.iter.elts if isinstance(e, ast.Name)}
    return found


def _init_line(cls: ast.ClassDef, text: str) -> str | None:
    """A one-line `__init__` for `cls` as its dataclass would make it, or None where the class is
    not one this handles (then `quick_init` gives it the interpreted one, as without a build)."""
    if any(isinstance(x, ast.FunctionDef) and x.name == "__init__" for x in cls.body):
        return None
    params, sets = [], []
    for stmt in cls.body:
        if not (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name) and stmt.simple):
            continue
        annotation = ast.get_source_segment(text, stmt.annotation) or ""
        if "ClassVar" in annotation or "InitVar" in annotation or "\n" in annotation:
            return None
        name = stmt.target.id
        if stmt.value is None:
            params.append(f"{name}: {annotation}")
        else:
            default = ast.get_source_segment(text, stmt.value) or ""
            called = stmt.value.func if isinstance(stmt.value, ast.Call) else None
            if "field" in (getattr(called, "id", ""), getattr(called, "attr", "")) or "\n" in default:
                return None  # field(...) or dataclasses.field(...): a factory or options of its own
            params.append(f"{name}: {annotation} = {default}")
        sets.append(f"self.{name} = {name}")
    if any(isinstance(x, ast.FunctionDef) and x.name == "__post_init__" for x in cls.body):
        sets.append("self.__post_init__()")
    return f"    def __init__(self, {', '.join(params)}) -> None: {'; '.join(sets or ['pass'])}  # type: ignore[misc]"


def compiled_inits(text: str) -> str:
    """A module's source with a compiled `__init__` in each class it gives to `quick_init` (see the
    module docstring), and `init=False` in that class's `@dataclass(...)`. The `__init__` takes the
    blank line after the class, so no line moves (a class followed by no blank line gets none)."""
    tree = ast.parse(text)
    wanted = _quick_init_classes(tree)
    lines = text.split("\n")
    classes = [x for x in tree.body if isinstance(x, ast.ClassDef) and x.name in wanted]
    for cls in sorted(classes, key=lambda x: x.lineno, reverse=True):  # from the end: positions hold
        decorator = next((d for d in cls.decorator_list if isinstance(d, ast.Call)
                          and getattr(d.func, "id", "") == "dataclass"), None)
        init = _init_line(cls, text)
        end = cls.end_lineno
        if (decorator is None or init is None or end is None or decorator.end_lineno is None
                or any(k.arg == "init" for k in decorator.keywords) or end >= len(lines) or lines[end].strip()):
            continue
        lines[end] = init  # the blank line after the class (lines[] counts from 0, end_lineno from 1)
        row, col = decorator.end_lineno - 1, decorator.end_col_offset - 1  # at the closing parenthesis
        separator = ", " if decorator.args or decorator.keywords else ""
        lines[row] = lines[row][:col] + separator + "init=False" + lines[row][col:]
    return "\n".join(lines)


def _build() -> str:
    """Build into a fresh directory; '' on success, else why not."""
    before = {name: native.file_record(ROOT / name) for name in native.source_files()}
    staging = native.BUILD.with_name("native.new")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    source = staging / "src"  # the tree as mypyc compiles it: the listed modules with compiled_inits
    for name in before:
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        text = (ROOT / name).read_text(encoding="utf-8")
        (source / name).write_text(compiled_inits(text) if name in MODULES else text, encoding="utf-8")
    setup = ("import sys; from setuptools import setup; from mypyc.build import mypycify; "
             f"setup(name='usv-swarm-native', ext_modules=mypycify(sys.argv[1:], opt_level='3', "
             f"group_name={GROUP!r}, target_dir={str(staging / 'c')!r}), "
             f"script_args=['build_ext', '-j', '2', '--build-lib', {str(staging / 'lib')!r}, "
             f"'--build-temp', {str(staging / 'temp')!r}])")
    with (staging / "build.log").open("w") as log:
        done = subprocess.run([sys.executable, "-c", setup, *MODULES], cwd=source, stdout=log,
                              stderr=subprocess.STDOUT, check=False, env={**os.environ, "PYTHONPATH": str(source)})
    if done.returncode != 0:
        shutil.rmtree(native.BUILD, ignore_errors=True)
        native.BUILD.parent.mkdir(exist_ok=True)
        staging.rename(native.BUILD)
        return f"mypyc failed (exit {done.returncode}, see {LOG.relative_to(ROOT)})"
    lib = staging / "lib"
    modules = {".".join(p.relative_to(lib).parts)[: -len(native.SUFFIX)]: str(p.relative_to(staging))
               for p in sorted(lib.rglob(f"*{native.SUFFIX}"))}
    expected = {m[:-3].replace("/", ".") for m in MODULES} | {f"{GROUP}__mypyc"}
    if set(modules) != expected:
        return f"the build made {sorted(set(modules) ^ expected)} unexpectedly"
    after = {name: native.file_record(ROOT / name) for name in native.source_files()}
    if after != before:
        return "the sources changed during the build; run make again"
    import mypy.version

    manifest = {"suffix": native.SUFFIX, "mypy": mypy.version.__version__, "listed": list(MODULES),
                "modules": modules, "sources": before,
                "slotted": {m[:-3].replace("/", "."): slotted_dataclasses(m) for m in MODULES}}
    (staging / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    shutil.rmtree(native.BUILD, ignore_errors=True)
    staging.rename(native.BUILD)
    return ""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--force", action="store_true", help="rebuild even when the build matches")
    parser.add_argument("--clean", action="store_true", help="remove the build and stop")
    parser.add_argument("--status", action="store_true", help="say whether the build is used, and stop")
    args = parser.parse_args(argv)
    if args.status:
        print(native.state()[1])
        return 0
    if args.clean:
        shutil.rmtree(native.BUILD, ignore_errors=True)
        return 0
    if os.environ.get(native.PURE_ENV, ""):
        _say(f"skipped, {native.PURE_ENV} is set (pure Python)")
        return 0
    if not args.force and _up_to_date():
        return 0
    native.MANIFEST.unlink(missing_ok=True)  # whatever happens next, the old build is not used
    why = _missing_tools()
    if why:
        _say(f"skipped, {why}: pure Python")
        return 0
    _say(f"compiling {len(MODULES)} modules with mypyc (about a minute)")
    started = time.monotonic()
    why = _build()
    if why:
        _say(f"{why}: pure Python")
        return 0
    _say(f"done in {time.monotonic() - started:.0f} s ({native.state()[1]})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
