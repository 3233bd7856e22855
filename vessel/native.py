"""The compiled hot path: the mypyc build of some modules, used only while it matches the sources.

`make` (through `scripts/build_native.py`) compiles the per-tick modules listed there with mypyc
into `build/native/lib` and writes `build/native/manifest.json`: the extension file of each
compiled module, the interpreter it was built for, and the size, modification time and SHA-256 of
every `.py` file of the four packages and of `pyproject.toml` (mypyc compiles a module with the
types of everything it imports, and the mypy settings, so the build is the whole tree's). Each
package's `__init__` calls `install()`, which puts a finder for the compiled modules first on
`sys.meta_path` when, and only when:

- `USV_SWARM_PURE` is unset or empty (`USV_SWARM_PURE=1` runs everything as pure Python);
- the manifest exists and was built for this interpreter (its extension suffix);
- every source file is the one the build saw: same set of files and, for each, the same size and
  modification time or else the same SHA-256 (a checkout that touches a file without changing it
  keeps the build; one changed byte anywhere in the tree drops all of it).

Otherwise nothing is installed and every module imports from its `.py` as before. All or nothing:
the compiled modules call each other directly in C, so one module's stale code would be used by
the others even if that one module were imported from source. Nothing is written next to the
sources, and nothing is ever imported from a build that does not match: a stale build is never
used, it is ignored until `make` rebuilds it. `state()` says which of these holds (`python
scripts/build_native.py --status` prints it).

Pure Python is the source of truth: mypyc keeps IEEE double arithmetic and calls the same libm
through `math`, and the compiled and pure runs are held equal to the bit by
`tests/test_native.py`. This module imports only the standard library.
"""

from __future__ import annotations

import dataclasses
import importlib.abc
import importlib.machinery
import importlib.util
import json
import os
import sys
from collections.abc import Sequence
from importlib.machinery import ModuleSpec
from pathlib import Path
from types import ModuleType
from typing import Any

ROOT = Path(__file__).resolve().parent.parent  # the tree that holds the four packages
BUILD = ROOT / "build" / "native"
MANIFEST = BUILD / "manifest.json"
PACKAGES = ("vessel", "formation_config", "swarm", "sim_harness")
PURE_ENV = "USV_SWARM_PURE"
SUFFIX = importlib.machinery.EXTENSION_SUFFIXES[0]  # e.g. .cpython-311-x86_64-linux-gnu.so


def source_files(root: Path = ROOT) -> list[str]:
    """Every file the build depends on, relative to `root`, sorted: the packages' `.py`, `pyproject.toml`
    and the build script (which rewrites the value types' `__init__` for mypyc)."""
    found = [name for name in ("pyproject.toml", "scripts/build_native.py") if (root / name).is_file()]
    for package in PACKAGES:
        for folder, dirs, files in os.walk(root / package):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            found.extend(os.path.relpath(os.path.join(folder, f), root) for f in files if f.endswith(".py"))
    return sorted(found)


def _sha256(path: Path) -> str:
    """The file's SHA-256. hashlib is imported here, not at the top: it loads the OpenSSL library,
    about 4 MB of resident memory in every process, and a matching build needs no digest at all."""
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def file_record(path: Path) -> list[Any]:
    """[size, modification time in ns, SHA-256] of one source file, as the manifest holds it."""
    stat = path.stat()
    return [stat.st_size, stat.st_mtime_ns, _sha256(path)]


def _matches(recorded: dict[str, list[Any]], root: Path) -> str:
    """'' when the tree's sources are the recorded ones, else which one differs."""
    current = source_files(root)
    if sorted(recorded) != current:
        extra = sorted(set(current) - set(recorded))[:1] or sorted(set(recorded) - set(current))[:1]
        return f"the set of source files changed ({extra[0]})"
    for name in current:
        size, mtime_ns, digest = recorded[name]
        stat = (root / name).stat()
        if stat.st_size == size and stat.st_mtime_ns == mtime_ns:
            continue
        if stat.st_size != size or _sha256(root / name) != digest:
            return f"{name} changed since the build"
    return ""


def _load_manifest(manifest: Path) -> tuple[dict[str, Any] | None, str]:
    try:
        data = json.loads(manifest.read_text())
    except FileNotFoundError:
        return None, "no native build (make builds one)"
    except (OSError, ValueError) as exc:
        return None, f"the native build's manifest is unreadable ({exc})"
    if not isinstance(data, dict) or data.get("suffix") != SUFFIX:
        return None, f"the native build is not for this interpreter ({SUFFIX})"
    return data, ""


