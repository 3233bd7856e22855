"""The lockstep floor of bench/ (bare zenoh, the same processes and messages as a lockstep run):
it runs every tick of a short run through all its processes, and its messages are the sizes the
codec gives. It is the baseline of bench/bench_processes.py's lockstep figures."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import lockstep_floor  # noqa: E402


def test_the_floor_runs_every_tick_through_every_process() -> None:
    out = lockstep_floor.floor("paper-straight", 3.0)  # every process ended well, or it raises
    assert out["ticks"] == 61 and out["rtf_loop"] > 0.0
    assert out["processes"] == ["leader:L1", "leader:L2", "record", "router", "sim", "supervisor", "vessel:F1"]


def test_the_floors_payloads_are_the_codecs_sizes() -> None:
    sizes = lockstep_floor.payload_sizes(7, 2)
    assert sizes["act"] > sizes["state"] > sizes["nav"]  # an act carries the vessel's state
    assert sizes["truth"] > 7 * sizes["act"]  # every vessel's hull, actuators and record
    made = lockstep_floor.Payloads(sizes)
    assert len(made("act", 1234)) == sizes["act"]
    assert int.from_bytes(made("nav", 4321)[:4], "little") == 4321
