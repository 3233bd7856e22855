"""Errors of formation files (part of the tree drawn in `vessel.errors`).

    UserFileError
     +-- FormationFileError     a formation file: syntax, unknown key, wrong type, missing file
"""

from __future__ import annotations

from vessel.errors import UserFileError


class FormationFileError(UserFileError):
    """A formation file cannot be read; `path` and the dotted `key` say where."""

    kind = "formation file"
