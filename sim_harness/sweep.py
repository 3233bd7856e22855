"""`swarm sim sweep`: how robust a formation is over disturbance directions, forces and seeds.

The grid: `directions` directions evenly spaced over 360 deg (0 = from the North, clockwise), each
force of `forces_n` as the steady disturbance with its gusts and waves (the environment `swarm sim
run --disturbance-n F --disturbance-from-deg D` builds, through `scenarios.scenario_settings`), and
seeds 1..`seeds` (the plant drawn by `plant`, sensor noise as the scenario has it: on unless a
scenario file turns it off). A force of 0 runs once per seed, with no direction: nothing then
depends on it. Each run is the in-process engine followed by `sim_harness.metrics`, a pure function
of its job, so the same grid gives the same table wherever it runs: on a local process pool
("spawn") or on a Dask cluster, which takes the same function and the same jobs.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any

from formation_config.model import Formation
from sim_harness.engine import RunSettings, run
from sim_harness.metrics import run_metrics
from sim_harness.scenarios import Scenario, scenario_settings
from vessel.errors import InputError, SwarmError

DASK_CONNECT_TIMEOUT_S = 10.0
FOLLOWER_KEYS = ("rms_error_m", "max_error_m", "converged_s", "saturated_fraction", "min_separation_m",
                 "wrong_side_s", "zero_thrust_formation_s", "shape_error_rms_m", "shape_error_max_m",
                 "rejoin_longest_s")


@dataclass(frozen=True, slots=True)
class PassCriteria:
    """What every follower of a run must hold for the run to pass (the minimum separation is the
    formation's own `checks.min_separation_m`)."""

    rms_m: float = 0.10
    max_m: float = 0.30
    shape_max_m: float = 0.30
    converged_s: float = 90.0
    wrong_side_s: float = 0.0
    saturated_fraction: float = 0.05
    zero_thrust_s: float = 2.0
    rejoin_s: float = 60.0  # the longest a follower may stay in rejoin at a time [s]


@dataclass(frozen=True, slots=True)
class GridPoint:
    """One run of the grid: force [N], where it comes from [deg] (None with no force) and the seed."""

    force_n: float
    direction_deg: float | None
    seed: int


@dataclass(frozen=True, slots=True)
class SweepSpec:
    directions: int = 8
    forces_n: tuple[float, ...] = (0.0, 3.0, 6.0, 9.0)
    seeds: int = 1
    plant: str = "worst"
    duration_s: float | None = None  # None: the scenario's
    criteria: PassCriteria = PassCriteria()


@dataclass(frozen=True, slots=True)
class Job:
    """Everything one run needs; `evaluate(job)` depends on nothing else."""

    index: int
    point: GridPoint
    formation: Formation
    settings: RunSettings
    min_separation_m: float
    criteria: PassCriteria


def parse_forces(text: str, flag: str = "--forces", what: str = "forces in N such as 0,3,6") -> tuple[float, ...]:
    """'0,3,6' -> (0.0, 3.0, 6.0); each a finite number >= 0 (forces [N], or what `flag` is for),
    duplicates dropped."""
    out: list[float] = []
    for item in text.split(","):
        try:
            value = float(item)
        except ValueError:
            raise InputError(f"{flag} wants comma-separated {what}, not {text!r}") from None
        if not math.isfinite(value) or value < 0.0:
            raise InputError(f"{flag} must be finite and not negative, not {item.strip()!r}")
        if value not in out:
            out.append(value)
    return tuple(out)


def grid(directions: int, forces_n: Sequence[float], seeds: int) -> list[GridPoint]:
    """The runs of a sweep, force by force, then direction, then seed; force 0 once per seed."""
    if directions < 1:
        raise InputError(f"--directions must be at least 1, not {directions}")
    if seeds < 1:
        raise InputError(f"--seeds must be at least 1, not {seeds}")
    if not forces_n:
        raise InputError("--forces names no force")
    if any(not math.isfinite(f) or f < 0.0 for f in forces_n):
        raise InputError(f"--forces must be finite and not negative, not {list(forces_n)}")
    points: list[GridPoint] = []
    for force in forces_n:
        angles: list[float | None] = [None] if force == 0.0 else [k * 360.0 / directions for k in range(directions)]
        for angle in angles:
            points.extend(GridPoint(float(force), angle, seed) for seed in range(1, seeds + 1))
    return points


def plan(scenario: Scenario, spec: SweepSpec) -> list[Job]:
    """The jobs of a sweep of `scenario`, each with the RunSettings `swarm sim run` would build."""
    if spec.plant not in ("worst", "random"):
        raise InputError(f"--plant must be worst or random, not {spec.plant!r}")
    jobs = []
    for k, point in enumerate(grid(spec.directions, spec.forces_n, spec.seeds)):
        settings = scenario_settings(scenario, seed=point.seed, duration=spec.duration_s,
                                     disturbance_n=point.force_n, disturbance_from_deg=point.direction_deg,
                                     plant=spec.plant)
        jobs.append(Job(k, point, scenario.formation, settings, scenario.formation.checks.min_separation_m,
                        spec.criteria))
    return jobs


def failures(followers: dict[str, dict[str, Any]], c: PassCriteria, min_separation_m: float) -> list[dict[str, Any]]:
    """Each check a follower fails: vessel, check, its value and the limit (empty: the run passes)."""
    out: list[dict[str, Any]] = []

    def check(vid: str, name: str, value: Any, limit: float, at_least: bool = False) -> None:
        ok = value is not None and (value >= limit if at_least else value <= limit)
        if not ok:
            out.append({"vessel": vid, "check": name, "value": value, "limit": limit})

    for vid, m in followers.items():
        check(vid, "rms_error_m", m["rms_error_m"], c.rms_m)
        check(vid, "max_error_m", m["max_error_m"], c.max_m)
        check(vid, "shape_error_max_m", m["shape_error_max_m"], c.shape_max_m)
        check(vid, "converged_s", m["converged_s"], c.converged_s)
        if m["wrong_side_s"] is not None:
            check(vid, "wrong_side_s", m["wrong_side_s"], c.wrong_side_s)
        if m["min_separation_m"] is not None:
            check(vid, "min_separation_m", m["min_separation_m"], min_separation_m, at_least=True)
        check(vid, "saturated_fraction", m["saturated_fraction"], c.saturated_fraction)
        check(vid, "zero_thrust_formation_s", m["zero_thrust_formation_s"], c.zero_thrust_s)
        check(vid, "rejoin_longest_s", m["rejoin_longest_s"], c.rejoin_s)
    return out


def _json_number(x: Any) -> Any:
    return None if isinstance(x, float) and not math.isfinite(x) else x


def evaluate(job: Job) -> dict[str, Any]:
    """Run one grid point in the in-process engine and judge it (the function the workers run)."""
    row: dict[str, Any] = {"direction_deg": job.point.direction_deg, "force_n": job.point.force_n,
                           "seed": job.point.seed}
    try:
        result = run(job.formation, job.settings)
    except SwarmError as exc:  # the engine gave up on this point: the run fails, the sweep goes on
        return {**row, "pass": False, "error": str(exc), "failures": [], "followers": {}}
    metrics = run_metrics(result)
    followers = {vid: {key: _json_number(m[key]) for key in FOLLOWER_KEYS} for vid, m in metrics.items()}
    failed = failures(followers, job.criteria, job.min_separation_m)
    return {**row, "pass": not failed, "failures": failed, "followers": followers}


Progress = Callable[[int], None]


Work = Callable[[Any], dict[str, Any]]  # a module-level function of one job: what the workers run


def _local(jobs: Sequence[Any], workers: int, progress: Progress, work: Work) -> list[dict[str, Any]]:
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    pool = ProcessPoolExecutor(max_workers=max(1, min(workers, len(jobs))), mp_context=get_context("spawn"))
    try:
        futures = {pool.submit(work, job): k for k, job in enumerate(jobs)}
        for done, future in enumerate(as_completed(futures), start=1):
            results[futures[future]] = future.result()
            progress(done)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return [r for r in results if r is not None]


def _dask(jobs: Sequence[Any], address: str, progress: Progress, work: Work) -> list[dict[str, Any]]:
    from distributed import Client
    from distributed import as_completed as dask_completed
    from distributed.comm.addressing import get_address_host_port

    try:
        get_address_host_port(address)  # a malformed address, before a client exists to be torn down
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT_S, set_as_default=False)  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    with client:
        futures = client.map(work, list(jobs), pure=False)
        index = {future.key: k for k, future in enumerate(futures)}
        for done, future in enumerate(dask_completed(futures, loop=client.loop), start=1):  # type: ignore[no-untyped-call]
            results[index[future.key]] = future.result()
            progress(done)
    return [r for r in results if r is not None]


