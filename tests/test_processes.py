"""The many-process simulation: lockstep equals the in-process engine, recordings and reports, a vessel
killed mid-run, and nothing left behind after Ctrl-C."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from sim_harness.engine import CHANNELS, RunSettings, run
from sim_harness.metrics import run_metrics
from sim_harness.scenarios import built_in
from swarm.cli import main
from tests.zenoh_helpers import ROOT, assert_series_equal, wait_until

pytestmark = pytest.mark.slow


def _launch(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "swarm", "sim", "run", *args], cwd=ROOT,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _children(pid: int) -> dict[int, str]:
    out = subprocess.run(["ps", "-ww", "-o", "pid=,args=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return {int(line.split(None, 1)[0]): line.split(None, 1)[1] for line in out.strip().splitlines() if line}


def _mode_seen(path: Path, vessel: str, mode: str) -> bool:
    """Whether the (still growing) recording already holds telemetry of `vessel` in `mode`."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    if not path.is_file():
        return False
    topics: dict[int, str] = {}
    try:
        with path.open("rb") as fh:
            for record in StreamReader(fh, skip_magic=False).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message) and topics.get(record.channel_id, "").endswith(
                        f"/{vessel}/telemetry") and json.loads(record.data)["mode"] == mode:
                    return True
    except Exception:  # the last chunk is still being written
        return False
    return False


def _gone(pids) -> bool:
    return all(subprocess.run(["ps", "-p", str(p)], capture_output=True).returncode != 0 for p in pids)


