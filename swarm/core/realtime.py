"""A vessel node's real-time tick source: its own clock, at the formation's rate.

Between ticks the loop sleeps to the next tick, or to the moment a leader would go stale, or until
a presence change, whichever comes first: no polling, so an idle node costs nothing between ticks,
and a silent leader is noticed within a few milliseconds of its bound, not a whole period later.
A loop that has fallen more than a period behind starts again from now rather than catching up in
a burst. The other tick source is the lockstep world's (`swarm.core.lockstep`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from swarm.core.waiting import node_misses


def paced(tick: Callable[[], None], period: float, stop: threading.Event, rest: Callable[[float], None],
          clock: Callable[[], float] = time.monotonic, max_ticks: int | None = None) -> None:
    """Call `tick` once a `period` on `clock` until `stop` is set (or `max_ticks`); between ticks
    `rest(next_time)` waits until the next is due (or less, or not at all once `stop` is set). A loop
    more than a period behind starts again from now rather than catching up in a burst. The pace
    of every real-time process: a vessel node's, a virtual leader's."""
    next_time = clock()
    count = 0
    while not stop.is_set() and (max_ticks is None or count < max_ticks):
        tick()
        count += 1
        next_time += period
        if next_time - clock() < -period:
            next_time = clock()
        rest(next_time)


def run_realtime(node: Any, stop: threading.Event, max_ticks: int | None = None) -> None:
    """Tick `node` (a `swarm.core.node.NodeCore`) until `stop` is set (or `max_ticks`), then shut it down."""

    every = max(1, round(1.0 / node.period))  # what it waits for is looked at once a second
    ticks = iter(range(1 << 62))

    def tick() -> None:
        node.tick()
        node.hardware.advance(node.period)
        if node.waiting is not None and next(ticks) % every == 0:
            node.waiting.look(node.clock(), node_misses(node))

    def rest(next_time: float) -> None:
        while (delay := next_time - node.clock()) > 0.0 and not stop.is_set():
            node.alive_changed.wait(max(0.0, min(delay, node.stale_deadline() - node.clock())))
            node.alive_changed.clear()
            node.watch()

    try:
        paced(tick, node.period, stop, rest, node.clock, max_ticks)
    finally:
        node.shutdown()
