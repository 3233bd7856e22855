"""`swarm formation ...`: create, edit, inspect, check and draw formation files.

    swarm formation new FILE --fleet NAME [--shape wedge --count 7 --spacing 3]
    swarm formation add-leader FILE --id L1 --trajectory line --speed 0.5 [...]
    swarm formation add-vessel FILE --id F1 --follow L1,L2 --l 3.1,3.1 [--side left|right]
    swarm formation add-vessel FILE --id F2 --follow F1 --l 3 --psi-deg 150
    swarm formation remove FILE ID [--reassign]
    swarm formation set FILE ID.key=value [...]
    swarm formation show FILE
    swarm formation check FILE [--json]     exit 0 no errors, 1 errors, 2 unreadable file
    swarm formation draw FILE -o out.png
    swarm formation import-plan FILE mission.plan [--leader ID]   (and export-plan; formation_config.plan_commands)

Edits keep the file's comments and key order and never leave a half-written or unreadable file.
"""

from __future__ import annotations

import argparse
import json
import math
import textwrap
from pathlib import Path
from typing import Any

from formation_config import editor
from formation_config.checks import Finding, check_formation, has_errors
from formation_config.fileformat import (
    CHECK_KEYS,
    FOLLOW_KEYS,
    SETTING_KEYS,
    START_KEYS,
    TOP_VALUES,
    TRAJECTORY_KEYS,
    load_formation,
)
from formation_config.model import Formation
from formation_config.places import ORIGIN_KEYS
from formation_config.plan_commands import latlon_arg, points_of, register_plans
from formation_config.shapes import SHAPES
from formation_config.steady import steady_at
from formation_config.text import table
from vessel.errors import InputError, SwarmError


