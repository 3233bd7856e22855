"""What the simulation's commands do, once `sim_harness.commands` has parsed their arguments:
`swarm sim run` on either engine, `sim sweep`, `sim trial`, `swarm report`, and the processes a
many-process run starts (`sim world`, `sim hil-bridge`). Each imports what it needs when it runs.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from vessel.errors import InputError


def _print_summary(name: str, duration: float, split: tuple[float, float], metrics: dict[str, Any]) -> None:
    """The run's speed over its simulated part (as its progress said it), the start-up apart."""
    startup, flight = split
    speed = duration / flight if flight > 0.0 else float("inf")
    print(f"{name}: {duration:g} s simulated in {flight:.2f} s ({speed:.{1 if speed < 10 else 0}f}x real time), "
          f"after {startup:.1f} s of start-up")

    fmt = _fmt
    for vid, m in metrics.items():
        print(f"  {vid}: rms {fmt(m['rms_error_m'])} m, max {fmt(m['max_error_m'])} m, "
              f"end {fmt(m['error_end_m'])} m, converged {fmt(m['converged_s'])} s, "
              f"saturated {100 * m['saturated_fraction']:.1f} %, heading {m['heading_final_deg']:.1f} deg, "
              f"lateral drift {fmt(m['lateral_drift_m'])} m, sliding alerts {m['sliding_violations']}")


def _fmt(x: Any) -> str:
    return "-" if x is None else (f"{x:.3f}" if isinstance(x, float) else str(x))


def settings_from_args(args: argparse.Namespace) -> tuple[Any, Any]:
    from sim_harness.scenarios import load_scenario, scenario_settings

    scenario = load_scenario(args.scenario)
    settings = scenario_settings(
        scenario, seed=args.seed, duration=args.duration, disturbance_n=args.disturbance_n,
        disturbance_from_deg=args.disturbance_from_deg, plant=args.plant, no_noise=args.no_noise,
        controller=getattr(args, "controller", "smc"), no_observer=getattr(args, "no_observer", False))
    return scenario, settings


def run_sweep(args: argparse.Namespace) -> int:
    from sim_harness.scenarios import load_scenario
    from sim_harness.sweep import SweepSpec, execute, parse_forces, plan, progress_display
    from sim_harness.sweep_report import settings_of, summary, summary_table, write_json, write_polar

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, not {args.workers}")
    spec = SweepSpec(args.directions, parse_forces(args.forces), args.seeds, args.plant, args.duration)
    scenario = load_scenario(args.formation)
    jobs = plan(scenario, spec)
    out = Path(args.out or f"runs/sweep-{scenario.name}")
    out.mkdir(parents=True, exist_ok=True)
    duration = jobs[0].settings.duration_s
    if not args.json:
        print(f"sweeping {scenario.name}: {len(jobs)} runs of {duration:g} s on "
              f"{args.dask or f'{args.workers or os.cpu_count() or 1} local workers'} ...", file=sys.stderr)
    start = time.perf_counter()
    with progress_display(len(jobs), not args.json) as progress:
        runs = execute(jobs, args.workers, args.dask, progress)
    wall = time.perf_counter() - start
    result = summary(runs, spec.forces_n)
    write_json(out / "sweep.json", {
        "settings": settings_of(scenario, spec, duration),
        "execution": {"executor": "dask" if args.dask else "local", "address": args.dask,
                      "workers": None if args.dask else args.workers or os.cpu_count(), "wall_s": wall,
                      "runs_per_s": len(runs) / wall if wall > 0 else None},
        "summary": result, "runs": runs})
    write_polar(out / "sweep-polar.png", runs, spec.forces_n,
                f"{scenario.name}: worst follower rms error [m] by disturbance direction (from)",
                spec.criteria.rms_m)
    if args.json:
        print(json.dumps({"formation": scenario.name, "out": str(out), "wall_s": wall, **result}, indent=2))
        return 0
    print(f"{scenario.name}: {result['passed']}/{result['runs']} runs pass in {wall:.1f} s "
          f"(plant {spec.plant}, {duration:g} s each)")
    print(summary_table(result))
    print(f"wrote {out / 'sweep.json'} and {out / 'sweep-polar.png'}")
    return 0


