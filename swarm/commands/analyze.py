"""`swarm analyze ...`: the paper's analyses for one boat, as tables or JSON.

    swarm analyze zero-dynamics   root classes and boundaries over kappa or speed (Figs. 5-6)
    swarm analyze heading-offset  equilibrium heading offset on a circle (eq 22-23, corrected)
    swarm analyze disturbance     lateral disturbance from a steady run (eq 50)
    swarm analyze singularity     singular control-point distance and its band (eq 48)
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from swarm.commands.output import dump_json, table
from vessel.analysis.disturbance import lateral_disturbance, singular_distance
from vessel.errors import InputError
from vessel.model.params import VesselParams, load_params, paper_boat


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, not {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, not {text!r}")
    return value


def _at_least_zero(text: str) -> float:
    value = _finite(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"must be at least 0, not {text}")
    return value


def _above_zero(text: str) -> float:
    value = _finite(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be greater than 0, not {text}")
    return value


def _not_zero(text: str) -> float:
    value = _finite(text)
    if value == 0.0:
        raise argparse.ArgumentTypeError("must not be 0: a straight path has no heading offset")
    return value


def _range(text: str) -> tuple[float, float]:
    """LO:HI with 0 <= LO < HI (both sweeps, speed and kappa = d/L, start at 0 at the lowest)."""
    try:
        lo_text, hi_text = text.split(":")
        lo, hi = float(lo_text), float(hi_text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be LO:HI (two numbers), not {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise argparse.ArgumentTypeError(f"must be finite LO < HI, not {text!r}")
    if lo < 0.0:
        raise argparse.ArgumentTypeError(f"must not start below 0, not {text!r}")
    return lo, hi


POINTS_RANGE = (2, 100_000)


def _points(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, not {text!r}") from None
    if not POINTS_RANGE[0] <= value <= POINTS_RANGE[1]:
        raise argparse.ArgumentTypeError(f"must lie in {POINTS_RANGE[0]}..{POINTS_RANGE[1]}, not {value}")
    return value


def _params(args: argparse.Namespace) -> VesselParams:
    return load_params(args.params) if args.params else paper_boat()


COEFFICIENT_SOURCES = ("model", "paper", "numeric")  # vessel.analysis.zero_dynamics.SOURCES, without scipy


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    analyze = sub.add_parser("analyze", help="the paper's analyses for one boat",
                             description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    which = analyze.add_subparsers(dest="analysis", metavar="ANALYSIS", required=True)

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--params", metavar="FILE",
                        help="vessel parameter TOML (default: the paper's boat, Table 1-2)")
    common.add_argument("--json", action="store_true", help="print JSON instead of tables")

    zero = which.add_parser(
        "zero-dynamics", parents=[common],
        help="classify the zero dynamics over kappa = d/L or over speed",
        description="Roots of the zero dynamics a p^2 + b p + c (eq 20) over a range of kappa at "
        "a fixed speed (Fig. 5: --speed 0.5 --kappa-range 0:20, the default) or over a range of "
        "speed at a fixed kappa (Fig. 6: --kappa 9.5 --speed-range 0:20). Boundaries between "
        "unstable, underdamped and overdamped roots are found by bisection.",
    )
    zero.add_argument("--coefficients", choices=COEFFICIENT_SOURCES, default="model",
                      help="model: derived from the hull model (default); paper: the printed "
                      "values, to reproduce Figs. 5-6; numeric: numeric linearisation")
    zero.add_argument("--speed", type=_at_least_zero, metavar="U", help="fixed speed [m/s] for a kappa sweep")
    zero.add_argument("--kappa-range", type=_range, metavar="LO:HI", help="kappa range to sweep, LO >= 0")
    zero.add_argument("--kappa", type=_at_least_zero, metavar="K", help="fixed kappa for a speed sweep")
    zero.add_argument("--speed-range", type=_range, metavar="LO:HI", help="speed range [m/s], LO >= 0")
    zero.add_argument("--points", type=_points, default=401, help="grid points, 2..100000 (default 401)")
    zero.add_argument("--plot", metavar="FILE.png", help="draw the root locus to this PNG")
    zero.set_defaults(handler=run_zero_dynamics)

    heading = which.add_parser(
        "heading-offset", parents=[common],
        help="equilibrium heading offset on a circle",
        description="Steady offset between heading and the control point's velocity on a circle "
        "of radius R (> 0 for a starboard turn): model-derived (eq 22-23 as corrected in "
        "docs/model.md), the nonlinear internal "
        "dynamics, and the paper's eq 23 as printed.",
    )
    heading.add_argument("--speed", type=_above_zero, default=0.5, metavar="U", help="speed [m/s], > 0")
    heading.add_argument("--kappa", type=_above_zero, default=9.5, metavar="K", help="kappa = d/L, > 0")
    heading.add_argument("--radius", type=_not_zero, default=6.75, metavar="R",
                         help="radius of the control point's circle [m], > 0 starboard")
    heading.set_defaults(handler=run_heading_offset)

    dist = which.add_parser(
        "disturbance", parents=[common],
        help="lateral disturbance from a steady run (eq 50)",
        description="w_v = d22 v - 2 rho D^4 K_t n|n| sin(alpha) from a steady run under course "
        "keeping (v' = 0, r = 0), as the paper estimates its disturbances (eq 50-53).",
    )
    dist.add_argument("--rpm", type=_at_least_zero, required=True, metavar="N",
                      help="propeller speed [rpm], 0 up to the boat's maximum")
    dist.add_argument("--rudder-deg", type=_finite, required=True, metavar="A",
                      help="propeller angle [deg], within the boat's servo range")
    dist.add_argument("--sway-mps", type=_finite, required=True, metavar="V", help="sway speed [m/s]")
    dist.set_defaults(handler=run_disturbance)

    sing = which.add_parser(
        "singularity", parents=[common],
        help="singular control-point distance (eq 48) and its band under Table 2",
        description="d = m33 / (L m22) where det b = 0 (eq 48), and the range it can take over the "
        "corners of the Table 2 uncertainty of m22 and m33.",
    )
    sing.set_defaults(handler=run_singularity)


def _emit(args: argparse.Namespace, report: dict[str, Any], title: str,
          rows: list[list[str]], footer: str = "") -> int:
    """Print `report` as JSON with --json, else a title and a two-column table."""
    if args.json:
        print(dump_json(report))
        return 0
    print(title)
    print(table(["quantity", "value"], rows))
    if footer:
        print(footer)
    return 0


def _complex(z: complex) -> list[float]:
    return [z.real, z.imag]


def _sweep_from_args(args: argparse.Namespace) -> Any:
    from vessel.analysis import zero_dynamics as zd  # scipy: only for this command

    params = _params(args)
    kappa_sweep = args.kappa_range is not None or args.speed is not None
    speed_sweep = args.speed_range is not None or args.kappa is not None
    if kappa_sweep and speed_sweep:
        raise InputError(
            "choose either --speed U --kappa-range LO:HI or --kappa K --speed-range LO:HI, not both"
        )
    if speed_sweep:
        lo, hi = args.speed_range or (0.0, 20.0)
        fixed = 9.5 if args.kappa is None else args.kappa
        return zd.sweep(args.coefficients, params, "speed", lo, hi, fixed, args.points)
    lo, hi = args.kappa_range or (0.0, 20.0)
    fixed = 0.5 if args.speed is None else args.speed
    return zd.sweep(args.coefficients, params, "kappa", lo, hi, fixed, args.points)


def zero_dynamics_report(result: Any, params_name: str) -> dict[str, Any]:
    """The JSON document of `swarm analyze zero-dynamics`."""
    from vessel.analysis import zero_dynamics as zd

    report: dict[str, Any] = {
        "sweep": result.variable,
        "coefficients": result.source,
        "label": zd.SOURCE_LABELS[result.source],
        "params": params_name,
        "fixed": {result.fixed_name: result.fixed_value},
        "range": [result.points[0].at, result.points[-1].at],
        "boundaries": [
            {"at": b.at, "from": b.from_class, "to": b.to_class, "kind": b.kind}
            for b in result.boundaries
        ],
        "singular_at": list(result.singular_at),
        "points": [
            {"at": p.at, "class": p.classification, "roots": [_complex(z) for z in p.roots]}
            for p in result.points
        ],
    }
    if result.source == "paper":
        report["note"] = "the printed coefficients are the paper's boat's; --params does not change them"
    return report


def _fmt_root(z: complex) -> str:
    if math.isinf(z.real) or math.isinf(z.imag):
        return "inf"
    if abs(z.imag) < 1e-12:
        return f"{z.real:.4f}"
    return f"{z.real:.4f}{z.imag:+.4f}j"


def run_zero_dynamics(args: argparse.Namespace) -> int:
    result = _sweep_from_args(args)
    params_name = args.params or "paper boat (Table 1)"
    report = zero_dynamics_report(result, params_name)
    if args.plot:
        from swarm.commands.plotting import plot_root_locus  # matplotlib only when a plot is asked for

        plot_root_locus(result, args.plot)
        report["plot"] = args.plot
    if args.json:
        print(dump_json(report))
        return 0
    name = "kappa" if result.variable == "kappa" else "speed [m/s]"
    fixed = (f"speed {result.fixed_value:g} m/s" if result.variable == "kappa"
             else f"kappa {result.fixed_value:g}")
    print(f"Zero dynamics over {name} {report['range'][0]:g}..{report['range'][1]:g} at {fixed}")
    print(f"coefficients: {report['label']}; parameters: {params_name}")
    if "note" in report:
        print(f"note: {report['note']}")
    print()
    rows = [[f"{b.at:.4f}", b.from_class, b.to_class, b.kind] for b in result.boundaries]
    print(table(["at", "from", "to", "kind"], rows) if rows else "no boundaries in this range")
    if result.singular_at:
        print("singular control point (a = 0) at " + ", ".join(f"{x:.4f}" for x in result.singular_at))
    print()
    step = max(1, (len(result.points) - 1) // 10)
    samples = result.points[::step]
    print(table([name, "root 1", "root 2", "class"],
                [[f"{p.at:g}", _fmt_root(p.roots[0]), _fmt_root(p.roots[1]), p.classification]
                 for p in samples]))
    if args.plot:
        print(f"\nroot locus written to {args.plot}")
    return 0


def run_heading_offset(args: argparse.Namespace) -> int:
    from vessel.analysis import zero_dynamics as zd

    params = _params(args)
    d = args.kappa * params.lever_arm_m
    model = zd.heading_offset_model(params, d, args.speed, args.radius)
    numeric = zd.heading_offset_numeric(params, d, args.speed, args.radius)
    paper = zd.heading_offset_paper(args.kappa, args.speed, args.radius)
    report = {
        "speed_mps": args.speed, "kappa": args.kappa, "radius_m": args.radius, "d_m": d,
        "model_deg": math.degrees(model), "numeric_deg": math.degrees(numeric),
        "paper_eq23_deg": math.degrees(paper),
    }
    return _emit(
        args, report,
        f"Equilibrium heading offset, u = {args.speed:g} m/s, kappa = {args.kappa:g} "
        f"(d = {d:.3f} m), radius {args.radius:g} m",
        [["model-derived (linearised, corrected)", f"{report['model_deg']:.2f} deg"],
         ["nonlinear internal dynamics", f"{report['numeric_deg']:.2f} deg"],
         ["paper eq 23 as printed", f"{report['paper_eq23_deg']:.2f} deg"]],
    )


def run_disturbance(args: argparse.Namespace) -> int:
    params = _params(args)
    # The files give these in rpm and degrees; converted to SI and back they may differ in the last bit.
    max_rpm, limit_deg = 60.0 * params.max_rps, math.degrees(params.rudder_limit_rad)
    if args.rpm > max_rpm * (1.0 + 1e-12):
        raise InputError(f"--rpm must lie in 0..{max_rpm:g}, the speed controller's range, not {args.rpm:g}")
    if abs(args.rudder_deg) > limit_deg * (1.0 + 1e-12):
        raise InputError(f"--rudder-deg must lie in -{limit_deg:g}..{limit_deg:g}, the servo's range, "
                         f"not {args.rudder_deg:g}")
    est = lateral_disturbance(args.rpm, math.radians(args.rudder_deg), args.sway_mps, params)
    report = {
        "w_v_N": est.w_v_n,
        "fraction_of_max_thrust": est.fraction_of_max_thrust,
        "sway_thrust_N": est.sway_thrust_n,
        "max_thrust_N": est.max_thrust_n,
    }
    return _emit(
        args, report,
        f"Lateral disturbance (eq 50) at {args.rpm:g} rpm, {args.rudder_deg:g} deg, "
        f"v = {args.sway_mps:g} m/s",
        [["w_v = d22 v - Y", f"{est.w_v_n:.2f} N"],
         ["sway thrust Y", f"{est.sway_thrust_n:.2f} N"],
         ["maximum thrust", f"{est.max_thrust_n:.2f} N"],
         ["share of maximum thrust", f"{100 * est.fraction_of_max_thrust:.1f} %"]],
    )


def run_singularity(args: argparse.Namespace) -> int:
    params = _params(args)
    sing = singular_distance(params)
    report = {"d_singular_m": sing.nominal_m, "d_singular_band_m": list(sing.band_m)}
    return _emit(
        args, report,
        "Singular control-point distance (eq 48: det b = 0 where m33 - d L m22 = 0)",
        [["nominal d = m33 / (L m22)", f"{sing.nominal_m:.4f} m"],
         ["band over Table 2 (m22, m33 corners)",
          f"{sing.band_m[0]:.4f} .. {sing.band_m[1]:.4f} m"]],
        "Keep d well outside the band; l-l control points must also avoid collinear leaders.",
    )