def _numbers(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be comma-separated numbers, not {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"must be finite numbers, not {text!r}")
    return values


def _ids(text: str) -> list[str]:
    parts = [x.strip() for x in text.split(",")]
    if not all(parts):
        raise argparse.ArgumentTypeError(f"must be comma-separated ids, not {text!r}")
    return parts


def _points(text: str) -> list[list[float]]:
    try:
        pairs = [[float(c) for c in pair.split(",")] for pair in text.split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be points 'x,y x,y ...', not {text!r}") from None
    if not pairs or any(len(p) != 2 for p in pairs):
        raise argparse.ArgumentTypeError(f"must be points 'x,y x,y ...', not {text!r}")
    return pairs


def settable_keys() -> str:
    """The keys `set` can change, from the file format's own key tables."""
    groups = [("", [f"{k}=..." for k in TOP_VALUES]),
              ("defaults.KEY, and ID.KEY of a vessel:", list(SETTING_KEYS)),
              ("ID.follow.KEY of a vessel:", list(FOLLOW_KEYS)),
              ("ID.KEY of a leader:", [f"trajectory ({', '.join(TRAJECTORY_KEYS)})",
                                       "boat (true: a real boat, which takes the vessels' keys too)"])]
    groups += [(f"ID.KEY of a leader, trajectory = \"{kind}\":", list(keys)) for kind, keys in TRAJECTORY_KEYS.items()]
    groups += [("ID.start.KEY of a leader:", list(START_KEYS)), ("checks.KEY:", list(CHECK_KEYS)),
               ("origin.KEY:", list(ORIGIN_KEYS))]
    lines = ["keys (see docs/formation-format.md):"]
    for title, keys in groups:
        lines += textwrap.wrap(f"{title} {', '.join(keys)}".strip(), 96, initial_indent="  ",
                               subsequent_indent="      ")
    lines += ["values are TOML (2.5, [3.1, 3.1], {x_m = 0, y_m = 0}, \"boat.toml\"); a bare word is a",
              "string. An edit that 'swarm formation check' would call an error is refused, and the",
              "file is left as it was."]
    return "\n".join(lines)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]
             ) -> argparse._SubParsersAction[argparse.ArgumentParser]:
    top = sub.add_parser("formation", help="create, edit, check and draw formation files",
                         description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    cmds = top.add_subparsers(dest="formation_command", metavar="COMMAND", required=True)

    new = cmds.add_parser("new", help="write a new formation file")
    new.add_argument("file")
    new.add_argument("--fleet", required=True, help="fleet name (the first chunk of every key)")
    new.add_argument("--rate-hz", type=float, default=20.0, help="formation rate (default 20)")
    new.add_argument("--shape", choices=SHAPES, help="generate vessels in this shape")
    new.add_argument("--count", type=int, default=3, help="number of vessels for --shape")
    new.add_argument("--spacing", type=float, default=3.0, help="hull spacing [m] for --shape")
    new.add_argument("--d", type=float, default=2.0, dest="d_m", help="control-point distance [m]")
    new.add_argument("--speed", type=float, default=0.5, help="leaders' speed [m/s] for --shape")
    new.add_argument("--force", action="store_true", help="overwrite an existing file")
    new.set_defaults(handler=run_new)

    lead = cmds.add_parser("add-leader", help="add a virtual leader")
    lead.add_argument("file")
    lead.add_argument("--id", required=True)
    lead.add_argument("--trajectory", required=True, choices=("line", "circle", "zigzag", "waypoints"))
    lead.add_argument("--speed", type=float, required=True, help="[m/s]")
    lead.add_argument("--x", type=float, default=0.0, help="start North [m]")
    lead.add_argument("--y", type=float, default=0.0, help="start East [m]")
    lead.add_argument("--heading-deg", type=float, default=0.0)
    for flag, key in (("--initial-speed", "initial_speed_mps"), ("--ramp-s", "ramp_s"),
                      ("--yaw-rate-deg-s", "yaw_rate_deg_s"), ("--lead-in-s", "lead_in_s"),
                      ("--lead-in-speed", "lead_in_speed_mps"), ("--amplitude-deg", "amplitude_deg"),
                      ("--leg-s", "leg_s"), ("--turn-s", "turn_s"),
                      ("--max-yaw-rate-deg-s", "max_yaw_rate_deg_s")):
        lead.add_argument(flag, type=float, dest=key)
    lead.add_argument("--points", type=_points, help="waypoints 'x,y x,y ...' [m]")
    lead.add_argument("--latlon", nargs="+", type=latlon_arg, metavar="LAT,LON",
                      help="waypoints in latitude and longitude [deg], through the file's [origin]")
    lead.set_defaults(handler=run_add_leader)

    ves = cmds.add_parser("add-vessel", help="add a vessel and its follow relation")
    ves.add_argument("file")
    ves.add_argument("--id", required=True)
    ves.add_argument("--follow", type=_ids, required=True, metavar="A[,B]",
                     help="one leader (l-psi) or two (l-l)")
    ves.add_argument("--l", type=_numbers, required=True, metavar="L[,L]", dest="distances",
                     help="distance(s) from the leader CG(s) to the control point [m]")
    ves.add_argument("--psi-deg", type=float, help="l-psi bearing from the leader's heading [deg]")
    ves.add_argument("--side", choices=("left", "right"),
                     help="l-l: side of the line from the first leader to the second (default right)")
    ves.add_argument("--d", type=float, dest="d_m", help="control-point distance override [m]")
    ves.set_defaults(handler=run_add_vessel)

    rem = cmds.add_parser("remove", help="remove a leader or vessel")
    rem.add_argument("file")
    rem.add_argument("id")
    rem.add_argument("--reassign", action="store_true",
                     help="let its followers follow its own leader instead")
    rem.set_defaults(handler=run_remove)

    st = cmds.add_parser("set", help="set values: ID.key=value, defaults.key=value, fleet=NAME",
                         epilog=settable_keys(), formatter_class=argparse.RawDescriptionHelpFormatter)
    st.add_argument("file")
    st.add_argument("assignments", nargs="+", metavar="ID.key=value")
    st.set_defaults(handler=run_set)

    show = cmds.add_parser("show", help="who follows whom, and the geometry")
    show.add_argument("file")
    show.add_argument("--t", type=float, default=0.0, help="time of the geometry table [s]")
    show.set_defaults(handler=run_show)

    check = cmds.add_parser("check", help="check the formation (exit 1 on errors)")
    check.add_argument("file")
    check.add_argument("--json", action="store_true")
    check.set_defaults(handler=run_check)

    draw = cmds.add_parser("draw", help="draw the steady formation to a PNG")
    draw.add_argument("file")
    draw.add_argument("-o", "--output", required=True, metavar="OUT.png")
    draw.add_argument("--t", type=float, default=0.0, help="time of the drawn hulls [s]")
    draw.set_defaults(handler=run_draw)
    register_plans(cmds)
    return cmds  # `swarm formation apply` (the fleet's side: it needs the network) joins them in swarm.cli





def run_new(args: argparse.Namespace) -> int:
    path = Path(args.file)
    if path.exists() and not args.force:
        raise InputError(f"'{path}' exists already; pass --force to overwrite it")
    if args.shape is None and args.count != 3:
        raise InputError("--count goes with --shape")
    doc = editor.new_document(args.fleet, args.rate_hz, args.shape, args.count, args.spacing,
                              args.d_m, args.speed)
    return editor.report_edit(str(path), editor.save_document(doc, path))


def run_add_leader(args: argparse.Namespace) -> int:
    entry: dict[str, Any] = {"id": args.id, "trajectory": args.trajectory}
    doc = editor.read_document(args.file)
    if args.latlon is not None and (args.trajectory != "waypoints" or args.points is not None):
        raise InputError("--latlon gives a waypoints leader its points: use it with --trajectory waypoints, "
                         "without --points")
    if args.trajectory == "waypoints":
        if args.points is None and args.latlon is None:
            raise InputError("a waypoints leader needs --points 'x,y x,y ...' or --latlon LAT,LON LAT,LON ...")
        entry["points"] = args.points if args.latlon is None else points_of(args.file, doc, args.latlon)
    else:
        entry["start"] = {"x_m": args.x, "y_m": args.y, "heading_deg": args.heading_deg}
    entry["speed_mps"] = args.speed
    for key in ("initial_speed_mps", "ramp_s", "yaw_rate_deg_s", "lead_in_s", "lead_in_speed_mps",
                "amplitude_deg", "leg_s", "turn_s", "max_yaw_rate_deg_s"):
        value = getattr(args, key)
        if value is not None:
            entry[key] = value
    before = editor.errors_before(doc, args.file)
    editor.add_leader(doc, entry)
    return _save_checked(args.file, doc, before, f"add {args.id}")


def run_add_vessel(args: argparse.Namespace) -> int:
    entry: dict[str, Any] = {"id": args.id,
                             "follow": editor.follow_entry(args.follow, args.distances, args.psi_deg,
                                                           args.side)}
    if args.d_m is not None:
        entry["d_m"] = args.d_m
    doc = editor.read_document(args.file)
    before = editor.errors_before(doc, args.file)
    editor.add_vessel(doc, entry)
    return _save_checked(args.file, doc, before, f"add {args.id}")


def run_remove(args: argparse.Namespace) -> int:
    doc = editor.read_document(args.file)
    before = editor.errors_before(doc, args.file)
    moved = editor.remove(doc, args.id, args.file, args.reassign)
    editor.checked(doc, args.file, before, [f"remove {args.id}"])
    formation = editor.save_document(doc, args.file)
    if moved:
        print(f"reassigned {', '.join(moved)}")
    return editor.report_edit(args.file, formation)


def _save_checked(path: str, doc: Any, before: set[tuple[str, str]], what: str) -> int:
    """Write an edited document that brings no new error of `check` (else refuse, the file unchanged)."""
    formation, findings = editor.checked(doc, path, before, [what])
    editor.save_document(doc, path)
    return editor.report_edit(path, formation, findings)


def run_set(args: argparse.Namespace) -> int:
    doc = editor.read_document(args.file)
    formation, findings = editor.set_values(doc, args.assignments, args.file)
    editor.save_document(doc, args.file)
    return editor.report_edit(args.file, formation, findings)


def _tree(formation: Formation) -> list[str]:
    lines: list[str] = []
    by_id = {v.id: v for v in formation.vessels}

    def walk(node: str, prefix: str, seen: frozenset[str]) -> None:
        children = formation.followers_of(node)
        for k, child in enumerate(children):
            last = k == len(children) - 1
            vessel = by_id[child]
            primary = vessel.follow.leaders[0] == node
            text = (editor.describe_follow(vessel.follow) if primary
                    else f"(l-l, listed under {vessel.follow.leaders[0]})")
            lines.append(f"{prefix}{'`-- ' if last else '|-- '}{child}  {text}")
            if primary and child not in seen:
                walk(child, prefix + ("    " if last else "|   "), seen | {child})

    for leader in formation.leaders:
        lines.append(f"{leader.id}  virtual leader, {leader.trajectory.kind}")
        walk(leader.id, "", frozenset({leader.id}))
    return lines


def run_show(args: argparse.Namespace) -> int:
    formation = load_formation(args.file)
    print(f"fleet {formation.fleet}, {formation.rate_hz:g} Hz, {len(formation.leaders)} leaders, "
          f"{len(formation.vessels)} vessels")
    print("\n".join(_tree(formation)))
    states = steady_at(formation, args.t)
    rows = []
    for node_id in formation.node_ids():
        s = states.get(node_id)
        if s is None:
            rows.append([node_id, "-", "not evaluable (see check)", "", "", "", ""])
            continue
        vessel = None if s.virtual else formation.vessel(node_id)
        rows.append([
            node_id,
            "leader" if vessel is None else vessel.follow.scheme,
            "" if vessel is None else editor.describe_follow(vessel.follow),
            "" if vessel is None else f"{vessel.settings.d_m:g}",
            f"{s.point[0]:.2f}, {s.point[1]:.2f}",
            f"{s.cg[0]:.2f}, {s.cg[1]:.2f}",
            f"{math.degrees(s.heading):.1f}  {s.speed:.2f}",
        ])
    print(f"\nsteady formation at t = {args.t:g} s (North, East in m):")
    print(table(["id", "scheme", "relation", "d [m]", "control point", "CG", "heading [deg]  speed [m/s]"],
                rows))
    return 0


def run_check(args: argparse.Namespace) -> int:
    if args.json:  # an unreadable file is a finding too, so that a reader of the JSON gets JSON
        try:
            formation = load_formation(args.file)
        except SwarmError as exc:
            print(json.dumps({"ok": False, "readable": False, "error": str(exc), "findings": []}, indent=2))
            return 2
    else:
        formation = load_formation(args.file)
    findings = check_formation(formation)
    ok = not has_errors(findings)
    if args.json:
        print(json.dumps({"ok": ok, "readable": True, "findings": [f.as_dict() for f in findings]}, indent=2))
    else:
        print(f"{args.file}: {len(formation.vessels)} vessels, {len(formation.leaders)} leaders; "
              f"{'ok' if ok else 'errors found'}")
        for f in findings:
            print(_finding_line(f))
    return 0 if ok else 1


def _finding_line(f: Finding) -> str:
    return f"{f.severity}: {f.code} [{f.subject}] {f.message}\n    hint: {f.hint}"


def run_draw(args: argparse.Namespace) -> int:
    from formation_config.drawing import draw_formation  # matplotlib only when drawing

    formation = load_formation(args.file)
    findings = check_formation(formation)
    draw_formation(formation, findings, args.output, args.t)
    print(f"drew {args.file} at t = {args.t:g} s to {args.output}")
    return 0

