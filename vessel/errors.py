"""The project's error tree. Every error a user can cause derives from `SwarmError`.

    SwarmError (Exception)                  base: a sentence for the user, never a traceback
     +-- InputError (ValueError)            something the user supplied is wrong
     |    +-- ParameterFileError            a vessel parameter file: missing/bad key, syntax
     |    +-- FormationFileError            a formation file (formation_config.errors)
     +-- GeometryError (ArithmeticError)    a model evaluated where it is undefined (l = 0, det b = 0)

Lower-layer exceptions (OSError, tomllib.TOMLDecodeError) are mapped with ``raise ... from exc`` so
that the command line can print ``str(error)`` and exit non-zero.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Protocol


class SwarmError(Exception):
    """Base of every error this project raises on purpose."""


class InputError(SwarmError, ValueError):
    """Input supplied by a user (file, flag, message) is invalid."""


class ParameterFileError(InputError):
    """A vessel parameter file cannot be used.

    `path` names the file, `key` the dotted key at fault (None for file-level problems).
    """

    def __init__(self, path: str, key: str | None, problem: str) -> None:
        self.path = path
        self.key = key
        self.problem = problem
        where = f"key '{key}' in vessel parameter file '{path}'" if key else (
            f"vessel parameter file '{path}'"
        )
        super().__init__(f"{where} {problem}")


class _FileErrorFactory(Protocol):
    def __call__(self, path: str, key: str | None, problem: str) -> InputError: ...


def parse_user_toml(text: str, source: str, error: _FileErrorFactory) -> dict[str, Any]:
    """TOML text a user supplied; a syntax error raises `error(source, None, ...)`."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(source, None, f"is not valid TOML ({exc}).") from exc


def read_user_file(path: Path, error: _FileErrorFactory) -> str:
    """The text of a file a user named; a missing or unreadable file raises `error(...)`."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise error(str(path), None, "does not exist.") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise error(str(path), None, f"cannot be read ({exc}).") from exc


class GeometryError(SwarmError, ArithmeticError):
    """A geometric model is undefined at the given configuration."""