def state(manifest: Path = MANIFEST, root: Path = ROOT) -> tuple[bool, str]:
    """(whether the compiled modules may be used, why or why not, in one sentence)."""
    if os.environ.get(PURE_ENV, ""):
        return False, f"{PURE_ENV} is set: pure Python"
    data, why = _load_manifest(manifest)
    if data is None:
        return False, why
    stale = _matches(data["sources"], root)
    if stale:
        return False, f"the native build is stale and not used: {stale} (make rebuilds it)"
    modules: dict[str, str] = data["modules"]
    missing = [m for m, f in modules.items() if not (manifest.parent / f).is_file()]
    if missing:
        return False, f"the native build is incomplete ({missing[0]} has no extension file)"
    return True, f"{len(modules) - 1} modules compiled with mypyc {data.get('mypy', '?')}"


class NativeLoader(importlib.machinery.ExtensionFileLoader):
    """Loads a compiled module, then gives its slotted dataclasses the pickled form of their `.py`.

    A slotted dataclass pickles its state as the list of its fields' values; the native class mypyc
    makes of it would pickle a dict, which the pure class cannot read (nor the native one the
    list). Given the list form, with either form read, a pickle made by a compiled process loads in
    a pure one and the other way round (the sweep's workers, a build that went stale meanwhile).
    """

    def __init__(self, fullname: str, path: str, slotted: dict[str, list[str]]) -> None:
        super().__init__(fullname, path)
        self.slotted = slotted

    def exec_module(self, module: ModuleType) -> None:
        super().exec_module(module)
        # mypyc loads the modules of its group that this one imports itself, not through the
        # finder: every compiled module loaded in full so far gets its classes' pickled form here
        # (the outermost import of a chain ends last, when all of the chain's modules are whole;
        # no compiled module imports another inside a function, where this would miss it).
        for name, classes in self.slotted.items():
            loaded = sys.modules.get(name)
            if (loaded is not None and not getattr(loaded, "__pickle_as_pure__", False)
                    and all(hasattr(loaded, c) for c in classes)):
                for c in classes:
                    pickle_as_pure(getattr(loaded, c))
                loaded.__pickle_as_pure__ = True  # type: ignore[attr-defined]


def pickle_as_pure(cls: type) -> None:
    """Give the native form of a slotted dataclass the pickled state of its pure form (see NativeLoader)."""
    names = tuple(f.name for f in dataclasses.fields(cls))

    def __getstate__(self: object) -> list[object]:
        return [getattr(self, n) for n in names]

    def __setstate__(self: object, state: list[object] | dict[str, object]) -> None:
        values = state if isinstance(state, list) else [state[n] for n in names]
        for n, value in zip(names, values, strict=True):
            object.__setattr__(self, n, value)

    setattr(cls, "__getstate__", __getstate__)  # noqa: B010 - mypy refuses a method assigned by name
    setattr(cls, "__setstate__", __setstate__)  # noqa: B010


class NativeFinder(importlib.abc.MetaPathFinder):
    """Finds the compiled modules of a matching build (and mypyc's shared library for them)."""

    def __init__(self, modules: dict[str, Path], slotted: dict[str, list[str]]) -> None:
        self.modules = modules
        self.slotted = slotted

    def find_spec(self, fullname: str, path: Sequence[str] | None,
                  target: ModuleType | None = None) -> ModuleSpec | None:
        file = self.modules.get(fullname)
        if file is None:
            return None
        loader = NativeLoader(fullname, str(file), self.slotted)
        return importlib.util.spec_from_file_location(fullname, file, loader=loader)


def installed() -> NativeFinder | None:
    """The finder `install()` put on `sys.meta_path`, if any."""
    return next((f for f in sys.meta_path if isinstance(f, NativeFinder)), None)


def install() -> bool:
    """Put the compiled modules first when the build matches the sources (see the module docstring)."""
    if installed() is not None:
        return True
    usable, _ = state()
    if not usable:
        return False
    data, _ = _load_manifest(MANIFEST)
    assert data is not None
    modules = data["modules"]
    sys.meta_path.insert(0, NativeFinder({name: BUILD / file for name, file in modules.items()}, data["slotted"]))
    return True


def compiled(module: ModuleType) -> bool:
    """Whether `module` was imported from the native build."""
    return str(getattr(module, "__file__", "")).startswith(str(BUILD))