def run_encounters(args: argparse.Namespace) -> int:
    from sim_harness.encounters import cases, evaluate_encounter, plan
    from sim_harness.encounters_report import failures, summary, table, write_figure
    from sim_harness.scenarios import load_scenario, scenario_settings
    from sim_harness.sweep import execute, parse_forces, progress_display
    from sim_harness.sweep_report import write_json

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, not {args.workers}")
    speeds = parse_forces(args.speeds.replace(" ", ""), "--speeds", "closing speeds in m/s such as 0.5,1,2")
    scenario = load_scenario(args.formation)
    f = scenario.formation
    jobs = plan(f, scenario_settings(scenario, plant=args.plant), cases(args.bearings, speeds, args.aims,
                                                                       not args.no_compare))
    out = Path(args.out or f"runs/encounters-{scenario.name}")
    out.mkdir(parents=True, exist_ok=True)
    if not args.json:
        print(f"encounters of {scenario.name}: {len(jobs)} runs on "
              f"{args.dask or f'{args.workers or os.cpu_count() or 1} local workers'} ...", file=sys.stderr)
    start = time.perf_counter()
    with progress_display(len(jobs), not args.json, "encounters") as progress:
        runs = execute(jobs, args.workers, args.dask, progress, evaluate_encounter)
    wall = time.perf_counter() - start
    separation = f.checks.min_separation_m
    result = summary(runs, separation)
    write_json(out / "encounters.json", {
        "formation": scenario.name, "min_separation_m": separation, "plant": args.plant, "wall_s": wall,
        "summary": result, "runs": runs})
    write_figure(out / "encounters.png", runs, separation, f"{scenario.name}: closest approach to a contact")
    failed = failures(runs, separation)
    if args.json:
        print(json.dumps({"formation": scenario.name, "out": str(out), "wall_s": wall, **result}, indent=2))
        return 0 if not failed else 1
    ruled = result.get("with_rule", {})
    print(f"{scenario.name}: {ruled.get('passed', 0)}/{ruled.get('runs', 0)} runs with the rule pass in {wall:.1f} s; "
          f"turned to starboard {ruled.get('turned_starboard')}, stood on {ruled.get('stood_on')}, "
          f"re-formed {ruled.get('reformed')}")
    for label, part in result.items():
        print(f"  {label.replace('_', ' ')}: {part['encounters']} encounters, {part['near_misses']} near misses, "
              f"{part['collisions']} collisions, least closest approach {part['least_cpa_m']:.2f} m")
    print("least closest approach [m], with the rule / without:")
    print(table(runs))
    for line in failed:
        print(f"  fails: {line}")
    print(f"wrote {out / 'encounters.json'} and {out / 'encounters.png'}")
    return 0 if not failed else 1


def run_trial_command(args: argparse.Namespace) -> int:
    from formation_config.files import write_atomically
    from sim_harness.trial import run_trial
    from vessel.analysis.trial_plan import load_plan
    from vessel.model.params import load_params, paper_boat
    from vessel.userfile import read_user_file

    hull = load_params(args.params) if args.params else paper_boat()
    plan = load_plan(args.plan, round(hull.max_rps * 60.0, 6), round(math.degrees(hull.rudder_limit_rad), 9))
    text = read_user_file(Path(args.plan))
    ticks = 0

    def write(tmp: Path) -> None:
        nonlocal ticks
        ticks = run_trial(plan, text, hull, tmp, seed=args.seed, noise=not args.no_noise)

    write_atomically(args.output, write)
    print(f"{plan.name}: {len(plan.legs)} legs, {plan.duration_s:g} s at {plan.rate_hz:g} Hz on '{hull.name}' "
          f"({ticks} ticks) -> {args.output}")
    return 0


