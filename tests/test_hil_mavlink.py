"""Hardware in the loop through MAVLink: paper-straight with F1's node on `--io mavlink` against the
ArduPilot autopilot emulator over loopback UDP, in real time. The test holds what holds on any
machine: F1 is driven only through RC override and flies into formation on the navigation the
autopilot sends. How closely its track matches `--io world` depends on the CPU the machine has left:
`bench/bench_mavlink_hil.py` measures it (docs/performance.md)."""

from __future__ import annotations

import numpy as np
import pytest

from sim_harness.engine import MODES
from sim_harness.launcher import run_processes
from sim_harness.ticks import load_run
from vessel.control.modes import Mode

pytestmark = pytest.mark.slow


def test_paper_straight_flies_through_the_autopilot_emulator(tmp_path):
    run_processes("paper-straight", tmp_path, "realtime", ["--duration", "8"], quiet=True, hil=("F1",),
                  hil_io="mavlink")
    assert "[mavlink]" in (tmp_path / "hil" / "F1-boat.toml").read_text(encoding="utf-8")
    a = load_run(tmp_path).result.series["F1"]
    formation = MODES.index(Mode.FORMATION)
    assert formation in set(a["mode"].tolist()), sorted(set(a["mode"].tolist()))
    assert np.nanmax(a["n"]) > 10.0  # the world's propeller, driven only by the acts made of the overrides
