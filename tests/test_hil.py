"""Hardware in the loop: paper-straight with F1 on the field adapters (its servo card a pty
emulator, its navigation NMEA over loopback UDP) against the same run with `--io world`."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from sim_harness.launcher import run_processes
from sim_harness.ticks import load_run

pytestmark = pytest.mark.slow

DURATION = ["--duration", "45"]  # the metrics window opens 30 s after the entry into formation
TOLERANCE_M = 0.05  # issue 7: the boat in the loop matches --io world within 0.05 m rms


def test_paper_straight_through_the_card_emulator_and_nmea_matches_io_world(tmp_path):
    # The two real-time runs side by side (each its own router and processes, a few per cent of a
    # core): the wall time of one.
    with ThreadPoolExecutor(max_workers=1) as pool:
        beside = pool.submit(run_processes, "paper-straight", tmp_path / "world", "realtime", DURATION, quiet=True)
        hil = run_processes("paper-straight", tmp_path / "hil", "realtime", DURATION, quiet=True, hil=("F1",))
        world = beside.result(timeout=180)
    w, h = world["followers"]["F1"], hil["followers"]["F1"]
    assert math.isfinite(h["rms_error_m"]) and h["converged_s"] is not None
    assert abs(h["rms_error_m"] - w["rms_error_m"]) <= TOLERANCE_M, (h, w)
    a, b = load_run(tmp_path / "hil").result.series["F1"], load_run(tmp_path / "world").result.series["F1"]
    n = min(len(a["t"]), len(b["t"]))
    after = a["t"][:n] >= 11.0  # both have converged (paper-straight: about 11 s)
    gap = np.hypot(a["px"][:n] - b["px"][:n], a["py"][:n] - b["py"][:n])[after]
    assert float(np.sqrt(np.mean(gap**2))) <= TOLERANCE_M
    # The boat went through the card: "n" is the world's propeller speed, driven only by the acts the
    # bridge made from the card's pulses, and it follows what the node commanded ("n_cmd").
    assert (tmp_path / "hil" / "hil" / "F1-boat.toml").is_file()
    assert np.nanmax(a["n"]) > 10.0
    lagged = a["n"][after][40:] - a["n_cmd"][after][:-40]  # 2 s apart: well past the 0.15 s motor lag
    assert abs(float(np.nanmean(lagged))) < 2.0  # rev/s


def test_hil_needs_realtime(tmp_path):
    from vessel.errors import InputError

    with pytest.raises(InputError, match="--hil needs --clock realtime"):
        run_processes("paper-straight", tmp_path / "x", "lockstep", DURATION, quiet=True, hil=("F1",))
    with pytest.raises(InputError, match="not a vessel"):
        run_processes("paper-straight", tmp_path / "y", "realtime", DURATION, quiet=True, hil=("F9",))
