"""The kinds of field that the wire's messages are declared with (`swarm.wire.messages`).

A kind says, for one field of a message, what a decoded msgpack item must be and what the message
holds of it, in two forms that agree (tests/test_wire_layouts.py holds them to it):

- `check(x, name, done)`, field by field: the value, or `WireError` with a sentence naming the field;
- `source(items, done, env)`, the field's part of a message's one-pass decoder (`Layout.quick`):
  Python source of a test that holds only when `check` would accept the items as they are, and of
  the expression of the value it would give. The test is stricter where that is simpler (an int
  where a float belongs fails it: `check` then takes it as its float) and never raises.

It also says how the field reads in the docs' table of messages (`words`) and in a JSON schema
(`schema`: its limits). Every field goes on the wire as the message holds it (msgpack writes a
tuple as an array, as it does a list); only a list of rows is written otherwise (`layout.Rows`).
`Spread` is the one kind of more than one item: a dataclass of numbers laid inline, one an item.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import fields
from typing import Any

from vessel.errors import SwarmError

LARGEST = sys.float_info.max  # the bound of "any finite number" (inf is beyond it, NaN within no bound)
UNROLLED = 6  # lists of numbers up to this long are tested number by number in the one-pass decoder


class WireError(SwarmError, ValueError):
    """A payload that is not a valid message of the expected kind."""


def figure(x: float) -> str:
    """A limit as the docs write it: 1e7 rather than 1e+07, 2^62 and 2^64 - 1 for such integers."""
    if isinstance(x, int) and x > 1024 and x & (x - 1) == 0:
        return f"2^{x.bit_length() - 1}"
    if isinstance(x, int) and x > 1024 and x & (x + 1) == 0:
        return f"2^{x.bit_length()} - 1"
    return f"{x:g}".replace("e+0", "e").replace("e+", "e")


def bind(env: dict[str, Any], value: Any) -> str:
    """The name under which the one-pass decoder's source finds `value` (added to its namespace)."""
    name = f"_k{len(env)}"
    env[name] = value
    return name


class Kind:
    """One field's kind. `done` holds what the message's earlier fields decoded to (their values for
    `check`, the source of their values for `source`): rows take the fields they inherit from it."""

    __slots__ = ()
    width = 1  # items on the wire

    def check(self, x: Any, name: str, done: Sequence[Any] = ()) -> Any:
        raise NotImplementedError

    def source(self, items: list[str], done: list[str], env: dict[str, Any]) -> tuple[str, str]:
        raise NotImplementedError

    def words(self) -> str:
        raise NotImplementedError

    def schema(self) -> dict[str, Any]:
        return {}


class Number(Kind):
    """A finite number within +-`limit` (an int is taken as its float), or NaN when `nan`."""

    __slots__ = ("limit", "nan")

    def __init__(self, limit: float = math.inf, nan: bool = False) -> None:
        self.limit, self.nan = limit, nan

    def check(self, x: Any, name: str, done: Sequence[Any] = ()) -> float:
        limit = self.limit
        if type(x) is float and -limit <= x <= limit and x - x == 0.0:  # the common case: finite and in range
            return x
        if self.nan and type(x) is float and x != x:
            return x
        if isinstance(x, bool) or not isinstance(x, int | float):
            raise WireError(f"{name} is not a number")
        value = float(x)
        if not math.isfinite(value) or abs(value) > limit:
            raise WireError(f"{name} = {value!r} is not finite or out of range")
        return value

    def source(self, items: list[str], done: list[str], env: dict[str, Any]) -> tuple[str, str]:
        x, bound = items[0], min(self.limit, LARGEST)
        within = f"{-bound!r} <= {x} <= {bound!r}"
        return f"type({x}) is float and ({within} or {x} != {x})" if self.nan else f"type({x}) is float and {within}", x

    def words(self) -> str:
        bound = f"±{figure(self.limit)}" if math.isfinite(self.limit) else "finite"
        return f"{bound} or NaN" if self.nan else bound

    def schema(self) -> dict[str, Any]:
        return {"minimum": -self.limit, "maximum": self.limit} if math.isfinite(self.limit) else {}