def run_report(args: argparse.Namespace) -> int:
    from sim_harness.metrics import run_metrics
    from sim_harness.progress import RunProgress
    from sim_harness.report import finite, write_run
    from sim_harness.ticks import load_run

    path = Path(args.run)
    recording = path / "run.mcap" if path.is_dir() else path
    size_mb = (recording.stat().st_size if recording.is_file() else 0) / 1e6
    with RunProgress(f"reading {path.name}", size_mb, enabled=not args.json, unit="MB") as progress:
        got = load_run(path, lambda done, total: progress.update(done / 1e6))
    metrics = run_metrics(got.result)
    out = Path(args.output)
    ticks = {vid: s["t"] for vid, s in got.result.series.items()}
    first = next(iter(ticks.values()), None)
    coverage = (f"{first.size} ticks, t = {first[0]:.2f}-{first[-1]:.2f} s" if first is not None and first.size
                else "no complete tick")
    summary = {"source": args.run, "computed_from": got.source, "clock": got.clock, "coverage": coverage,
               "notes": got.notes, "followers": metrics}
    write_run(got.result, summary, out, plots=True)
    if args.json:
        print(json.dumps(finite({**summary, "out": str(out)}), indent=2))
        return 0
    rows = [[vid, _fmt(m["rms_error_m"]), _fmt(m["max_error_m"]), _fmt(m["error_end_m"]), _fmt(m["converged_s"]),
             f"{100 * m['saturated_fraction']:.1f}", _fmt(m["heading_final_deg"]), _fmt(m["lateral_drift_m"]),
             str(m["sliding_violations"]), _fmt(m["min_separation_m"])] for vid, m in metrics.items()]
    from formation_config.text import table

    print(f"report of {args.run} -> {out}")
    print(f"computed from {got.source}; {coverage}")
    for note in got.notes or ["nothing cut: every tick of the recording is complete"]:
        print(f"  {note}")
    print(table(["vessel", "rms [m]", "max [m]", "end [m]", "converged [s]", "saturated [%]", "heading [deg]",
                 "lateral drift [m]", "sliding alerts", "min separation [m]"], rows))
    return 0


def _pids(text: str) -> dict[str, int]:
    out = {}
    for item in filter(None, text.split(",")):
        name, _, pid = item.partition("=")
        if not pid.isdigit():
            raise InputError(f"--pids wants ID=PID pairs, not {item!r}")
        out[name] = int(pid)
    return out


def run_world(args: argparse.Namespace) -> int:
    from sim_harness.world import LockstepWorld, WorldProcess
    from sim_harness.world_realtime import RealtimeWorld
    from swarm.runtime.processes import serve
    from swarm.runtime.session import options_from_args

    scenario, settings = settings_from_args(args)
    wait_for = tuple(x for x in args.wait_for.split(",") if x)

    def world(session: Any) -> WorldProcess:
        common = (scenario, settings, Path(args.out), args.timeout, wait_for, _pids(args.pids))
        if args.clock == "realtime":
            return RealtimeWorld(session, *common, speed_up=args.speed_up, epoch_wall=args.epoch)
        return LockstepWorld(session, *common)

    return serve(options_from_args(args), world)


def _forwarded(args: argparse.Namespace) -> list[str]:
    out = []
    for flag, value in (("--seed", args.seed), ("--duration", args.duration),
                        ("--disturbance-n", args.disturbance_n),
                        ("--disturbance-from-deg", args.disturbance_from_deg), ("--plant", args.plant)):
        if value is not None:
            out += [flag, str(value)]
    if args.no_noise:
        out.append("--no-noise")
    return out


def run_hil_bridge(args: argparse.Namespace) -> int:
    from sim_harness.hil import run_bridge

    return run_bridge(args)


def _with_boat(args: argparse.Namespace, scenario: Any, settings: Any) -> tuple[Any, Any]:
    """--params: every vessel on that file; --hull: every plant that true hull (`RunSettings.hull`)."""
    from dataclasses import replace

    from sim_harness.scenarios import with_params
    from vessel.model.params import load_params

    if args.params:
        scenario = with_params(scenario, load_params(args.params), args.params)
    if args.hull and args.plant:
        raise InputError("give --plant or --hull, not both: --hull is the true hull itself")
    if args.hull:
        settings = replace(settings, hull=load_params(args.hull), perturbation="nominal")
    return scenario, settings


