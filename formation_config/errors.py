"""Errors of formation files (part of the tree drawn in `vessel.errors`).

    InputError
     +-- FormationFileError     a formation file: syntax, unknown key, wrong type, missing file
"""

from __future__ import annotations

from vessel.errors import InputError


class FormationFileError(InputError):
    """A formation file cannot be read; `path` and the dotted `key` say where."""

    def __init__(self, path: str, key: str | None, problem: str) -> None:
        self.path = path
        self.key = key
        self.problem = problem
        where = f"key '{key}' in formation file '{path}'" if key else f"formation file '{path}'"
        super().__init__(f"{where} {problem}")
