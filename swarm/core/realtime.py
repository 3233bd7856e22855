"""A vessel node's real-time tick source: its own clock, at the formation's rate.

Between ticks the loop sleeps to the next tick, or to the moment a leader would go stale, or until
a presence change, whichever comes first: no polling, so an idle node costs nothing between ticks,
and a silent leader is noticed within a few milliseconds of its bound, not a whole period later.
A loop that has fallen more than a period behind starts again from now rather than catching up in
a burst. The other tick source is the lockstep world's (`swarm.core.lockstep`).
"""

from __future__ import annotations

import threading
from typing import Any


def run_realtime(node: Any, stop: threading.Event, max_ticks: int | None = None) -> None:
    """Tick `node` (a `swarm.core.node.NodeCore`) until `stop` is set (or `max_ticks`), then shut it down."""
    next_time = node.clock()
    count = 0
    try:
        while not stop.is_set() and (max_ticks is None or count < max_ticks):
            node.tick()
            node.hardware.advance(node.period)
            count += 1
            next_time += node.period
            delay = next_time - node.clock()
            if delay < -node.period:
                next_time = node.clock()
            while delay > 0.0 and not stop.is_set():
                node.alive_changed.wait(max(0.0, min(delay, node.stale_deadline() - node.clock())))
                node.alive_changed.clear()
                node.watch()
                delay = next_time - node.clock()
    finally:
        node.shutdown()
