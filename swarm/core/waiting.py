"""What a vessel node waits for, said where its operator reads (stderr of `swarm vessel run`).

A node that has started but cannot fly says so: one line when it starts waiting, naming what is
missing (its leaders' states, navigation, the servo card, a router or peer on the network, the
operator's `start`), the same every `EVERY_S` while anything is, and one line once nothing is. A
node that flies says nothing. The lines are made here from what the node knows; the process
decides where they go.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

EVERY_S = 5.0  # how often a node still waiting says so again [s]


def missing(started: bool, leaders: Sequence[tuple[str, bool, bool]], navigation: str | None,
            card: str | None, links: int | None) -> list[str]:
    """What keeps a node from flying: the operator's start; leaders (id, ever heard, stale) not
    fresh; navigation's or the card's problem (None: fine); no router or peer (`links` 0; None:
    unknown)."""
    out = []
    if links == 0:
        out.append("a router or peer on the network (no link yet)")
    silent = [x for x, heard, _ in leaders if not heard]
    stale = [x for x, heard, is_stale in leaders if heard and is_stale]
    if silent:
        out.append(f"the states of {', '.join(silent)} (none yet)")
    if stale:
        out.append(f"fresh states of {', '.join(stale)} (stale)")
    if navigation is not None:
        out.append(f"navigation ({navigation})")
    if card is not None:
        out.append(f"the {card}" if card.startswith("autopilot ") else f"the servo card ({card})")  # (--io mavlink)
    if not started:
        out.append("the operator's start ('swarm cmd start')")
    return out


def node_misses(node: Any) -> list[str]:
    """What a `swarm.core.node.NodeCore` misses now (`missing`, from its stack, book, hardware and bus)."""
    health = node.hardware.health()
    return missing(node.controller.state.running, [(x.id, x.state is not None, x.stale) for x in node.book.active],
                   "no fix yet" if node.fix_missing else None,
                   None if health.actuators_ok else (health.problem or "not answering"), node.bus.links())


class Waiting:
    """The lines of a node that waits: `look(now, what)` with what it misses now (see the module
    docstring); `say` takes each line."""

    def __init__(self, vessel_id: str, say: Callable[[str], None], every_s: float = EVERY_S) -> None:
        self.vessel_id, self.say, self.every_s = vessel_id, say, every_s
        self._said_at: float | None = None
        self._last: list[str] = []

    def look(self, now: float, what: list[str]) -> None:
        if not what:
            if self._last:
                self.say(f"{self.vessel_id}: has what it waited for")
            self._last, self._said_at = [], None
            return
        if what != self._last or self._said_at is None or now - self._said_at >= self.every_s:
            self.say(f"{self.vessel_id}: waiting for {'; '.join(what)}")
            self._last, self._said_at = what, now
