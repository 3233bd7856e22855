"""Hardware in the loop: paper-straight with F1 on the field adapters (its servo card a pty
emulator, its navigation NMEA over loopback UDP), in real time. The test holds what holds on any
machine: the boat is driven only through the card and flies into formation on the navigation it
reads. How closely its track matches the same run with `--io world` (issue 7: within 0.05 m rms)
depends on the CPU the machine has left, so `bench/bench_realtime_quality.py` measures it (hil)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_harness.engine import MODES
from sim_harness.launcher import run_processes
from sim_harness.ticks import load_run
from vessel.control.modes import Mode

pytestmark = pytest.mark.slow

DURATION = ["--duration", "25"]  # paper-straight enters formation within about 4 s, converged near 11 s


def test_paper_straight_flies_through_the_card_emulator_and_nmea(tmp_path):
    hil = run_processes("paper-straight", tmp_path / "hil", "realtime", DURATION, quiet=True, hil=("F1",))
    assert math.isfinite(hil["followers"]["F1"]["error_end_m"])
    a = load_run(tmp_path / "hil").result.series["F1"]
    assert (tmp_path / "hil" / "hil" / "F1-boat.toml").is_file()
    # F1 flew in formation: its node read its navigation from the NMEA sentences alone.
    formation = MODES.index(Mode.FORMATION)
    assert formation in set(a["mode"].tolist()), sorted(set(a["mode"].tolist()))
    # The boat went through the card: "n" is the world's propeller speed, driven only by the acts the
    # bridge made from the card's pulses, and it follows what the node commanded ("n_cmd").
    flying = a["t"] >= a["t"][int(np.argmax(a["mode"] == formation))]
    assert np.nanmax(a["n"]) > 10.0
    lagged = a["n"][flying][40:] - a["n_cmd"][flying][:-40]  # 2 s apart: well past the 0.15 s motor lag
    assert len(lagged) > 100 and abs(float(np.nanmean(lagged))) < 2.0  # rev/s


def test_hil_needs_realtime(tmp_path):
    from vessel.errors import InputError

    with pytest.raises(InputError, match="--hil needs --clock realtime"):
        run_processes("paper-straight", tmp_path / "x", "lockstep", DURATION, quiet=True, hil=("F1",))
    with pytest.raises(InputError, match="not a vessel"):
        run_processes("paper-straight", tmp_path / "y", "realtime", DURATION, quiet=True, hil=("F9",))