def run_command(args: argparse.Namespace) -> int:
    """`swarm sim run`: the scenario on the engine asked for, its metrics printed (or as JSON)."""
    from sim_harness.engine import run
    from sim_harness.metrics import run_metrics
    from sim_harness.progress import RunProgress

    scenario, settings = settings_from_args(args)
    env, duration = settings.environment, settings.duration_s
    if (args.params or args.hull) and args.engine != "processes":
        scenario, settings = _with_boat(args, scenario, settings)
    elif args.params or args.hull:
        raise InputError("--params and --hull are for the in-process engine; for --engine processes name the "
                         "parameter file in the formation (its params key)")
    if (args.link or args.age_from) and args.engine != "processes":
        raise InputError("--link and --age-from need --engine processes")
    if args.hil and args.engine != "processes":
        raise InputError("--hil needs --engine processes --clock realtime")
    if args.site and args.engine != "processes":
        raise InputError("--site is for --engine processes: the in-process engine opens no link")
    if args.engine == "processes":
        return _run_on_processes(args, scenario, settings)
    if not args.json:
        print(f"simulating {scenario.name}: {len(scenario.formation.vessels)} vessels, {duration:g} s, "
              f"{env.disturbance_n:g} N from {env.from_deg:g} deg, "
              f"plant {f'hull {args.hull}' if args.hull else settings.perturbation}, "
              f"seed {settings.seed} ...", file=sys.stderr)
    start = time.perf_counter()
    with RunProgress(scenario.name, duration, enabled=not args.json) as progress:
        result = run(scenario.formation, settings, progress.update)
    wall = time.perf_counter() - start
    split = progress.split()
    metrics = run_metrics(result)
    report: dict[str, Any] = {
        "scenario": scenario.name, "engine": args.engine, "controller": args.controller,
        "seed": settings.seed, "duration_s": duration, "disturbance_n": env.disturbance_n,
        "disturbance_from_deg": env.from_deg, "plant": f"hull {args.hull}" if args.hull else settings.perturbation,
        "wall_s": wall, "startup_s": split[0],
        "real_time_factor": duration / split[1] if split[1] > 0 else None, "followers": metrics,
    }
    if args.out:
        paths = Path(args.out)
        from sim_harness.report import write_run  # matplotlib only when writing figures

        write_run(result, report, paths)
        report["out"] = str(paths)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    _print_summary(scenario.name, duration, split, metrics)
    if args.out:
        print(f"wrote time series, metrics.json and figures to {args.out}")
    return 0


def _run_on_processes(args: argparse.Namespace, scenario: Any, settings: Any) -> int:
    """`swarm sim run --engine processes`: the run through the launcher (sim_harness.launcher), then
    the CSV, metrics and figures of the world's series, and the recording's place."""
    from sim_harness.launcher import run_processes
    from sim_harness.progress import RunProgress

    if args.controller != "smc" or args.no_observer:
        raise InputError("--engine processes runs the vessels' own controllers: no --controller pid "
                         "or --no-observer")
    duration = settings.duration_s
    out = Path(args.out or f"runs/{scenario.name}-{args.clock}")
    start = time.perf_counter()
    hil = tuple(x.strip() for x in args.hil.split(",") if x.strip())
    with RunProgress(f"{scenario.name} ({args.clock})", duration, enabled=not args.json) as progress:
        world = run_processes(args.scenario, out, args.clock, _forwarded(args), quiet=args.json, hil=hil,
                              hil_io=args.hil_io, site=args.site, progress=progress.update, links=args.link,
                              vessel_args=["--age-from", args.age_from] if args.age_from else [])
    wall = time.perf_counter() - start
    split = progress.split()
    summary = {"scenario": scenario.name, "engine": "processes", "clock": args.clock,
               "seed": settings.seed, "duration_s": duration, "wall_s": wall, "startup_s": split[0],
               "real_time_factor": duration / split[1] if split[1] > 0 else None, "followers": world["followers"],
               "world": {k: v for k, v in world.items() if k != "followers"},
               "out": str(out), "recording": str(out / "run.mcap")}
    from sim_harness.report import write_run  # matplotlib only when writing figures
    from sim_harness.ticks import world_series

    write_run(world_series(out / "series.npz", scenario.formation), summary, out)  # CSV, metrics, figures
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_summary(scenario.name, duration, split, world["followers"])
        print(f"recording {out / 'run.mcap'}; time series, metrics.json and figures in {out}")
    return 0
