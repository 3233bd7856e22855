"""Announced versions checked off the control tick (real time).

An announcement carries a whole formation file: decoding it, parsing it and running every check
on it (`formation_config.checks`, the separation check over the horizon) takes milliseconds for a
fleet and, before the file format had a limit, 15 s and 2 GB for a forged file of 613 vessels, all
inside the tick. So a real-time node hands each announcement to a thread of its own: the transport
keeps the newest `KEPT` (older ones are dropped, and told), the checker decodes and judges them in
turn (`swarm.core.relation.LiveRelation.judge`), and the tick adopts the verdicts (`adopt`). The
work is bounded by the file's size (the codec's 64 KiB) and its vessel count (the format's
`MAX_VESSELS`), and the check's memory by its chunked separation test; a verdict that took longer
than `BUDGET_S` is refused all the same, since a version checked that late may have missed the
switch time it was meant for. A lockstep node checks in the tick instead, so that every run of a
simulation is the same.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace

from swarm.core.relation import Judged, LiveRelation
from swarm.core.worker import Worker
from swarm.wire import codec

KEPT = 4  # announcements waiting for the checker at most (the newest kept)
BUDGET_S = 2.0  # a verdict that took longer than this is a refusal [s]


class Checker:
    """The checker of one node (see the module docstring): a `swarm.core.worker.Worker` of its own."""

    def __init__(self, relation: LiveRelation, dropped: Callable[[str], None] = lambda reason: None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.relation = relation
        self.dropped = dropped  # told why of each announcement not judged (undecodable, or pushed out)
        self.clock = clock
        self._done: list[Judged] = []
        self._lock = threading.Lock()
        self._worker: Worker[bytes] = Worker("announcements", self._check, KEPT, drop="oldest")

    def offer(self, payload: bytes) -> None:
        """From the transport's thread: queued for the checker (the oldest pushed out past KEPT)."""
        if self._worker.offer(payload) is not None:
            self.dropped(f"more than {KEPT} announcements waiting to be checked: the oldest dropped")

    def take(self) -> list[Judged]:
        """The verdicts reached since the last take (the tick adopts them)."""
        with self._lock:
            done, self._done = self._done, []
        return done

    def wait_idle(self, timeout_s: float) -> bool:
        """Block until nothing waits and nothing is being judged (for tests and benches), at most `timeout_s`."""
        return self._worker.wait_idle(timeout_s)

    def close(self) -> None:
        self._worker.close()

    def _check(self, payload: bytes) -> None:
        judged = self._judge(payload)
        if judged is not None:
            with self._lock:
                self._done.append(judged)

    def _judge(self, payload: bytes) -> Judged | None:
        started = self.clock()
        try:
            msg = codec.decode(payload, "F")
        except codec.WireError as exc:
            self.relation.rejected += 1
            self.dropped(str(exc))
            return None
        assert isinstance(msg, codec.FormationMessage)
        judged = self.relation.judge(msg)
        took = self.clock() - started
        if judged is not None and judged.new is not None and took > BUDGET_S:
            judged = replace(judged, new=None, problem=f"announced version {msg.version} refused: its checks took "
                                                       f"{took:.1f} s, over the budget of {BUDGET_S:g} s")
        return judged
