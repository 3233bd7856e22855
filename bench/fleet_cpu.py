"""CPU and memory of a benchmark's child processes, from /proc (the lockstep benches' sampler)."""

from __future__ import annotations

import os
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path


def swarm_role(args: str) -> str | None:
    """The role of a `python -m swarm ...` child ("vessel:F1", "record", "sim", ...), else None."""
    if " -m swarm " not in args:
        return None
    words = args.split()
    role = words[words.index("swarm") + 1]
    return role + (":" + words[words.index("--id") + 1] if "--id" in words else "")


def children() -> list[tuple[int, str]]:
    out = subprocess.run(["ps", "-ww", "-o", "pid=,args=", "--ppid", str(os.getpid())], capture_output=True,
                         text=True).stdout
    return [(int(line.split(None, 1)[0]), line.split(None, 1)[1]) for line in out.splitlines() if line.strip()]


def cpu_s(pid: int) -> float:
    """User plus system CPU seconds of a process (0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


class CpuSampler:
    """Samples the CPU time of every child that `role` names (the run's processes) every 0.5 s;
    `busiest_cores` is the highest fleet-wide CPU rate over one second while the world's loop runs
    (cores in use). `world` is the role of the process whose loop is the run."""

    def __init__(self, role: Callable[[str], str | None] = swarm_role, world: str = "sim") -> None:
        self.role, self.world = role, world
        self.samples: list[tuple[float, dict[int, float]]] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

        self.names: dict[int, str] = {}  # pid -> role ("vessel:F1", "record", "sim", ...)
        self.vessel_rss: dict[int, float] = {}  # pid -> the most resident memory seen [MB]

    def _run(self) -> None:
        while not self.stop.wait(0.5):
            kids = [(pid, role) for pid, role in ((p, self.role(a)) for p, a in children()) if role is not None]
            self.names.update(kids)
            self.samples.append((time.monotonic(), {pid: cpu_s(pid) for pid, _ in kids}))
            for pid, name in self.names.items():
                if name.startswith("vessel:"):
                    self.vessel_rss[pid] = max(self.vessel_rss.get(pid, 0.0), rss_mb(pid))

    def per_tick_ms(self, ticks: int, loop_wall_s: float) -> dict[str, float]:
        """CPU milliseconds a tick of each process (and "total"), over the middle 70 % of the world's
        loop (the world is the last to end; start-up and shut-down left out)."""
        world = [p for p, n in self.names.items() if n == self.world]
        seen = [(t, d) for t, d in self.samples if world and world[0] in d]
        if len(seen) < 3 or loop_wall_s <= 0.0:
            return {}
        end = seen[-1][0]
        a = min(seen, key=lambda x: abs(x[0] - (end - 0.8 * loop_wall_s)))
        b = min(seen, key=lambda x: abs(x[0] - (end - 0.1 * loop_wall_s)))
        n = ticks * (b[0] - a[0]) / loop_wall_s
        if n <= 0:
            return {}
        out = {self.names.get(p, str(p)): 1e3 * (b[1][p] - a[1][p]) / n for p in b[1] if p in a[1]}
        out = dict(sorted(out.items(), key=lambda x: -x[1]))
        return {"total": sum(out.values()), **out}

    def __enter__(self) -> CpuSampler:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(timeout=5)

    def busiest_cores(self) -> float | None:
        rates = []
        for (t0, a), (t1, b) in zip(self.samples, self.samples[2:], strict=False):
            rates.append(sum(b[p] - a[p] for p in a if p in b) / (t1 - t0))
        return max(rates) if rates else None


def rss_mb(pid: int) -> float:
    """Resident memory of a process [MB] (NaN once it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


