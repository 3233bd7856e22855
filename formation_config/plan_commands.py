"""`swarm formation add-leader --latlon`, `import-plan` and `export-plan`: a virtual leader's waypoints
in latitude and longitude, through the file's `[origin]` (`formation_config.plans`).

    swarm formation add-leader FILE --id L1 --trajectory waypoints --speed 0.5 --latlon LAT,LON LAT,LON ...
    swarm formation import-plan FILE mission.plan [--leader L1] [--speed 0.5]
    swarm formation export-plan FILE mission.plan [--leader L1]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from formation_config import editor, plans
from formation_config.files import write_text_atomically
from formation_config.model import Formation
from vessel.errors import InputError


def latlon_arg(text: str) -> plans.LatLon:
    try:
        return plans.parse_latlon(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def origin_of(formation: Formation, path: str) -> tuple[float, float]:
    if formation.origin is None:
        raise InputError(f"'{path}' has no [origin] (lat, lon), so latitudes and longitudes cannot be placed: "
                         f"add one with 'swarm formation set {path} origin.lat=... origin.lon=...' or in the file")
    return formation.origin


def points_of(path: str, doc: Any, latlon: list[plans.LatLon]) -> list[list[float]]:
    """`latlon` as the waypoints' [North, East] metres about the document's origin."""
    origin = origin_of(editor.validate_document(doc, path), path)
    return [[n, e] for n, e in plans.north_east(latlon, origin)]


def register_plans(cmds: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    imp = cmds.add_parser("import-plan", help="a virtual leader's waypoints from a QGroundControl plan")
    imp.add_argument("file")
    imp.add_argument("plan", metavar="PLAN", help="QGroundControl's JSON plan (mission.plan)")
    imp.add_argument("--leader", metavar="ID",
                     help="the waypoints leader to set (default: the file's one); a new id adds a leader")
    imp.add_argument("--speed", type=float, help="a new leader's speed [m/s]")
    imp.set_defaults(handler=run_import_plan)
    exp = cmds.add_parser("export-plan", help="a waypoints leader's route as a QGroundControl plan")
    exp.add_argument("file")
    exp.add_argument("plan", metavar="PLAN")
    exp.add_argument("--leader", metavar="ID", help="the waypoints leader (default: the file's one)")
    exp.set_defaults(handler=run_export_plan)


def _waypoint_leader(formation: Formation, path: str, leader: str | None) -> str:
    ids = [x.id for x in formation.leaders if x.trajectory.kind == "waypoints"]
    if leader is not None:
        return leader
    if len(ids) != 1:
        raise InputError(f"'{path}' has {len(ids)} waypoints leaders ({', '.join(ids) or 'none'}): name one with "
                         "--leader ID")
    return ids[0]


def _save_checked(path: str, doc: Any, before: set[tuple[str, str]], what: str) -> int:
    """Write the edited document if it brings no new error of `check` (else refuse, the file unchanged)."""
    formation, findings = editor.checked(doc, path, before, [what])
    editor.save_document(doc, path)
    return editor.report_edit(str(path), formation, findings)


def run_import_plan(args: argparse.Namespace) -> int:
    latlon = plans.read_plan(args.plan)
    doc = editor.read_document(args.file)
    formation = editor.validate_document(doc, args.file)
    points = points_of(args.file, doc, latlon)
    leader = _waypoint_leader(formation, args.file, args.leader)
    before = editor.errors_before(doc, args.file)
    found = editor._find(doc, leader)
    if found is None:
        if args.speed is None:
            raise InputError(f"'{leader}' is not in '{args.file}': give --speed to add it as a waypoints leader")
        editor.add_leader(doc, {"id": leader, "trajectory": "waypoints", "points": points, "speed_mps": args.speed})
    else:
        kind, _, table = found
        if kind != "leaders" or table.get("trajectory") != "waypoints":
            raise InputError(f"'{leader}' in '{args.file}' is not a waypoints leader")
        table["points"] = points
        if args.speed is not None:
            table["speed_mps"] = args.speed
    print(f"{args.plan}: {len(points)} waypoints for {leader}")
    return _save_checked(args.file, doc, before, f"import {args.plan} into {leader}")


def run_export_plan(args: argparse.Namespace) -> int:
    from formation_config.fileformat import load_formation

    formation = load_formation(args.file)
    origin = origin_of(formation, args.file)
    leader = _waypoint_leader(formation, args.file, args.leader)
    found = [x for x in formation.leaders if x.id == leader]
    if not found or found[0].trajectory.kind != "waypoints":
        raise InputError(f"'{leader}' is not a waypoints leader of '{args.file}'")
    points = plans.lat_lon(list(found[0].trajectory.points), origin)  # type: ignore[attr-defined]
    text = json.dumps(plans.plan_document(points, origin), indent=4) + "\n"
    write_text_atomically(Path(args.plan), text)
    print(f"wrote {args.plan}: {len(points)} waypoints of {leader}")
    return 0
