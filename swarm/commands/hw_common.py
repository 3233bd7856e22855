"""What the `swarm hw` commands share: the hardware and parameter files, the origin, and a stop on
SIGINT or SIGTERM."""

from __future__ import annotations

import argparse
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import resources
from pathlib import Path

from vessel.errors import InputError
from vessel.hw.config import HardwareConfig, load_hardware
from vessel.model.params import VesselParams, load_params, paper_boat


def hardware(args: argparse.Namespace) -> HardwareConfig:
    if args.hw:
        return load_hardware(args.hw)
    with resources.as_file(resources.files("vessel").joinpath("data/boat.toml")) as path:
        return load_hardware(Path(path))


def params(args: argparse.Namespace) -> VesselParams:
    return load_params(args.params) if args.params else paper_boat()


@contextmanager
def until_signal() -> Iterator[threading.Event]:
    stop = threading.Event()

    def handle(signum: int, frame: object) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, handle) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def origin(text: str | None, hw: HardwareConfig) -> tuple[float, float, float]:
    if text is None:
        if hw.nav.origin is None:
            raise InputError("give --origin LAT,LON (degrees), the origin of the local north-east frame")
        return hw.nav.origin
    parts = text.split(",")
    try:
        lat, lon = float(parts[0]), float(parts[1])
        alt = float(parts[2]) if len(parts) > 2 else 0.0
    except (ValueError, IndexError) as exc:
        raise InputError(f"--origin '{text}' must be LAT,LON or LAT,LON,ALT in degrees and metres") from exc
    if len(parts) > 3 or not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise InputError(f"--origin '{text}' must be LAT,LON[,ALT] with -90 <= LAT <= 90 and -180 <= LON <= 180")
    return lat, lon, alt
