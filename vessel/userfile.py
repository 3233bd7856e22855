"""Reading the TOML files a user names, with one sentence for each problem.

`read_user_file` and `parse_user_toml` turn a missing file, an unreadable file or a syntax error into
a `UserFileError`; `TomlReader` gives typed access to the parsed document and raises the same error
naming the dotted key. Each file format passes the `UserFileError` subclass that names its kind
(`ParameterFileError`, `HardwareFileError`, `FormationFileError`, `ScenarioFileError`).

Keys are addressed as `(table, key, where)`: `where` is the dotted path of `table` with a trailing
dot ("card.", "vessels[F1].follow.", "" at the top), so the key named in the error is `where + key`.
A `default` makes the key optional; without one a missing key is an error.

A file with several problems reports them all at once: `only` names every unknown key of a table,
and a reader can gather the errors of independent parts (`with reader.gather(): ...` around each
table) and raise them together with `finish()`: one error, its message a line per problem.
"""

from __future__ import annotations

import contextlib
import difflib
import enum
import math
import tomllib
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any, Final, TypeVar

from vessel.errors import UserFileError


class _Missing(enum.Enum):
    MISSING = enum.auto()


MISSING: Final = _Missing.MISSING  # the `default` of a key that must be present
T = TypeVar("T")
NO_TABLE: Final[Mapping[str, Any]] = MappingProxyType({})  # the fallback of a table that could not be read


def read_user_file(path: Path, error: type[UserFileError] = UserFileError) -> str:
    """The text of a file a user named; a missing or unreadable file raises `error(...)`."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise error(str(path), None, "does not exist.") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise error(str(path), None, f"cannot be read ({exc}).") from exc


def parse_user_toml(text: str, source: str, error: type[UserFileError] = UserFileError) -> dict[str, Any]:
    """TOML text a user supplied; a syntax error raises `error(source, None, ...)`."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(source, None, f"is not valid TOML ({exc}).") from exc


def did_you_mean(word: str, choices: Sequence[str]) -> str:
    """The hint "; did you mean 'X'?" for a close match of `word` among `choices`, or "" if none."""
    guess = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"; did you mean '{guess[0]}'?" if guess else ""


def _either(choices: Sequence[str]) -> str:
    quoted = [f"'{c}'" for c in choices]
    return quoted[0] if len(quoted) == 1 else f"{', '.join(quoted[:-1])} or {quoted[-1]}"


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


