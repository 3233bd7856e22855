"""Options that `swarm record` and `swarm view` share: the run's clock and the picture of the fleet."""

from __future__ import annotations

import argparse
import math

from vessel.errors import InputError


def parse_origin(text: str) -> tuple[float, float]:
    """'LAT,LON' in degrees (WGS84) as a pair, or a one-sentence error."""
    parts = text.split(",")
    try:
        lat, lon = (float(p) for p in parts)
    except ValueError:
        raise InputError(f"--origin {text!r} is not LAT,LON in degrees (for example 47.36,8.54)") from None
    if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90.0 and abs(lon) <= 180.0):
        raise InputError(f"--origin {text!r} is not a latitude (-90..90) and longitude (-180..180)")
    return lat, lon


def add_picture_arguments(parser: argparse.ArgumentParser, scene_rate: bool = True) -> None:
    group = parser.add_argument_group("the run's clock and the picture")
    group.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime",
                       help="lockstep: log and draw by tick (simulated time; needs the formation); "
                       "realtime: by the senders' wall-clock times (default)")
    group.add_argument("--origin", metavar="LAT,LON",
                       help="geodetic origin of the vessels' north-east frame [deg], for geographic fixes "
                       "when the formation has no [origin]")
    if scene_rate:
        group.add_argument("--scene-hz", type=float, default=5.0, metavar="HZ",
                           help="how often the fleet's picture is drawn, on the run's clock (default 5)")


def picture_options(args: argparse.Namespace) -> tuple[bool, tuple[float, float] | None, float]:
    """(lockstep, origin, scene rate) from the options, checked."""
    scene_hz = float(getattr(args, "scene_hz", 5.0))
    if not (math.isfinite(scene_hz) and 0.0 < scene_hz <= 100.0):
        raise InputError(f"--scene-hz {scene_hz:g} is not a rate in (0, 100] Hz")
    origin = parse_origin(args.origin) if args.origin else None
    return args.clock == "lockstep", origin, scene_hz
