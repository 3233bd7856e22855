"""One thread that does, one at a time, what a transport's thread hands it.

A transport callback must return at once, so work that takes longer (checking an announced
formation, answering an apply request) is queued here and done in turn on a thread of its own,
started at the first offer. The queue is bounded: past `kept` items, the oldest is pushed out
(`drop="oldest"`: the newest announcements matter) or the new one refused (`drop="newest"`: a request
already waiting keeps its place); `offer` returns the item not kept, for the caller to tell.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from typing import Generic, Literal, TypeVar

T = TypeVar("T")


class Worker(Generic[T]):
    """`do` applied to each item offered, in order, on the worker's thread (see the module docstring)."""

    def __init__(self, name: str, do: Callable[[T], None], kept: int,
                 drop: Literal["oldest", "newest"] = "oldest") -> None:
        self.name = name
        self.do = do
        self.kept = kept
        self.drop = drop
        self.closed = False
        self._waiting: deque[T] = deque()
        self._lock = threading.Lock()
        self._idle = threading.Condition(self._lock)
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._busy = False

    def offer(self, item: T) -> T | None:
        """From any thread: `item` queued; the item not kept (pushed out, or this one), else None."""
        with self._lock:
            out: T | None = None
            if len(self._waiting) >= self.kept:
                if self.drop == "newest":
                    return item
                out = self._waiting.popleft()
            self._waiting.append(item)
            if self._thread is None and not self.closed:
                self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
                self._thread.start()
        self._wake.set()
        return out

    def wait_idle(self, timeout_s: float) -> bool:
        """Block until nothing waits and nothing is being done (for tests and benches), at most `timeout_s`."""
        with self._idle:
            return self._idle.wait_for(lambda: not self._waiting and not self._busy, timeout_s)

    def close(self) -> None:
        """The thread ends after the item it is doing; what still waits is not done."""
        self.closed = True
        self._wake.set()

    def _run(self) -> None:
        while not self.closed:
            self._wake.wait(1.0)
            with self._lock:
                if not self._waiting:
                    self._wake.clear()
                    continue
                item = self._waiting.popleft()
                self._busy = True
            try:
                self.do(item)
            finally:
                with self._lock:
                    self._busy = False
                    self._idle.notify_all()