class TomlReader:
    """Typed access to a parsed TOML document; every problem raises `error(source, key, problem)`."""

    def __init__(self, source: str, error: type[UserFileError] = UserFileError) -> None:
        self.source = source
        self.error = error
        self.problems: list[UserFileError] = []
        self._gathering = 0
        self._meant: set[str] = set()  # keys a misspelled key was taken for

    def fail(self, key: str | None, problem: str) -> UserFileError:
        """The error for `key` (None: the whole file); the caller raises it."""
        return self.error(self.source, key, problem)

    def _record(self, problem: UserFileError) -> None:
        if all(str(p) != str(problem) for p in self.problems):  # a shared file fails once
            self.problems.append(problem)

    @contextlib.contextmanager
    def gather(self) -> Iterator[None]:
        """Record a file error raised inside (that part is abandoned) instead of raising it; within,
        `only` records unknown keys and lets the reading go on. Raise them with `finish()`."""
        self._gathering += 1
        try:
            yield
        except UserFileError as exc:
            self._record(exc)
        finally:
            self._gathering -= 1

    def gathered(self, read: Callable[[], T], fallback: T) -> T:
        """`read()`, or `fallback` with the file error it raised recorded (see `gather`): one key
        read on its own, so that a file with several bad values names every one."""
        with self.gather():
            return read()
        return fallback

    def finish(self) -> None:
        """Raise what was gathered: the one error as it is, or one error listing them all."""
        # "'speed_mps' is missing" says nothing that "'sped_mps' ...; did you mean 'speed_mps'?" did not
        problems = [p for p in self.problems if not (p.problem == "is missing." and p.key in self._meant)]
        self.problems = []
        if len(problems) == 1:
            raise problems[0]
        if problems:
            lines = "".join("\n  " + self._line(p).replace("\n", "\n  ") for p in problems)  # nested: indented
            raise self.fail(None, f"has {len(problems)} problems:{lines}")

    def _line(self, problem: UserFileError) -> str:
        if problem.path != self.source or type(problem) is not self.error:
            return str(problem)  # another file (a parameter file named here): it names itself
        return f"key '{problem.key}' {problem.problem}" if problem.key else problem.problem

    def _get(self, table: Mapping[str, Any], key: str, where: str, default: object) -> Any:
        value = table.get(key, default)
        if value is MISSING:
            raise self.fail(f"{where}{key}", "is missing.")
        return value

    def only(self, table: Mapping[str, Any], allowed: Sequence[str], where: str = "") -> None:
        """Refuse every key of `table` that is not in `allowed`, each with a hint (in file order)."""
        for key in table:
            if key not in allowed:
                hint = did_you_mean(key, allowed) or f"; known keys: {', '.join(allowed)}."
                self._record(self.fail(f"{where}{key}", f"is not a known key{hint}"))
                self._meant.update(f"{where}{guess}" for guess in
                                   difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.6))
        if not self._gathering:
            self.finish()

    def table(self, parent: Mapping[str, Any], key: str, where: str = "",
              keys: Sequence[str] | None = None) -> Mapping[str, Any]:
        """The sub-table `key` ({} when absent); with `keys`, no other key may appear in it."""
        value = parent.get(key, {})
        if not isinstance(value, Mapping):
            raise self.fail(f"{where}{key}", f"must be a table, not {value!r}.")
        if keys is not None:
            self.only(value, keys, f"{where}{key}.")
        return value

    def tables(self, parent: Mapping[str, Any], key: str, where: str = "") -> list[Mapping[str, Any]]:
        """The array of tables `[[key]]` ([] when absent)."""
        value = parent.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, Mapping) for v in value):
            raise self.fail(f"{where}{key}", f"must be an array of tables ([[{key}]]).")
        return value

    def number(self, table: Mapping[str, Any], key: str, where: str = "", default: float | _Missing = MISSING,
               *, at_least: float | None = None, greater_than: float | None = None,
               at_most: float | None = None, below: float | None = None) -> float:
        """A finite number (an integer is read as a float) within the bounds given."""
        value = self._get(table, key, where, default)
        if not _is_number(value):
            raise self.fail(f"{where}{key}", f"must be a number, not {value!r}.")
        if not math.isfinite(value):
            raise self.fail(f"{where}{key}", f"must be finite, not {value!r}.")
        self._bounds(f"{where}{key}", value, f"{value:g}", at_least, greater_than, at_most, below)
        return float(value)

    def positive(self, table: Mapping[str, Any], key: str, where: str = "",
                 default: float | _Missing = MISSING) -> float:
        """A finite number greater than 0."""
        return self.number(table, key, where, default, greater_than=0.0)

    def integer(self, table: Mapping[str, Any], key: str, where: str = "", default: int | _Missing = MISSING,
                *, at_least: int | None = None, at_most: int | None = None) -> int:
        """A whole number (not a float, not a bool) within the bounds given."""
        value = self._get(table, key, where, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(f"{where}{key}", f"must be a whole number, not {value!r}.")
        self._bounds(f"{where}{key}", value, str(value), at_least, None, at_most, None)
        return value

    def _bounds(self, dotted: str, value: float, shown: str, at_least: float | None,
                greater_than: float | None, at_most: float | None, below: float | None) -> None:
        broken = (("at least", at_least) if at_least is not None and value < at_least else
                  ("greater than", greater_than) if greater_than is not None and value <= greater_than else
                  ("at most", at_most) if at_most is not None and value > at_most else
                  ("below", below) if below is not None and value >= below else None)
        if broken is not None:
            words, limit = broken
            shown_limit = str(limit) if isinstance(limit, int) else f"{limit:g}"
            raise self.fail(dotted, f"is {shown} but must be {words} {shown_limit}.")

    def boolean(self, table: Mapping[str, Any], key: str, where: str = "",
                default: bool | _Missing = MISSING) -> bool:
        value = self._get(table, key, where, default)
        if not isinstance(value, bool):
            raise self.fail(f"{where}{key}", f"must be true or false, not {value!r}.")
        return value

    def string(self, table: Mapping[str, Any], key: str, where: str = "", default: str | _Missing = MISSING,
               *, choices: Sequence[str] | None = None, empty: bool = True) -> str:
        """A string; with `choices`, one of them; with `empty=False`, not the empty string."""
        value = self._get(table, key, where, default)
        if not isinstance(value, str):
            raise self.fail(f"{where}{key}", f"must be a string, not {value!r}.")
        if not empty and not value:
            raise self.fail(f"{where}{key}", "must not be empty.")
        if choices is not None and value not in choices:
            raise self.fail(f"{where}{key}", f"is '{value}' but must be {_either(choices)}.")
        return value

    def numbers(self, table: Mapping[str, Any], key: str, where: str = "",
                default: Sequence[float] | _Missing = MISSING) -> list[float]:
        """A list of finite numbers, read as floats."""
        value = self._get(table, key, where, default)
        if not isinstance(value, list | tuple) or not all(_is_number(v) and math.isfinite(v) for v in value):
            raise self.fail(f"{where}{key}", f"must be a list of finite numbers, not {value!r}.")
        return [float(v) for v in value]