class Count(Kind):
    """An integer from 0 to `limit` (nil too when `optional`); `what` names it in errors and docs."""

    __slots__ = ("limit", "optional", "what")

    def __init__(self, limit: int = 2**62, what: str = "a non-negative integer", optional: bool = False) -> None:
        self.limit, self.what, self.optional = limit, what, optional

    def check(self, x: Any, name: str, done: Sequence[Any] = ()) -> int | None:
        if type(x) is int and 0 <= x <= self.limit:
            return x
        if x is None and self.optional:
            return None
        if isinstance(x, bool) or not isinstance(x, int) or not 0 <= x <= self.limit:
            raise WireError(f"{name} is not {self.what}{' or nil' if self.optional else ''}")
        return x

    def source(self, items: list[str], done: list[str], env: dict[str, Any]) -> tuple[str, str]:
        x = items[0]
        test = f"type({x}) is int and 0 <= {x} <= {self.limit}"
        return (f"{x} is None or {test}" if self.optional else test), x

    def words(self) -> str:
        return f"integer 0 to {figure(self.limit)}" + (" or nil" if self.optional else "")

    def schema(self) -> dict[str, Any]:
        return {"minimum": 0, "maximum": self.limit}


class Text(Kind):
    """A string of at most `limit` characters."""

    __slots__ = ("limit",)

    def __init__(self, limit: int) -> None:
        self.limit = limit

    def check(self, x: Any, name: str, done: Sequence[Any] = ()) -> str:
        if type(x) is str and len(x) <= self.limit:
            return x
        raise WireError(f"{name} is not a string of at most {self.limit} characters")

    def source(self, items: list[str], done: list[str], env: dict[str, Any]) -> tuple[str, str]:
        return f"type({items[0]}) is str and len({items[0]}) <= {self.limit}", items[0]

    def words(self) -> str:
        return f"text ≤ {self.limit}"

    def schema(self) -> dict[str, Any]:
        return {"maxLength": self.limit}


class Choice(Kind):
    """One of a few strings; with `limit`, anything that is not a string of at most `limit`
    characters is refused as such before it is called unknown."""

    __slots__ = ("limit", "values")

    def __init__(self, values: frozenset[str] | tuple[str, ...], limit: int | None = None) -> None:
        self.values, self.limit = frozenset(values), limit

    def check(self, x: Any, name: str, done: Sequence[Any] = ()) -> str:
        if type(x) is str and x in self.values:
            return x
        if self.limit is not None:
            Text(self.limit).check(x, name)
        raise WireError(f"unknown {name} {x!r}")

    def source(self, items: list[str], done: list[str], env: dict[str, Any]) -> tuple[str, str]:
        return f"type({items[0]}) is str and {items[0]} in {bind(env, self.values)}", items[0]

    def words(self) -> str:
        return "one of " + ", ".join(sorted(self.values))

    def schema(self) -> dict[str, Any]:
        return {"enum": sorted(self.values)}


class Flag(Kind):
    """True or false."""

    __slots__ = ()

    def check(self, x: Any, name: str, done: Sequence[Any] = ()) -> bool:
        if type(x) is bool:
            return x
        raise WireError(f"{name} is not a boolean")

    def source(self, items: list[str], done: list[str], env: dict[str, Any]) -> tuple[str, str]:
        return f"type({items[0]}) is bool", items[0]

    def words(self) -> str:
        return "boolean"


class Payload(Kind):
    """An embedded message, nil or bytes (its length is bounded by the payload's; it is decoded, and
    so checked, by whoever reads it); `label` names it in errors."""

    __slots__ = ("label",)

    def __init__(self, label: str) -> None:
        self.label = label

    def check(self, x: Any, name: str, done: Sequence[Any] = ()) -> bytes | None:
        if x is None or type(x) is bytes:
            return x
        raise WireError(f"{self.label} is not nil or bytes")

    def source(self, items: list[str], done: list[str], env: dict[str, Any]) -> tuple[str, str]:
        return f"{items[0]} is None or type({items[0]}) is bytes", items[0]

    def words(self) -> str:
        return "bytes or nil (an encoded message)"