def test_lockstep_processes_equal_the_in_process_engine(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["sim", "run", "paper-zigzag", "--engine", "processes", "--clock", "lockstep",
                 "--duration", "45", "--seed", "5", "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    scenario = built_in("paper-zigzag")
    reference = run(scenario.formation, RunSettings(duration_s=45.0, seed=5, environment=scenario.environment))
    data = np.load(out / "series.npz")
    for channel in CHANNELS:
        assert np.array_equal(data[f"F1/{channel}"], reference.series["F1"][channel], equal_nan=True), channel
    expected = run_metrics(reference)["F1"]
    got = report["followers"]["F1"]
    for key, value in expected.items():
        if value is None:
            assert got[key] is None, key
        else:
            assert got[key] == pytest.approx(value, abs=1e-9, rel=0), key
    # The recording opens with the mcap reader and holds every topic.
    with (out / "run.mcap").open("rb") as fh:
        summary = make_reader(fh).get_summary()
    topics = {c.topic for c in summary.channels.values()}
    fleet = "swarm/paper-zigzag"
    assert {f"{fleet}/vessel/L1/state", f"{fleet}/vessel/L2/state", f"{fleet}/vessel/F1/state",
            f"{fleet}/vessel/F1/telemetry", f"{fleet}/vessel/F1/alert", f"{fleet}/formation"} <= topics
    # Every tick's truth, and the states of every 4th tick of each node (the picture's ticks).
    assert summary.statistics.message_count > 45 * 20 * (1 + 3 / 4)
    # The report draws the figures from the recording and prints the metrics.
    assert main(["report", str(out / "run.mcap"), "-o", str(tmp_path / "report")]) == 0
    for name in ("F1_trajectory.png", "F1_outputs.png", "F1_inputs.png", "F1_states.png", "metrics.json"):
        assert (tmp_path / "report" / name).is_file()
    assert "F1" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["paper-straight", "paper-circle"])
def test_paper_scenarios_run_through_the_launcher(tmp_path, capsys, name):
    out = tmp_path / name
    assert main(["sim", "run", name, "--engine", "processes", "--duration", "30", "--out", str(out),
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["followers"]["F1"]["error_end_m"] < 0.5
    assert (out / "run.mcap").stat().st_size > 10_000


def test_a_vessel_killed_mid_run(tmp_path):
    """Realtime: F1 of the wedge leads F2 and F3. Killed, the supervisor reports it, its l-l
    followers degrade to l-psi on their other leader, the launcher reports it, goes on (a boat lost
    is the fleet's problem, not the run's) and tears down when interrupted."""
    wedge = ROOT / "formation_config" / "examples" / "wedge-7.toml"
    out = tmp_path / "kill"
    launcher = _launch(str(wedge), "--engine", "processes", "--clock", "realtime", "--duration", "300",
                       "--out", str(out))
    children: dict[int, str] = {}
    try:
        assert wait_until(lambda: len(_children(launcher.pid)) == 13, 30.0, 0.2)  # hub, rec, sup, 2 L, 7 F, world
        children = _children(launcher.pid)
        f1 = next(pid for pid, args in children.items() if "--id F1 " in args + " " and "vessel run" in args)
        recording = out / "run.mcap"
        assert wait_until(lambda: _mode_seen(recording, "F2", "formation"), 120.0, 0.5)
        import os

        os.kill(f1, signal.SIGKILL)
        assert wait_until(lambda: _mode_seen(recording, "F2", "degraded"), 120.0, 0.5)
        assert launcher.poll() is None  # the run goes on without F1
        launcher.send_signal(signal.SIGINT)
        launcher.wait(timeout=60)
    finally:
        if launcher.poll() is None:
            launcher.send_signal(signal.SIGINT)
            launcher.wait(timeout=30)
    err = launcher.stderr.read().decode()
    assert launcher.returncode in (2, 130) and "F1 died" in err and "Traceback" not in err, err[-2000:]
    assert _gone(children)
    from sim_harness.recording import read_mcap

    _, _, telemetry = read_mcap(out / "run.mcap")
    modes_f2 = {t["mode"] for t in telemetry["F2"]}
    assert "degraded" in modes_f2
    alerts = [json.loads(m.data) for _s, c, m in make_reader((out / "run.mcap").open("rb")).iter_messages()
              if c.topic.endswith("/supervisor/alert")]
    assert any(a["code"] == "liveliness.lost" and "F1" in a["text"] for a in alerts)


def test_ctrl_c_leaves_no_process(tmp_path):
    launcher = _launch("paper-straight", "--engine", "processes", "--clock", "realtime", "--out",
                       str(tmp_path / "run"))
    assert wait_until(lambda: len(_children(launcher.pid)) == 7, 30.0, 0.2)  # hub, rec, sup, L1, L2, F1, world
    children = _children(launcher.pid)
    launcher.send_signal(signal.SIGINT)
    launcher.wait(timeout=30)
    assert launcher.returncode in (2, 130)
    assert wait_until(lambda: _gone(children), 5.0)
    assert Path(tmp_path / "run").is_dir()


def test_timed_events_kill_a_vessel_and_turn_the_current(tmp_path, capsys):
    """A scenario file's events: the current turns at 5 s, F1's process is killed at 10 s. Lockstep
    processes and the in-process engine agree bit for bit; F1's l-l followers degrade, and once the
    repair delay (3 s) has passed every node has repaired the graph itself (no supervisor here does
    it for them): F2 re-attaches to F1's stand-in and flies in formation again. At 16 s F1's process
    is started again (the launcher, asked by the world): it joins at the free tail slot the rule
    gives, in both engines alike."""
    wedge = ROOT / "formation_config" / "examples" / "wedge-7.toml"
    scenario = tmp_path / "events.toml"
    scenario.write_text(f'formation = "{wedge}"\nduration_s = 20.0\nseed = 2\n[environment]\ndisturbance_n = 2.0\n'
                        "[[events]]\nat_s = 5.0\ncurrent_mps = 0.1\ncurrent_to_deg = 90.0\n"
                        '[[events]]\nat_s = 10.0\nkill = "F1"\n[[events]]\nat_s = 16.0\nrestart = "F1"\n')
    out = tmp_path / "run"
    assert main(["sim", "run", str(scenario), "--engine", "processes", "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    from sim_harness.handlers import settings_from_args

    class Args:
        pass

    args = Args()
    args.scenario, args.seed, args.duration, args.disturbance_n = str(scenario), None, None, None
    args.disturbance_from_deg, args.plant, args.no_noise = None, None, False
    loaded, settings = settings_from_args(args)
    assert [e.kill for e in settings.events] == [None, "F1", None]
    reference = run(loaded.formation, settings)
    assert_series_equal(out / "series.npz", reference)
    modes = reference.series["F2"]["mode"]
    from sim_harness.engine import MODES
    from vessel.control.modes import Mode

    t = reference.series["F2"]["t"]
    assert MODES.index(Mode.DEGRADED) in set(modes[(t > 10.0) & (t < 13.0)])
    assert MODES.index(Mode.DEGRADED) not in set(modes[t >= 13.0])
    assert MODES.index(Mode.FORMATION) == modes[-1]
    assert reference.formation.vessel("F2").follow.leaders != loaded.formation.vessel("F2").follow.leaders
    joined = [e for e in reference.log if "F1: joined" in e.text]
    assert joined and joined[0].t == 16.0
    back = reference.series["F1"]
    assert MODES.index(Mode.IDLE) != back["mode"][-1]  # flying again
