"""Frozen values built as fast as plain ones: `quick_init` for the small types made on every tick.

A frozen dataclass sets each field in its `__init__` through `object.__setattr__` (its own
`__setattr__` refuses), which looks the slot up on every call: for the dozen values a control tick
builds (the state, the mode machine's inputs, the controller's output, the tick's report) that is
about a fifth of a follower's control path. `quick_init` gives a frozen, slotted dataclass an
`__init__` that sets each slot through the slot's own descriptor instead, with the same
signature, defaults and `__post_init__`. Nothing else changes: the class stays frozen (assignment
still raises `FrozenInstanceError`), `dataclasses.replace`, equality, hashing, repr and pickling
are the dataclass's own. `tests/test_fast_control.py` holds a decorated class to its dataclass
`__init__`.

It is plain Python and knows nothing of how a module is built. In the compiled wheel (`make
fast`, setup.py) the per-tick modules call `quick_init(cls)` after their classes rather than
decorating them: mypyc makes a class native (its fields C struct members) only when no decorator
other than `dataclass` is on it, and a native class's fields are data descriptors of the class
like slots, which `quick_init` sets the same way. Its `__init__` stays interpreted there. Whether
it still pays, pure and compiled, is measured in docs/performance.md ("Pure and compiled").
"""

from __future__ import annotations

import dataclasses
from typing import TypeVar

T = TypeVar("T")

_NO_VALUE = object()  # a default_factory field given no value


def quick_init(cls: type[T]) -> type[T]:
    """`cls` (a frozen dataclass with slots) with the fast `__init__` of the module docstring."""
    params = getattr(cls, "__dataclass_params__", None)
    if params is None or not params.frozen:
        raise TypeError(f"quick_init is for frozen dataclasses with slots, not {cls.__name__}")
    fields = dataclasses.fields(cls)  # type: ignore[arg-type]
    namespace: dict[str, object] = {"_NO_VALUE": _NO_VALUE}
    signature, body = [], []
    for f in fields:
        if not f.init or f.kw_only:
            raise TypeError(f"quick_init does not handle {cls.__name__}.{f.name} (init=False or kw_only)")
        name = f.name
        if f.default is not dataclasses.MISSING:
            namespace[f"_default_{name}"] = f.default
            signature.append(f"{name}=_default_{name}")
        elif f.default_factory is not dataclasses.MISSING:
            namespace[f"_factory_{name}"] = f.default_factory
            signature.append(f"{name}=_NO_VALUE")
            body.append(f"    if {name} is _NO_VALUE:\n        {name} = _factory_{name}()")
        else:
            signature.append(name)
        slot: object = next((k.__dict__[name] for k in cls.__mro__ if name in k.__dict__), None)
        setter = getattr(type(slot), "__set__", None)  # a slot's (or a native class's) descriptor
        if setter is None:  # a plain class attribute (the field's default) or nothing: not slotted
            raise TypeError(f"quick_init is for frozen dataclasses with slots, not {cls.__name__}")
        namespace[f"_set_{name}"] = setter.__get__(slot)
        body.append(f"    _set_{name}(self, {name})")
    if hasattr(cls, "__post_init__"):
        body.append("    self.__post_init__()")
    source = f"def __init__(self, {', '.join(signature)}):\n" + "\n".join(body or ["    pass"])
    exec(source, namespace)  # the source is built above from the class's own fields
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"  # type: ignore[attr-defined]
    setattr(cls, "__init__", init)  # noqa: B010 - mypy refuses a method assigned by name
    return cls
