"""`swarm hw trial --hw boat.toml PLAN -o trial.mcap`: an open-loop trial on the water
(`swarm.roles.trial_runner`), on the servo card and navigation input of the hardware file."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from vessel.errors import InputError

# The actuators' response as the recording states it for identification (measure them at the dock:
# the time constant of the motor speed and the rudder's slew rate); the defaults are typical of the
# paper's boat's servo and speed controller.
MOTOR_LAG_S = 0.15
RUDDER_RATE_DEG_S = 90.0


def run_hw_trial(args: argparse.Namespace) -> int:
    from swarm.commands.hw_common import hardware as _hardware
    from swarm.commands.hw_common import origin as _origin
    from swarm.commands.hw_common import params as _params
    from swarm.commands.hw_common import until_signal as _until_signal
    from swarm.roles.field import FieldHardware
    from swarm.roles.trial_runner import TrialRunner
    from vessel.analysis.trial_plan import load_plan

    if not (math.isfinite(args.motor_lag_s) and args.motor_lag_s >= 0.0):
        raise InputError(f"--motor-lag-s must be a number of seconds >= 0, not {args.motor_lag_s:g}")
    if not (math.isfinite(args.rudder_rate_deg_s) and args.rudder_rate_deg_s > 0.0):
        raise InputError(f"--rudder-rate-deg-s must be a positive number, not {args.rudder_rate_deg_s:g}")
    hw = _hardware(args)
    params = _params(args)
    plan_path = Path(args.plan)
    plan = load_plan(plan_path, max_rpm=params.max_rps * 60.0, rudder_limit_deg=math.degrees(params.rudder_limit_rad))
    out = Path(args.out)
    if not out.parent.is_dir():
        raise InputError(f"the folder of -o '{out}' does not exist")
    field = FieldHardware(hw, params, _origin(args.origin, hw))
    try:
        field.start()
    except OSError as exc:
        raise InputError(str(exc)) from exc
    accelerations = "measured" if hw.nav.source == "ins-udp" else "derived"
    try:
        runner = TrialRunner(plan, plan_path.read_text(encoding="utf-8"), field, params, out,
                             accelerations=accelerations, nav_timeout_s=args.nav_timeout_s,
                             motor_lag_s=args.motor_lag_s, rudder_rate_rad_s=math.radians(args.rudder_rate_deg_s))
        print(f"trial '{plan.name}': {len(plan.legs)} legs, {plan.duration_s:.0f} s; Ctrl-C stops with neutral",
              flush=True)
        with _until_signal() as stop:
            outcome = runner.run(stop)
    finally:
        field.close()
    print(f"trial {outcome.ended} after {outcome.ticks / plan.rate_hz:.1f} s: {outcome.reason}; recording {out}",
          file=sys.stderr if outcome.ended == "fault" else sys.stdout)
    return 1 if outcome.ended == "fault" else 0


def register(hsub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = hsub.add_parser("trial", help="fly an open-loop trial plan on the boat and record it")
    p.add_argument("plan", metavar="PLAN", help="trial plan file (TOML)")
    p.add_argument("-o", "--out", required=True, metavar="FILE", help="the recording to write (MCAP)")
    p.add_argument("--hw", metavar="FILE", help="hardware file (default: the paper's boat)")
    p.add_argument("--params", metavar="FILE", help="vessel parameter file (limits; default: the paper's boat)")
    p.add_argument("--origin", metavar="LAT,LON[,ALT]", help="origin of the local frame (default: the hardware file's)")
    p.add_argument("--nav-timeout-s", type=float, default=1.0, help="no fix this long is a fault (default 1)")
    p.add_argument("--motor-lag-s", type=float, default=MOTOR_LAG_S,
                   help=f"time constant of the motor speed, recorded for identification (default {MOTOR_LAG_S})")
    p.add_argument("--rudder-rate-deg-s", type=float, default=RUDDER_RATE_DEG_S,
                   help=f"slew rate of the rudder servo, recorded for identification (default {RUDDER_RATE_DEG_S:g})")
    p.set_defaults(handler=run_hw_trial)
