"""`swarm identify RECORDING... --mass KG -o boat-params.toml [--json]`: a boat's parameters from its
open-loop trial recordings (vessel.analysis.calibration), written as a vessel parameter file with the
uncertainty the sliding-mode gains use.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from vessel.errors import InputError


def _report(cal: Any, out: Path) -> dict[str, Any]:
    from vessel.analysis.identification import NAMES

    idd = cal.identified
    return {
        "out": str(out), "samples": idd.samples, "accelerations": cal.accelerations, "condition": idd.condition,
        "noise_std": cal.noise_std,
        "parameters": {n: {"value": x, "eq15_bound": b15, "std": sd, "bound": b, "relative_bound": rel,
                           "capped": n in cal.capped}
                       for n, x, b15, sd, b, rel in zip(NAMES, idd.estimate, idd.eq15_bound, idd.std, idd.bound,
                                                         idd.relative_bound, strict=True)},
        "warnings": [w.sentence() for w in cal.warnings],
        "validation": [{"recording": i, "leg": f.leg, "duration_s": f.duration_s, "fit_u_pct": f.fit_u,
                        "fit_v_pct": f.fit_v, "fit_r_pct": f.fit_r, "fit_track_pct": f.fit_track,
                        "track_error_m": f.track_error_m} for i, f in cal.validation],
    }


def run_identify(args: argparse.Namespace) -> int:
    from formation_config.files import write_text_atomically
    from swarm.observe.trial_log import read_trial
    from vessel.analysis.calibration import calibrate
    from vessel.model.params import load_params
    from vessel.model.params_text import format_params

    recordings = [read_trial(Path(p)) for p in args.recordings]
    base = load_params(args.params) if args.params else recordings[0].params
    if args.accelerations == "navigation" and any(r.record.accelerations is None for r in recordings):
        raise InputError("--accelerations navigation: a recording has no measured accelerations "
                         "(its navigation derives them); use --accelerations smooth")
    cal = calibrate([(str(r.path), r.record) for r in recordings], base, args.mass,
                    use_navigation_accelerations=args.accelerations != "smooth", window_s=args.window_s,
                    name=args.name or Path(args.output).stem)
    notes = [f"Identified by 'swarm identify' from {', '.join(Path(p).name for p in args.recordings)}",
             f"(m11 = the boat's mass, {args.mass:g} kg; accelerations from the {cal.accelerations}).",
             "Uncertainty: eq 15's bound plus three standard deviations, as a fraction of the value."]
    notes += [f"Capped at 0.99: {', '.join(cal.capped)} (the trials hardly identify it)."] if cal.capped else []
    write_text_atomically(args.output, format_params(cal.params, notes))
    report = _report(cal, Path(args.output))
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"identified from {report['samples']} samples (accelerations from the {cal.accelerations}, "
          f"condition {report['condition']:.0f}):")
    for name, p in report["parameters"].items():
        rel = "capped at 99 %" if p["capped"] else f"{100 * p['relative_bound']:.1f} %"
        print(f"  {name:19s} {p['value']:10.4g}  +- {rel:>14s}  (eq 15 {p['eq15_bound']:.3g}, "
              f"std {p['std']:.3g})")
    for w in report["warnings"]:
        print(f"warning: {w}", file=sys.stderr)
    for v in report["validation"]:
        print(f"  held-out leg {v['leg']} of recording {v['recording']}: fit u {_pct(v['fit_u_pct'])} %, "
              f"v {_pct(v['fit_v_pct'])} %, r {_pct(v['fit_r_pct'])} %, track {_pct(v['fit_track_pct'])} % "
              f"(rms {v['track_error_m']:.3f} m)")
    print(f"wrote {args.output}")
    return 0


def _pct(fit: float) -> str:
    """A fit in whole per cent ("-" where the measured signal is constant); no "-0"."""
    return "-" if math.isnan(fit) else str(round(fit))


def _positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, not {text}")
    return value


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("identify", help="a boat's parameters from open-loop trial recordings", description=__doc__)
    p.add_argument("recordings", nargs="+", metavar="RECORDING", help="trial recordings (.mcap)")
    p.add_argument("--mass", type=_positive, required=True, help="the boat's mass m11 [kg], weighed")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="the parameter file to write")
    p.add_argument("--params", metavar="FILE",
                   help="geometry, limits and measurement bounds (default: those the first recording names)")
    p.add_argument("--accelerations", choices=("auto", "navigation", "smooth"), default="auto",
                   help="auto: the navigation's where it measures them, else a Savitzky-Golay derivative")
    p.add_argument("--window-s", type=_positive, default=0.5, help="smoothing window [s] (default 0.5)")
    p.add_argument("--name", help="the name written in the file (default: the file's stem)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(handler=run_identify)
