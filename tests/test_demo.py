"""`make demo`'s script, run with the installed command into a temporary folder."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.timeout(600)  # the demo's own bound (below), not the suite's 120 s: a busy machine is slower
def test_demo_prints_tables_and_writes_plots(tmp_path):
    env = dict(os.environ, BIN=str(Path(sys.executable).parent), RUNS=str(tmp_path))
    proc = subprocess.run(["sh", str(ROOT / "scripts" / "demo.sh")], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "F1: rms 0.0" in out and "report of" in out  # the processes run and its report
    for name in ("run.mcap", "series.npz", "metrics.json", "report/F1_trajectory.png"):
        assert (tmp_path / "paper-straight" / name).is_file(), name
    # The simulation's F1 and the report of its recording agree (the acceptance: within 0.002 m).
    table = out.split("== F1 from the simulation", 1)[1].split("\n\n", 1)[0].splitlines()[2:]
    differences = {row.rsplit(None, 3)[0]: row.split()[-1] for row in table}
    assert set(differences) == {"rms [m]", "max [m]", "end [m]", "converged [s]", "drift [m]"}, table
    for label, diff in differences.items():
        assert diff != "-" and float(diff) <= (0.002 if label.endswith("[m]") else 1e-9), (label, diff)
    for expected in ("2.8622", "7.3715", "0.7029", "3.0283", "1.7351", "5.1493", "1.4607",
                     "4.23 N", "8.95 N", "0.82 N", "0.2268 m", "-12.56"):
        assert expected in out, expected
    for name in ("fig5_paper", "fig6_paper", "fig5_model", "fig6_model"):
        assert (tmp_path / "analysis" / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
