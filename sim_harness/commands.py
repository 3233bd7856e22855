"""`swarm sim run`: simulate a scenario and report the paper's metrics; `swarm sim sweep`: its pass
rate over disturbance directions, forces and seeds (sim_harness.sweep).

    swarm sim run SCENARIO --engine inprocess [--controller smc|pid] [--seed N] [--duration S]
                  [--disturbance-n F --disturbance-from-deg D] [--plant worst|random|nominal]
                  [--no-noise] [--no-observer] [--out DIR] [--json]
    swarm sim sweep FORMATION [--directions 8] [--forces 0,3,6,9] [--seeds N] [--plant worst|random]
                  [--duration S] [--out DIR] [--workers N] [--dask ADDRESS] [--json]
    swarm sim encounters FORMATION [--bearings 8] [--speeds 0.5,1,2] [--aims 4] [--no-compare]
                  [--plant worst|random|nominal] [--out DIR] [--workers N] [--dask ADDRESS] [--json]

SCENARIO is a built-in (paper-straight, paper-circle, paper-zigzag), a scenario file or a formation
file. The plant is the worst corner of Table 2 unless --plant says otherwise; sensor noise is on.
"""

from __future__ import annotations

import argparse

from sim_harness.handlers import (
    run_command,
    run_encounters,
    run_hil_bridge,
    run_report,
    run_sweep,
    run_trial_command,
    run_world,
)
from swarm.commands.analyze import _finite
from swarm.runtime.session import add_zenoh_arguments

BUILT_IN_NAMES = ("paper-straight", "paper-circle", "paper-zigzag")  # sim_harness.scenarios.BUILT_INS


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """`swarm sim` and its commands, and `swarm report` (what each does: sim_harness.handlers)."""
    sim = sub.add_parser("sim", help="simulate formations", description=__doc__,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    cmds = sim.add_subparsers(dest="sim_command", metavar="COMMAND", required=True)
    _add_run(cmds)
    _add_sweep(cmds)
    _add_encounters(cmds)
    _add_trial(cmds)
    _add_report(sub)
    _add_world(cmds)
    _add_hil_bridge(cmds)


def _add_run(cmds: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """`swarm sim run`: a scenario on either engine, its metrics printed."""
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
    r.add_argument("--hil-io", choices=("ssc", "mavlink"), default="ssc",
                   help="--hil: ssc, the servo-card emulator and NMEA (the default); mavlink, the ArduPilot "
                   "autopilot emulator over MAVLink (the node runs --io mavlink)")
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


def _add_sweep(cmds: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """`swarm sim sweep`: a formation's pass rate over directions, forces and seeds."""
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


def _add_encounters(cmds: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """`swarm sim encounters`: a contact from every side, with the rules of the road and without."""
    en = cmds.add_parser("encounters", help="a contact met from every side, with the rules of the road and without "
                         "(sim_harness.encounters)")
    en.add_argument("formation", help=f"a built-in ({', '.join(BUILT_IN_NAMES)}), a scenario or a formation file")
    en.add_argument("--bearings", type=int, default=8, help="relative bearings evenly round the compass (default 8)")
    en.add_argument("--speeds", default="0.5,1,2", help="closing speeds [m/s], comma-separated (default 0.5,1,2)")
    en.add_argument("--aims", type=int, default=4, help="points of the formation aimed at: centre, ahead, astern, "
                    "starboard (default all 4)")
    en.add_argument("--no-compare", action="store_true", help="only the runs with the rule (not again without)")
    en.add_argument("--plant", choices=("worst", "random", "nominal"), default="worst", help="hull parameters")
    en.add_argument("--out", metavar="DIR", help="where encounters.json and encounters.png go "
                    "(default runs/encounters-NAME)")
    en.add_argument("--workers", type=int, help="local worker processes (default: the CPU count)")
    en.add_argument("--dask", metavar="ADDRESS", help="run on this Dask scheduler instead (tcp://host:port)")
    en.add_argument("--json", action="store_true", help="print the summary as JSON, no progress")
    en.set_defaults(handler=run_encounters)


def _add_trial(cmds: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """`swarm sim trial`: an open-loop trial plan against a known hull."""
    tr = cmds.add_parser("trial", help="an open-loop trial plan against a known hull, recorded as on the water")
    tr.add_argument("plan", help="trial plan file (TOML)")
    tr.add_argument("--params", metavar="FILE", help="the hull's true parameters (default: the paper's boat)")
    tr.add_argument("-o", "--output", required=True, metavar="FILE", help="the recording to write (.mcap)")
    tr.add_argument("--seed", type=int, default=1, help="sensor-noise seed (default 1)")
    tr.add_argument("--no-noise", action="store_true", help="perfect navigation")
    tr.set_defaults(handler=run_trial_command)


def _add_report(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """`swarm report`: the figures and metrics of a recorded run."""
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


def _add_world(cmds: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """`swarm sim world`: the world process of a many-process run."""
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
    add_zenoh_arguments(w)
    w.set_defaults(handler=run_world)


def _add_hil_bridge(cmds: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """`swarm sim hil-bridge`: one boat of a run through the card emulator and NMEA."""
    b = cmds.add_parser("hil-bridge", help="one boat through the servo-card emulator and NMEA (started by 'sim run')")
    b.add_argument("--formation", required=True, metavar="FILE")
    b.add_argument("--id", required=True)
    b.add_argument("--hw", required=True, metavar="FILE", help="the node's hardware file (card.port: the pty link)")
    b.add_argument("--nmea-to", metavar="HOST:PORT", help="--io ssc: where the node listens for NMEA")
    b.add_argument("--io", choices=("ssc", "mavlink"), default="ssc",
                   help="ssc: the servo card on a pty and NMEA (the default); mavlink: an ArduPilot autopilot "
                   "over MAVLink on loopback UDP, to the node's mavlink.endpoint")
    add_zenoh_arguments(b)
    b.set_defaults(handler=run_hil_bridge)
