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
from collections import deque
from collections.abc import Callable
from dataclasses import replace

from swarm.core.relation import Judged, LiveRelation
from swarm.wire import codec

KEPT = 4  # announcements waiting for the checker at most (the newest kept)
BUDGET_S = 2.0  # a verdict that took longer than this is a refusal [s]


class Checker:
    """The checker's thread of one node (see the module docstring), started at the first offer."""

    def __init__(self, relation: LiveRelation, dropped: Callable[[str], None] = lambda reason: None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.relation = relation
        self.dropped = dropped  # told why of each announcement not judged (undecodable, or pushed out)
        self.clock = clock
        self.closed = False
        self._waiting: deque[bytes] = deque()
        self._done: list[Judged] = []
        self._lock = threading.Lock()
        self._idle = threading.Condition(self._lock)
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._busy = False

    def offer(self, payload: bytes) -> None:
        """From the transport's thread: queued for the checker (the oldest pushed out past KEPT)."""
        with self._lock:
            if len(self._waiting) >= KEPT:
                self._waiting.popleft()
                self.dropped(f"more than {KEPT} announcements waiting to be checked: the oldest dropped")
            self._waiting.append(payload)
            if self._thread is None and not self.closed:
                self._thread = threading.Thread(target=self._run, name="announcements", daemon=True)
                self._thread.start()
        self._wake.set()

    def take(self) -> list[Judged]:
        """The verdicts reached since the last take (the tick adopts them)."""
        with self._lock:
            done, self._done = self._done, []
        return done

    def wait_idle(self, timeout_s: float) -> bool:
        """Block until nothing waits and nothing is being judged (for tests and benches), at most `timeout_s`."""
        with self._idle:
            return self._idle.wait_for(lambda: not self._waiting and not self._busy, timeout_s)

    def close(self) -> None:
        self.closed = True
        self._wake.set()

    def _run(self) -> None:
        while not self.closed:
            self._wake.wait(1.0)
            with self._lock:
                if not self._waiting:
                    self._wake.clear()
                    continue
                payload = self._waiting.popleft()
                self._busy = True
            judged = None
            try:
                judged = self._judge(payload)
            finally:
                with self._lock:
                    if judged is not None:
                        self._done.append(judged)
                    self._busy = False
                    self._idle.notify_all()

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
