"""Progress of a long run on stderr: simulated time, speed-up against the wall clock, time left
(or, for a recording being read, megabytes read).

On a terminal a live bar (rich); otherwise (a pipe, a log file, CI) a plain line at every tenth of
the run, and only once the run has taken more than a second; nothing when disabled (`--json`).
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import IO, Any


def describe(done: float, total: float, speed: float | None, unit: str = "s") -> str:
    """'36.0 of 120 s simulated, 6.2x real time, about 14 s left' for a run (`unit` "s": `speed` is
    simulated seconds per wall second), '12.0 of 85 MB read, 40.1 MB/s, about 2 s left' for a file
    (`unit` "MB"); no speed or time left while `speed` is None."""
    head = f"{done:.1f} of {total:g} s simulated" if unit == "s" else f"{done:.1f} of {total:.1f} {unit} read"
    if speed is None or speed <= 0.0:
        return head
    rate = f"{speed:.1f}x real time" if unit == "s" else f"{speed:.1f} {unit}/s"
    return f"{head}, {rate}, about {max(0.0, total - done) / speed:.0f} s left"


class RunProgress:
    """`update(simulated_s)` as a run goes (or bytes read, in `unit` "MB"); a context manager that
    closes the bar."""

    def __init__(self, name: str, total_s: float, enabled: bool = True, stream: IO[str] | None = None,
                 clock: Any = time.monotonic, unit: str = "s") -> None:
        self.unit = unit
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
        self.first_at: float | None = None  # when the first simulated time came (the start-up before it)

    def split(self, now: float | None = None) -> tuple[float, float]:
        """(start-up, flight) [s of wall clock]: before the first simulated time came, and since."""
        now = self.clock() if now is None else now
        first = now if self.first_at is None else self.first_at
        return first - self.started, now - first

    def __enter__(self) -> RunProgress:
        self.started = self.clock()
        if self.enabled and self.stream.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn

            self._bar = Progress(TextColumn(self.name), BarColumn(), TextColumn("{task.fields[line]}"),
                                 console=Console(file=self.stream), transient=False)
            self._bar.start()
            self._task = self._bar.add_task(self.name, total=self.total_s,
                                            line=describe(0.0, self.total_s, None, self.unit))
        return self

    def speed(self, now: float, simulated_s: float) -> float | None:
        """Simulated seconds per wall second since the first update (start-up not counted)."""
        if self._origin is None:
            self._origin = (now, simulated_s)
        wall, done = now - self._origin[0], simulated_s - self._origin[1]
        return done / wall if wall > 0.0 and done > 0.0 else None

    def update(self, simulated_s: float) -> None:
        self.simulated_s = simulated_s
        now = self.clock()
        if self.first_at is None:
            self.first_at = now
        if not self.enabled:
            return
        speed = self.speed(now, simulated_s)
        if self._bar is not None:
            if now - self._last_draw >= 0.1 or simulated_s >= self.total_s:
                self._last_draw = now
                self._bar.update(self._task, completed=min(simulated_s, self.total_s),
                                 line=describe(simulated_s, self.total_s, speed, self.unit))
            return
        tenth = int(10 * simulated_s / self.total_s) if self.total_s > 0 else 10
        if tenth >= self._next_tenth:
            self._next_tenth = tenth + 1
            if now - self.started > 1.0:
                line = describe(simulated_s, self.total_s, speed, self.unit)
                print(f"{self.name}: {line}", file=self.stream, flush=True)

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
