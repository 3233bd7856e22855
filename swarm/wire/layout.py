"""A message's fields in their wire order (`Layout`), and lists of rows laid out the same way (`Rows`).

Each message is declared once, beside its dataclass in `swarm.wire.messages`, as a layout: its tag,
then every field that travels, by name with its kind (`swarm.wire.kinds`), in the order they
travel. From that one declaration come the items the encoder writes (`items`), the message back
from its items with every check (`decode`, field by field, naming the field at fault), the same in
one pass for the common case (`quick`), the message's row of the table in docs/swarm.md (`words`)
and the limits of its JSON schema (`kind_of`, for `swarm.wire.schemas`).

`quick` is compiled from the kinds' `source` when the layout is made: one boolean expression over
the items, as one would write it by hand for the hot path (a follower decodes every state of its
leaders), then the message built from them; `items` likewise, one tuple of the message's
attributes. Checked field by field through the kinds' methods, a state takes about 2.5 times as
long (6.7 us against 2.5 us, timeit, 2026-12-25). The sources are kept (`quick_source`,
`items_source`); tests/test_wire_layouts.py holds `quick` to `decode` on every message with each
field in turn set to odd values.

A layout's fields, with those it inherits (rows take them from the message that holds them, such
as a world truth's tick), are the first fields of its dataclass in some order; the rest keep their
defaults. A decoded message is built from them by position, the fast way.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from operator import itemgetter
from typing import Any

from swarm.wire.kinds import Kind, Spread, WireError, bind


def _tuple(*values: Any) -> tuple[Any, ...]:
    return values


class Layout:
    """The fields of `cls` in their wire order (`kinds`, by name): after the tag and the version for a
    message (`tag` given), from the first item for a row (`inherit`: the fields it takes from the
    message that holds it). `cls` may be `tuple`, for rows held as plain tuples."""

    def __init__(self, cls: type, tag: str, kinds: dict[str, Kind], inherit: tuple[str, ...] = ()) -> None:
        self.cls, self.tag, self.kinds, self.inherit = cls, tag, kinds, inherit
        names = [*inherit, *kinds]
        if len(names) < 2:
            raise TypeError(f"a layout of {cls.__name__} needs two fields or more, not {names}")
        is_dataclass = dataclasses.is_dataclass(cls)
        self.order = [f.name for f in dataclasses.fields(cls)][:len(names)] if is_dataclass else names
        if sorted(self.order) != sorted(names):
            raise TypeError(f"the wire's fields of {cls.__name__} must be its first fields, not {names}")
        self.make: Callable[..., Any] = cls if is_dataclass else _tuple
        self.arrange = itemgetter(*[names.index(n) for n in self.order])
        start = 2 if tag else 0
        self.plan: list[tuple[str, Callable[..., Any], Callable[[Sequence[Any]], Any]]] = []  # name, check, items
        self.names: list[str] = []  # the names of the items (a spread's by its fields' names)
        for name, kind in kinds.items():
            if isinstance(kind, Rows) and tuple(names[:len(kind.row.inherit)]) != kind.row.inherit:
                raise TypeError(f"{name}: the fields its rows inherit must come first, not {names}")
            at = start + len(self.names)
            take = itemgetter(at) if kind.width == 1 else itemgetter(slice(at, at + kind.width))
            self.plan.append((name, kind.check, take))
            self.names += list(kind.parts) if isinstance(kind, Spread) else [name]
        self.width = len(self.names)
        self.quick_source, self.quick = self._compile()
        self.items: Callable[[Any], tuple[Any, ...]] = tuple  # a row held as a tuple is its own items
        self.items_source = ""
        if is_dataclass:
            self.items_source, self.items = self._compile_items()

    def _compile(self) -> tuple[str, Callable[..., Any]]:
        """The one-pass decoder: its source, and the function."""
        env: dict[str, Any] = {"_make": self.make}
        items = [f"i{k}" for k in range(self.width)]  # the items, unpacked
        inherited = [f"h{k}" for k in range(len(self.inherit))]  # the fields a row inherits, passed in
        values = dict(zip(self.inherit, inherited, strict=True))  # each field's value, as source
        tests, at = [], 0
        for name, kind in self.kinds.items():
            test, values[name] = kind.source(items[at:at + kind.width], list(values.values()), env)
            tests.append(f"({test})")
            at += kind.width
        source = (f"def quick(items{''.join(', ' + h for h in inherited)}):\n"
                  f"    {'_, _, ' if self.tag else ''}{', '.join(items)}, = items\n"
                  f"    if not ({' and '.join(tests)}):\n"
                  f"        return None\n"
                  f"    return _make({', '.join(values[n] for n in self.order)})\n")
        exec(source, env)  # the source is built above from the declaration's kinds
        return source, env["quick"]

    def _compile_items(self) -> tuple[str, Callable[[Any], tuple[Any, ...]]]:
        """The encoder's part: the items of a message on the wire, in their order (after the tag and
        the version); its source, and the function."""
        env: dict[str, Any] = {}
        items: list[str] = []
        for name, kind in self.kinds.items():
            if isinstance(kind, Spread):
                items += [f"msg.{name}.{part}" for part in kind.parts]
            else:
                items.append(f"{bind(env, kind.items)}(msg.{name})" if isinstance(kind, Rows) else f"msg.{name}")
        source = f"def items(msg):\n    return ({', '.join(items)},)\n"
        exec(source, env)  # the source is built above from the declaration's kinds
        return source, env["items"]

    def decode(self, items: Sequence[Any], inherited: Sequence[Any] = ()) -> Any:
        """The message of `items` (of the layout's length), every field checked in its order."""
        done = [*inherited]
        for name, check, take in self.plan:
            done.append(check(take(items), name, done))
        return self.make(*self.arrange(done))

    def rows_of(self, *inherit: str, only: tuple[str, ...] = ()) -> Layout:
        """This message's fields as rows of another: without those it inherits, and only `only` if given."""
        kinds = {n: k for n, k in self.kinds.items() if n not in inherit and (not only or n in only)}
        return Layout(self.cls, "", kinds, inherit)

    def words(self) -> str:
        """The fields as the docs' table of messages gives them."""
        return "; ".join(k.words() if isinstance(k, Spread) else f"`{n}` {k.words()}" for n, k in self.kinds.items())

    def kind_of(self, name: str) -> Kind | None:
        """The kind of field `name` as a recording keeps the message (a spread's fields by their own names)."""
        for field, kind in self.kinds.items():
            if field == name:
                return kind
            if isinstance(kind, Spread) and name in kind.parts:
                return kind.parts[name]
        return None


class Rows(Kind):
    """A list of at most `limit` rows, each a list laid out as `row`, held as a tuple of rows."""

    __slots__ = ("limit", "row")

    def __init__(self, row: Layout, limit: int) -> None:
        self.row, self.limit = row, limit

    def check(self, x: Any, name: str, done: Sequence[Any] = ()) -> tuple[Any, ...]:
        if type(x) is not list or len(x) > self.limit:
            raise WireError(f"{name} is not a list of at most {self.limit}")
        row = self.row
        inherited = done[:len(row.inherit)]
        out = []
        for item in x:
            if type(item) is not list or len(item) != row.width:
                raise WireError(f"each of {name} must be [{', '.join(row.names)}]")
            out.append(row.decode(item, inherited))
        return tuple(out)

    def quick(self, x: list[Any], *inherited: Any) -> tuple[Any, ...] | None:
        """The rows of `x` by their layout's one-pass decoder; None if one of them steps aside."""
        if len(x) > self.limit:
            return None
        row, out = self.row, []
        for item in x:
            made = row.quick(item, *inherited) if type(item) is list and len(item) == row.width else None
            if made is None:
                return None
            out.append(made)
        return tuple(out)

    def source(self, items: list[str], done: list[str], env: dict[str, Any]) -> tuple[str, str]:
        x, rows = items[0], f"r{len(env)}"
        inherited = "".join(f", {v}" for v in done[:len(self.row.inherit)])
        return f"type({x}) is list and ({rows} := {bind(env, self.quick)}({x}{inherited})) is not None", rows

    def items(self, rows: Sequence[Any]) -> list[tuple[Any, ...]]:
        return [self.row.items(r) for r in rows]

    def words(self) -> str:
        return f"list ≤ {self.limit} of [{self.row.words()}]"


def message(tag: str, cls: type, /, **kinds: Kind) -> Layout:
    """The layout of a message: its tag, then its fields in their wire order with their kinds."""
    return Layout(cls, tag, kinds)


def row(cls: type, /, **kinds: Kind) -> Layout:
    """The layout of a row of a message's list (`Rows`): its fields in their wire order with their kinds."""
    return Layout(cls, "", kinds)


def message_table(layouts: Sequence[Layout], version: int) -> str:
    """The docs' table of messages (docs/swarm.md), one row a message, as markdown."""
    head = f"| tag | message | its fields after the tag and the version ({version}), in their order |"
    lines = [head, "| --- | --- | --- |"]
    lines += [f"| `{w.tag}` | `{w.cls.__name__}` | {w.words()} |" for w in layouts]
    return "\n".join(lines) + "\n"
