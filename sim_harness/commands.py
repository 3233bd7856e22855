"""`swarm sim run`: simulate a scenario and report the paper's metrics; `swarm sim sweep`: its pass
rate over disturbance directions, forces and seeds (sim_harness.sweep).

    swarm sim run SCENARIO --engine inprocess [--controller smc|pid] [--seed N] [--duration S]
                  [--disturbance-n F --disturbance-from-deg D] [--plant worst|random|nominal]
                  [--no-noise] [--no-observer] [--out DIR] [--json]
    swarm sim sweep FORMATION [--directions 8] [--forces 0,3,6,9] [--seeds N] [--plant worst|random]
                  [--duration S] [--out DIR] [--workers N] [--dask ADDRESS] [--json]

SCENARIO is a built-in (paper-straight, paper-circle, paper-zigzag), a scenario file or a formation
file. The plant is the worst corner of Table 2 unless --plant says otherwise; sensor noise is on.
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

from swarm.commands.analyze import _finite
from vessel.errors import InputError


def _print_summary(name: str, duration: float, wall: float, metrics: dict[str, Any]) -> None:
    speed = duration / wall
    print(f"{name}: {duration:g} s simulated in {wall:.2f} s ({speed:.{1 if speed < 10 else 0}f}x real time)")

    fmt = _fmt
    for vid, m in metrics.items():
        print(f"  {vid}: rms {fmt(m['rms_error_m'])} m, max {fmt(m['max_error_m'])} m, "
              f"end {fmt(m['error_end_m'])} m, converged {fmt(m['converged_s'])} s, "
              f"saturated {100 * m['saturated_fraction']:.1f} %, heading {m['heading_final_deg']:.1f} deg, "
              f"lateral drift {fmt(m['lateral_drift_m'])} m, sliding alerts {m['sliding_violations']}")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    sim = sub.add_parser("sim", help="simulate formations", description=__doc__,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    cmds = sim.add_subparsers(dest="sim_command", metavar="COMMAND", required=True)
    r = cmds.add_parser("run", help="run a scenario and print its metrics")
    r.add_argument("scenario", help=f"a built-in ({', '.join(BUILT_IN_NAMES)}), a scenario or a formation file")
    r.add_argument("--engine", choices=("inprocess", "processes"), default="inprocess",
                   help="inprocess: every hull and controller in one loop (the reference); "
                   "processes: a process per vessel and leader over Zenoh, and a world process")
    r.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep",
                   help="processes: lockstep (deterministic, equal to inprocess) or realtime")
    r.add_argument("--controller", choices=("smc", "pid"), default="smc",
                   help="smc: course keeping, then sliding-mode formation control; pid: course keeping only")
    r.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    r.add_argument("--duration", type=_finite, help="simulated seconds (default: the scenario's)")
    r.add_argument("--disturbance-n", type=_finite, help="steady disturbance force [N]")
    r.add_argument("--disturbance-from-deg", type=_finite, help="where it comes from [deg], 270 = West")
    r.add_argument("--plant", choices=("worst", "random", "nominal"), help="hull parameters (Table 2)")
    r.add_argument("--params", metavar="FILE",
                   help="every vessel's parameter file (model, gains; e.g. from 'swarm identify'), in place of the "
                   "formation's params")
    r.add_argument("--hull", metavar="FILE",
                   help="the true hull every vessel flies (a parameter file), in place of --plant's draw")
    r.add_argument("--no-noise", action="store_true", help="perfect navigation")
    r.add_argument("--no-observer", action="store_true",
                   help="w_hat = 0, the paper's law without the disturbance observer")
    r.add_argument("--out", metavar="DIR", help="write time series, metrics and figures here")
    r.add_argument("--json", action="store_true", help="print the metrics as JSON")
    r.add_argument("--hil", metavar="IDS", default="",
                   help="processes, realtime: run these vessels (comma-separated) through the servo-card "
                   "emulator and NMEA over UDP with --io field, the rest with --io world")
    r.add_argument("--site", metavar="DIR",
                   help="processes: every process with its identity, mutual TLS and access rules from this site "
                   "('swarm site init --simulation')")
    r.add_argument("--link", action="append", default=[], metavar="[ID:]SPEC",
                   help="processes, realtime: put every virtual leader (or the leader or vessel ID) behind a link "
                   "emulator, e.g. \"delay=100ms,jitter=50ms,loss=20%%\" or \"L1:cut=20s+5s\" "
                   "(keys delay, jitter, loss, rate, queue, rto, cut, over=udp|tcp; see sim_harness.linkemu)")
    r.add_argument("--age-from", choices=("sender", "arrival"),
                   help="processes: how the vessels age leader states (default sender; arrival is uncompensated)")
    r.set_defaults(handler=run_command)

    sw = cmds.add_parser("sweep", help="a formation's pass rate over disturbance directions, forces and seeds")
    sw.add_argument("formation", help=f"a built-in ({', '.join(BUILT_IN_NAMES)}), a scenario or a formation file")
    sw.add_argument("--directions", type=int, default=8, help="directions evenly spaced over 360 deg (default 8)")
    sw.add_argument("--forces", default="0,3,6,9", help="disturbance forces [N], comma-separated (default 0,3,6,9)")
    sw.add_argument("--seeds", type=int, default=1, help="seeds 1..N of each point (default 1)")
    sw.add_argument("--plant", choices=("worst", "random"), default="worst", help="hull parameters (Table 2)")
    sw.add_argument("--duration", type=_finite, help="simulated seconds per run (default: the scenario's)")
    sw.add_argument("--out", metavar="DIR", help="where sweep.json and sweep-polar.png go (default runs/sweep-NAME)")
    sw.add_argument("--workers", type=int, help="local worker processes (default: the CPU count)")
    sw.add_argument("--dask", metavar="ADDRESS", help="run on this Dask scheduler instead (tcp://host:port)")
    sw.add_argument("--json", action="store_true", help="print the summary as JSON, no progress")
    sw.set_defaults(handler=run_sweep)

    tr = cmds.add_parser("trial", help="an open-loop trial plan against a known hull, recorded as on the water")
    tr.add_argument("plan", help="trial plan file (TOML)")
    tr.add_argument("--params", metavar="FILE", help="the hull's true parameters (default: the paper's boat)")
    tr.add_argument("-o", "--output", required=True, metavar="FILE", help="the recording to write (.mcap)")
    tr.add_argument("--seed", type=int, default=1, help="sensor-noise seed (default 1)")
    tr.add_argument("--no-noise", action="store_true", help="perfect navigation")
    tr.set_defaults(handler=run_trial_command)

    rep = sub.add_parser("report", help="figures and metrics of a recorded run", description=(
        "The CSV, metrics and figures of a run folder (from the world's series.npz) or of an MCAP recording "
        "alone. Messages are paired by their tick (lockstep) or sender time (real time), never by log time; "
        "a lockstep simulation's recording holds the world's true states, so its report equals the run's own "
        "metrics. A recording cut short or interrupted is reported up to its last complete tick, with a line "
        "saying what was left out."))
    rep.add_argument("run", help="a run folder (swarm sim run --out) or an .mcap recording")
    rep.add_argument("-o", "--output", required=True, metavar="DIR", help="where the CSV, metrics.json and figures go")
    rep.add_argument("--json", action="store_true", help="print the metrics and notes as JSON, no progress")
    rep.set_defaults(handler=run_report)

    w = cmds.add_parser("world", help="the world process of a many-process run (started by 'sim run')")
    w.add_argument("scenario")
    w.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    w.add_argument("--seed", type=int)
    w.add_argument("--duration", type=_finite)
    w.add_argument("--disturbance-n", type=_finite)
    w.add_argument("--disturbance-from-deg", type=_finite)
    w.add_argument("--plant", choices=("worst", "random", "nominal"))
    w.add_argument("--no-noise", action="store_true")
    w.add_argument("--out", required=True, metavar="DIR")
    w.add_argument("--wait-for", default="", help="comma-separated ids to wait for before tick 0")
    w.add_argument("--timeout", type=_finite, default=10.0, help="lockstep: seconds to wait for a tick")
    w.add_argument("--speed-up", type=_finite, default=1.0, help="realtime: run this many times faster")
    w.add_argument("--epoch", type=_finite, help="realtime: wall-clock time of t = 0 (the leaders')")
    w.add_argument("--pids", default="",
                   help="ID=PID,... of the vessel processes and link emulators (ID-link): kill, cut, heal events")
    from swarm.runtime.session import add_zenoh_arguments

    add_zenoh_arguments(w)
    w.set_defaults(handler=run_world)

    b = cmds.add_parser("hil-bridge", help="one boat through the servo-card emulator and NMEA (started by 'sim run')")
    b.add_argument("--formation", required=True, metavar="FILE")
    b.add_argument("--id", required=True)
    b.add_argument("--hw", required=True, metavar="FILE", help="the node's hardware file (card.port: the pty link)")
    b.add_argument("--nmea-to", required=True, metavar="HOST:PORT", help="where the node listens for NMEA")
    add_zenoh_arguments(b)
    b.set_defaults(handler=run_hil_bridge)


BUILT_IN_NAMES = ("paper-straight", "paper-circle", "paper-zigzag")  # sim_harness.scenarios.BUILT_INS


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


def _fmt(x: Any) -> str:
    return "-" if x is None else (f"{x:.3f}" if isinstance(x, float) else str(x))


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
    from sim_harness.engine import run
    from sim_harness.launcher import run_processes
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
        if args.controller != "smc" or args.no_observer:
            raise InputError("--engine processes runs the vessels' own controllers: no --controller pid "
                             "or --no-observer")
        out = Path(args.out or f"runs/{scenario.name}-{args.clock}")
        start = time.perf_counter()
        hil = tuple(x.strip() for x in args.hil.split(",") if x.strip())
        with RunProgress(f"{scenario.name} ({args.clock})", duration, enabled=not args.json) as progress:
            world = run_processes(args.scenario, out, args.clock, _forwarded(args), quiet=args.json, hil=hil,
                                  site=args.site, progress=progress.update, links=args.link,
                                  vessel_args=["--age-from", args.age_from] if args.age_from else [])
        wall = time.perf_counter() - start
        summary = {"scenario": scenario.name, "engine": "processes", "clock": args.clock,
                   "seed": settings.seed, "duration_s": duration, "wall_s": wall,
                   "real_time_factor": duration / wall, "followers": world["followers"],
                   "world": {k: v for k, v in world.items() if k != "followers"},
                   "out": str(out), "recording": str(out / "run.mcap")}
        from sim_harness.report import write_run  # matplotlib only when writing figures
        from sim_harness.ticks import world_series

        write_run(world_series(out / "series.npz", scenario.formation), summary, out)  # CSV, metrics, figures
        if args.json:
            print(json.dumps(summary, indent=2))
        else:
            _print_summary(scenario.name, duration, wall, world["followers"])
            print(f"recording {out / 'run.mcap'}; time series, metrics.json and figures in {out}")
        return 0
    if not args.json:
        print(f"simulating {scenario.name}: {len(scenario.formation.vessels)} vessels, {duration:g} s, "
              f"{env.disturbance_n:g} N from {env.from_deg:g} deg, "
              f"plant {f'hull {args.hull}' if args.hull else settings.perturbation}, "
              f"seed {settings.seed} ...", file=sys.stderr)
    start = time.perf_counter()
    with RunProgress(scenario.name, duration, enabled=not args.json) as progress:
        result = run(scenario.formation, settings, progress.update)
    wall = time.perf_counter() - start
    metrics = run_metrics(result)
    report: dict[str, Any] = {
        "scenario": scenario.name, "engine": args.engine, "controller": args.controller,
        "seed": settings.seed, "duration_s": duration, "disturbance_n": env.disturbance_n,
        "disturbance_from_deg": env.from_deg, "plant": f"hull {args.hull}" if args.hull else settings.perturbation,
        "wall_s": wall, "real_time_factor": duration / wall if wall > 0 else None,
        "followers": metrics,
    }
    if args.out:
        paths = Path(args.out)
        from sim_harness.report import write_run  # matplotlib only when writing figures

        write_run(result, report, paths)
        report["out"] = str(paths)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    _print_summary(scenario.name, duration, wall, metrics)
    if args.out:
        print(f"wrote time series, metrics.json and figures to {args.out}")
    return 0
