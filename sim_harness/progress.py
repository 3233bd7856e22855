"""Progress of a long run on stderr: simulated time, speed-up against the wall clock, time left.

On a terminal a live bar (rich); otherwise (a pipe, a log file, CI) a plain line at every tenth of
the run, and only once the run has taken more than a second; nothing when disabled (`--json`).
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import IO, Any


def describe(simulated_s: float, total_s: float, speed: float | None) -> str:
    """'36.0 of 120 s simulated, 6.2x real time, about 14 s left' (`speed`: simulated seconds per
    wall second; None before it is known)."""
    if speed is None or speed <= 0.0:
        return f"{simulated_s:.1f} of {total_s:g} s simulated"
    left = max(0.0, total_s - simulated_s) / speed
    return f"{simulated_s:.1f} of {total_s:g} s simulated, {speed:.1f}x real time, about {left:.0f} s left"


class RunProgress:
    """`update(simulated_s)` as a run goes; a context manager that closes the bar."""

    def __init__(self, name: str, total_s: float, enabled: bool = True, stream: IO[str] | None = None,
                 clock: Any = time.monotonic) -> None:
        self.name = name
        self.total_s = total_s
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.clock = clock
        self.started = clock()
        self.simulated_s = 0.0
        self._next_tenth = 1
        self._bar: Any = None
        self._task: Any = None
        self._last_draw = -1.0
        self._origin: tuple[float, float] | None = None

    def __enter__(self) -> RunProgress:
        self.started = self.clock()
        if self.enabled and self.stream.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn

            self._bar = Progress(TextColumn(self.name), BarColumn(), TextColumn("{task.fields[line]}"),
                                 console=Console(file=self.stream), transient=False)
            self._bar.start()
            self._task = self._bar.add_task(self.name, total=self.total_s, line=describe(0.0, self.total_s, None))
        return self

    def speed(self, now: float, simulated_s: float) -> float | None:
        """Simulated seconds per wall second since the first update (start-up not counted)."""
        if self._origin is None:
            self._origin = (now, simulated_s)
        wall, done = now - self._origin[0], simulated_s - self._origin[1]
        return done / wall if wall > 0.0 and done > 0.0 else None

    def update(self, simulated_s: float) -> None:
        self.simulated_s = simulated_s
        if not self.enabled:
            return
        now = self.clock()
        speed = self.speed(now, simulated_s)
        if self._bar is not None:
            if now - self._last_draw >= 0.1 or simulated_s >= self.total_s:
                self._last_draw = now
                self._bar.update(self._task, completed=min(simulated_s, self.total_s),
                                 line=describe(simulated_s, self.total_s, speed))
            return
        tenth = int(10 * simulated_s / self.total_s) if self.total_s > 0 else 10
        if tenth >= self._next_tenth:
            self._next_tenth = tenth + 1
            if now - self.started > 1.0:
                print(f"{self.name}: {describe(simulated_s, self.total_s, speed)}", file=self.stream, flush=True)

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