class Numbers(Kind):
    """A list of a fixed count of numbers, each of its kind (`parts`), held as a tuple; nil too when
    `optional`. `names` name the numbers in errors and docs (else the field's name does)."""

    __slots__ = ("names", "optional", "parts")

    def __init__(self, parts: tuple[Number, ...], optional: bool = False, names: tuple[str, ...] = ()) -> None:
        self.parts, self.optional, self.names = parts, optional, names

    @classmethod
    def same(cls, count: int, part: Number, optional: bool = False) -> Numbers:
        return cls((part,) * count, optional)

    def check(self, x: Any, name: str, done: Sequence[Any] = ()) -> tuple[float, ...] | None:
        if type(x) is list and len(x) == len(self.parts):
            names = self.names or (name,) * len(x)
            return tuple([part.check(v, n) for part, v, n in zip(self.parts, x, names, strict=True)])
        if x is None and self.optional:
            return None
        raise WireError(f"{name} is not {'nil or ' if self.optional else ''}{len(self.parts)} numbers")

    def source(self, items: list[str], done: list[str], env: dict[str, Any]) -> tuple[str, str]:
        x, count = items[0], len(self.parts)
        if count <= UNROLLED or len(set(self.parts)) > 1:
            each = " and ".join(f"({p.source([f'{x}[{i}]'], done, env)[0]})" for i, p in enumerate(self.parts))
        else:
            each = f"all({self.parts[0].source(['z'], done, env)[0]} for z in {x})"
        test = f"type({x}) is list and len({x}) == {count} and {each}"
        if self.optional:
            return f"{x} is None or {test}", f"None if {x} is None else tuple({x})"
        return test, f"tuple({x})"

    def words(self) -> str:
        if self.names:
            inner = "; ".join(f"`{n}` {p.words()}" for n, p in zip(self.names, self.parts, strict=True))
        else:
            inner = f"{len(self.parts)} × {self.parts[0].words()}"
        return f"[{inner}]" + (" or nil" if self.optional else "")

    def schema(self) -> dict[str, Any]:
        return {"minItems": len(self.parts), "maxItems": len(self.parts)}


class Ages(Kind):
    """A map of ids to numbers of kind `value`."""

    __slots__ = ("value",)

    def __init__(self, value: Number) -> None:
        self.value = value

    def check(self, x: Any, name: str, done: Sequence[Any] = ()) -> dict[str, float]:
        if type(x) is not dict or not all(type(k) is str for k in x):
            raise WireError(f"{name} is not a map of ids")
        return {k: self.value.check(v, name) for k, v in x.items()}

    def source(self, items: list[str], done: list[str], env: dict[str, Any]) -> tuple[str, str]:
        x = items[0]
        return f"type({x}) is dict and all(type(k) is str and {self.value.source(['a'], done, env)[0]} " \
               f"for k, a in {x}.items())", x

    def words(self) -> str:
        return f"map of id to {self.value.words()}"


class Spread(Kind):
    """A frozen dataclass of numbers laid inline on the wire, one item a field in its fields' order;
    `parts` gives each field's kind. Its `check` takes the list of its items."""

    __slots__ = ("cls", "parts", "width")

    def __init__(self, cls: type, **parts: Number) -> None:
        if tuple(parts) != tuple(f.name for f in fields(cls)):
            raise TypeError(f"the parts of a spread {cls.__name__} must be its fields, in their order")
        self.cls, self.parts, self.width = cls, parts, len(parts)

    def check(self, x: Any, name: str, done: Sequence[Any] = ()) -> Any:
        return self.cls(*[part.check(v, n) for (n, part), v in zip(self.parts.items(), x, strict=True)])

    def source(self, items: list[str], done: list[str], env: dict[str, Any]) -> tuple[str, str]:
        tests = [f"({p.source([x], done, env)[0]})" for p, x in zip(self.parts.values(), items, strict=True)]
        return " and ".join(tests), f"{bind(env, self.cls)}({', '.join(items)})"

    def words(self) -> str:
        return "; ".join(f"`{n}` {p.words()}" for n, p in self.parts.items())