def execute(jobs: Sequence[Any], workers: int | None = None, dask_address: str | None = None,
            progress: Progress | None = None, work: Work = evaluate) -> list[dict[str, Any]]:
    """Every job's `work` row (a sweep's `evaluate` unless told), in the jobs' order: on a local
    "spawn" process pool of `workers` (default: the CPU count) or on the Dask cluster at `dask_address`."""
    report = progress or (lambda done: None)
    if not jobs:
        return []
    if dask_address:
        return _dask(jobs, dask_address, report, work)
    count = (os.cpu_count() or 1) if workers is None else workers
    if count < 1:
        raise InputError(f"--workers must be at least 1, not {count}")
    return _local(jobs, count, report, work)


@contextmanager
def progress_display(total: int, enabled: bool, name: str = "sweep") -> Iterator[Progress]:
    """Runs done, runs total and time left on stderr: a bar on a terminal, a plain line every tenth
    of the runs otherwise, nothing if not `enabled`."""
    if not enabled:
        yield lambda done: None
        return
    if sys.stderr.isatty():
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn
        from rich.progress import Progress as Bar

        with Bar(TextColumn(name), BarColumn(), MofNCompleteColumn(), TextColumn("runs, left"),
                 TimeRemainingColumn(), console=Console(file=sys.stderr)) as bar:
            task = bar.add_task(name, total=total)
            yield lambda done: bar.update(task, completed=done)
        return
    start = time.monotonic()
    step = max(1, total // 10)

    def line(done: int) -> None:
        if done % step == 0 or done == total:
            left = (time.monotonic() - start) * (total - done) / done
            print(f"{name}: {done}/{total} runs, about {left:.0f} s left", file=sys.stderr, flush=True)

    yield line
