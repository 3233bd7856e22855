"""Reports from the tick: `swarm report` of a recording against the world's own metrics, and of
recordings that are real-time, cut short or interrupted.

The world process computes its metrics from the true states it integrates (`metrics.json`, from
`series.npz`); the report computes them again from nothing but the MCAP file. Lockstep recordings
must give the same numbers (within 0.002 m, the acceptance of the demo); cut ones the numbers of the
world's series over the ticks they kept.
"""

from __future__ import annotations

import json
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim_harness.metrics import run_metrics
from sim_harness.recording import read_recording
from sim_harness.scenarios import load_scenario
from sim_harness.ticks import reading, world_series
from swarm.cli import main
from tests.zenoh_helpers import ROOT

pytestmark = pytest.mark.slow
TOLERANCE_M = 0.002  # the acceptance: the report of the recording equals the simulation's metrics
LENGTHS = ("rms_error_m", "max_error_m", "error_end_m", "lateral_drift_m", "min_separation_m",
           "shape_error_rms_m", "shape_error_max_m")


def _simulate(tmp: Path, scenario: str, duration: float, capsys: Any, clock: str = "lockstep") -> Path:
    out = tmp / f"run-{clock}"
    assert main(["sim", "run", scenario, "--engine", "processes", "--clock", clock, "--duration", str(duration),
                 "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    return out


def _report(path: Path, out: Path, capsys: Any) -> dict[str, Any]:
    assert main(["report", str(path), "-o", str(out), "--json"]) == 0
    return dict(json.loads(capsys.readouterr().out))


def _assert_same(world: dict[str, Any], report: dict[str, Any]) -> None:
    assert sorted(world) == sorted(report)
    for vid, expected in world.items():
        got = report[vid]
        assert expected["rms_error_m"] is not None, f"{vid}: run too short for the rms window"
        assert set(got) <= set(expected), (vid, set(got) - set(expected))  # the world adds its link figures
        assert {"rms_error_m", "max_error_m", "error_end_m", "converged_s", "lateral_drift_m", "saturated_fraction",
                "formation_entry_s"} <= set(got), (vid, sorted(got))
        for key in got:
            value = expected[key]
            if value is None:
                assert got[key] is None, (vid, key)
            elif key in LENGTHS:
                assert abs(got[key] - value) <= TOLERANCE_M, (vid, key, value, got[key])
            else:  # times, fractions, counts, angles: the same ticks give the same values
                assert got[key] == pytest.approx(value, abs=1e-6), (vid, key, value, got[key])


@pytest.fixture(scope="module")
def straight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """paper-straight, processes, lockstep, 40 s (formation entry near 3.6 s: 6 s of rms window)."""
    out = tmp_path_factory.mktemp("straight") / "run"
    assert main(["sim", "run", "paper-straight", "--engine", "processes", "--clock", "lockstep",
                 "--duration", "40", "--out", str(out), "--json"]) == 0
    return out


def test_the_report_of_the_recording_equals_the_world_paper_straight(straight, tmp_path, capsys):
    capsys.readouterr()
    world = json.loads((straight / "metrics.json").read_text())["followers"]
    report = _report(straight / "run.mcap", tmp_path / "report", capsys)
    assert report["clock"] == "lockstep" and "true states" in report["computed_from"]
    _assert_same(world, report["followers"])
    # Every tick is there, and the commanded and actual inputs are two series: the actual speed
    # lags the command through the motor, as in the world's series.
    series = np.load(straight / "series.npz")
    rows = np.genfromtxt(tmp_path / "report" / "F1.csv", delimiter=",", names=True)
    assert rows.size == series["F1/t"].size
    assert np.allclose(rows["n"], series["F1/n"], rtol=1e-8) and np.allclose(rows["n_cmd"], series["F1/n_cmd"],
                                                                             rtol=1e-8)
    assert np.max(np.abs(rows["n"] - rows["n_cmd"])) * 60.0 > 100.0
    for name in ("fleet.png", "errors.png", "F1_inputs.png"):
        assert (tmp_path / "report" / name).read_bytes()[:4] == b"\x89PNG"


def test_the_processes_engine_writes_the_csv_and_figures(straight, tmp_path, capsys):
    """The same files as the in-process engine's run of the same scenario, and the same CSV to the byte."""
    for name in ("F1.csv", "F1_trajectory.png", "F1_outputs.png", "F1_inputs.png", "F1_states.png",
                 "fleet.png", "errors.png"):
        assert (straight / name).is_file(), name
    metrics = json.loads((straight / "metrics.json").read_text())
    assert metrics["engine"] == "processes" and metrics["world"]["ticks"] == 801
    alone = tmp_path / "in-process"
    assert main(["sim", "run", "paper-straight", "--duration", "40", "--out", str(alone), "--json"]) == 0
    capsys.readouterr()
    files = sorted(p.name for p in alone.iterdir())
    assert set(files) <= {p.name for p in straight.iterdir()}, files
    assert (alone / "F1.csv").read_bytes() == (straight / "F1.csv").read_bytes()


def test_the_report_of_the_recording_equals_the_world_wedge_7(tmp_path, capsys):
    """The generator's wedge through the launcher (13 processes): the report's metrics are the world's."""
    formation = tmp_path / "w7.toml"
    assert main(["formation", "new", str(formation), "--fleet", "w7", "--shape", "wedge", "--count", "7"]) == 0
    out = _simulate(tmp_path, str(formation), 40.0, capsys)
    world = json.loads((out / "metrics.json").read_text())["followers"]
    assert sorted(world) == [f"F{k}" for k in range(1, 8)]
    got = reading(read_recording(out / "run.mcap"))  # what `swarm report` computes, without its figures
    assert got.clock == "lockstep" and len(got.result.series) == 7
    _assert_same(world, run_metrics(got.result))


def test_a_recording_cut_short_is_reported_up_to_its_last_complete_tick(straight, tmp_path, capsys):
    """The last tenth of the file's bytes gone (no summary, a chunk cut in half): the report says
    so, exits 0, and its metrics are the world's over the ticks it kept."""
    data = (straight / "run.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.9)])
    capsys.readouterr()
    assert main(["report", str(cut), "-o", str(tmp_path / "report")]) == 0
    text = capsys.readouterr().out
    assert "no summary" in text and "Traceback" not in text
    kept = np.genfromtxt(tmp_path / "report" / "F1.csv", delimiter=",", names=True).size
    full = world_series(straight / "series.npz", load_scenario("paper-straight").formation)
    assert 0.8 * full.series["F1"]["t"].size < kept < full.series["F1"]["t"].size
    head = type(full)(full.formation, full.settings,
                      {v: {c: a[:kept] for c, a in s.items()} for v, s in full.series.items()}, {})
    report = json.loads((tmp_path / "report" / "metrics.json").read_text())["followers"]
    _assert_same(run_metrics(head), report)


def _stderr_lines(process: subprocess.Popen[bytes]) -> queue.Queue[str]:
    lines: queue.Queue[str] = queue.Queue()

    def pump() -> None:
        assert process.stderr is not None
        for raw in process.stderr:
            lines.put(raw.decode(errors="replace"))
        lines.put("")

    threading.Thread(target=pump, daemon=True).start()
    return lines


def test_a_run_interrupted_by_sigint_is_reported_with_its_cut(tmp_path, capsys):
    out = tmp_path / "run"
    launcher = subprocess.Popen([sys.executable, "-m", "swarm", "sim", "run", "paper-straight", "--engine",
                                 "processes", "--clock", "lockstep", "--duration", "120", "--out", str(out)],
                                cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        lines = _stderr_lines(launcher)
        simulated = 0.0
        while simulated < 20.0:  # progress lines come at every tenth of the run; F1 converges near 15 s
            line = lines.get(timeout=90)
            assert line, "the run ended before its progress reached 20 s"
            words = line.split()
            if "of 120 s simulated" in line:
                simulated = float(words[words.index("of") - 1])
        launcher.send_signal(signal.SIGINT)
        launcher.wait(timeout=60)
    finally:
        if launcher.poll() is None:  # it did not stop: end it and the children it started, by pid
            listed = subprocess.run(["ps", "-o", "pid=", "--ppid", str(launcher.pid)], capture_output=True,
                                    text=True).stdout.split()
            launcher.kill()
            launcher.wait(timeout=10)
            for pid in listed:
                subprocess.run(["kill", "-KILL", pid], capture_output=True)
    assert launcher.returncode in (2, 130)
    report = _report(out / "run.mcap", tmp_path / "report", capsys)
    assert any(note.startswith("cut: the run did not end") for note in report["notes"]), report["notes"]
    end = float(report["coverage"].split("-")[-1].split()[0])
    assert 20.0 <= end < 120.0
    f1 = report["followers"]["F1"]
    assert f1["converged_s"] is not None and f1["error_end_m"] < 0.1


def test_a_real_time_recording_with_unequal_sample_counts(tmp_path, capsys):
    """Three followers on the wall clock: their sample counts differ at the ends; the report takes
    the ticks where all have one, says what it cut, and agrees with the world's (true) geometry
    within the measurement noise."""
    formation = tmp_path / "w3.toml"
    assert main(["formation", "new", str(formation), "--fleet", "w3", "--shape", "wedge", "--count", "3"]) == 0
    out = _simulate(tmp_path, str(formation), 10.0, capsys, clock="realtime")
    world = json.loads((out / "metrics.json").read_text())["followers"]
    capsys.readouterr()
    assert main(["report", str(out / "run.mcap"), "-o", str(tmp_path / "report")]) == 0
    text = capsys.readouterr().out
    assert "real time" in text and "cut:" in text and "Traceback" not in text
    report = json.loads((tmp_path / "report" / "metrics.json").read_text())["followers"]
    # The positions agree within the noise; when a boat entered formation is when its telemetry said
    # so, which a loaded machine delays: the lockstep tests above hold the times to the world's.
    for vid, expected in world.items():
        got = report[vid]
        assert got["lateral_drift_m"] == pytest.approx(expected["lateral_drift_m"], abs=0.1), vid
        assert got["min_separation_m"] == pytest.approx(expected["min_separation_m"], abs=0.1), vid


def test_a_long_narrow_run_is_drawn_to_fill_the_figure_and_says_it_is_not_to_scale():
    """A straight run (80 m North by 1 m East) on equal axes is a line; a compact plan stays to scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim_harness.report import _scale

    fig, (long, compact) = plt.subplots(1, 2)
    long.plot([0.0, 1.0], [0.0, 80.0])
    compact.plot([0.0, 20.0], [0.0, 30.0])
    _scale(long)
    _scale(compact)
    assert long.get_aspect() == "auto" and "not to scale" in long.get_xlabel()
    assert compact.get_aspect() == 1.0 and compact.get_xlabel() == "East y [m]"
    plt.close(fig)
