"""The paper's field tests in the in-process engine: worst corner of Table 2, sensor noise on."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from formation_config.fileformat import load_formation
from sim_harness.engine import MODES, RunSettings, run
from sim_harness.environment import EnvironmentSpec
from sim_harness.metrics import run_metrics
from sim_harness.scenarios import built_in, load_scenario, scenario_settings
from swarm.cli import main
from vessel.control.modes import Mode

EXAMPLES = Path(__file__).resolve().parents[1] / "formation_config" / "examples"


def simulate(name, force=None, **settings):
    scenario = built_in(name)
    env = scenario.environment if force is None else replace(scenario.environment, disturbance_n=force)
    kw = {"duration_s": scenario.duration_s, "environment": env, **settings}
    result = run(scenario.formation, RunSettings(**kw))
    return result, run_metrics(result)["F1"]


@pytest.mark.slow
def test_straight_line_sliding_mode_holds_and_crabs():
    _, m = simulate("paper-straight")
    assert m["rms_error_m"] <= 0.10 and m["max_error_m"] <= 0.25
    # The boat turns its bow into the wind from the West (the paper: about -17 deg).
    assert -25.0 < m["heading_final_deg"] < -12.0
    assert m["sliding_violations"] == 0 and m["saturated_fraction"] == 0.0


@pytest.mark.slow
def test_course_keeping_alone_drifts_sideways():
    result, m = simulate("paper-straight", controller="pid", duration_s=60.0)
    assert m["lateral_drift_m"] >= 1.0
    assert abs(m["heading_final_deg"]) < 2.0  # it holds the heading, not the position
    assert set(result.series["F1"]["mode"]) == {MODES.index(Mode.INIT)}


@pytest.mark.slow
def test_circle_saturates_upwind_and_recovers():
    result, m = simulate("paper-circle")  # 9 N from the West
    assert m["saturated_fraction"] > 0.0
    s = result.series["F1"]
    t, err = s["t"], s["error"]
    upwind = err[(t > 25.0) & (t < 50.0)].max()
    after = err[t > 75.0].max()
    assert upwind > 0.3 and after <= 0.3 and upwind > 2 * after
    assert m["sliding_violations"] == 0
    _, calm = simulate("paper-circle", force=3.0)
    assert calm["saturated_fraction"] == 0.0 and calm["rms_error_m"] <= 0.15


@pytest.mark.slow
def test_zigzag():
    _, m = simulate("paper-zigzag")
    assert m["rms_error_m"] <= 0.20 and m["sliding_violations"] == 0


@pytest.mark.slow
def test_lpsi_follower_on_the_circle():
    formation = load_formation(EXAMPLES / "lpsi-circle.toml")
    result = run(formation, RunSettings(duration_s=80.0, environment=EnvironmentSpec(disturbance_n=3.0)))
    assert run_metrics(result)["F1"]["rms_error_m"] <= 0.15


@pytest.mark.slow
def test_zero_dynamics_in_closed_loop():
    """kappa = 9.5: the heading settles with no oscillation. kappa = 1.43, which the model-derived
    analysis calls unstable at 0.5 m/s (boundary 1.74), swings the heading through tens of degrees."""
    base = built_in("paper-straight").formation
    calm = EnvironmentSpec(disturbance_n=2.0, gust_fraction=0.0, wave_fraction=0.0)

    def heading(d_m):
        vessel = base.vessels[0]
        f = replace(base, vessels=(replace(vessel, settings=replace(vessel.settings, d_m=d_m)),))
        s = run(f, RunSettings(duration_s=120.0, environment=calm, noise=False,
                               perturbation="nominal")).series["F1"]
        return s["t"], np.degrees(np.unwrap(s["theta"]))

    t, th = heading(2.0)
    settled = th[t > 40.0]
    final = settled[-1]
    assert np.ptp(settled) < 0.5
    crossings = np.sum(np.diff(np.sign(th[t > 15.0] - final)) != 0)
    assert crossings <= 1  # approaches its offset from one side: overdamped
    t, th = heading(0.3)
    assert np.ptp(th[t > 40.0]) > 30.0


@pytest.mark.slow
@pytest.mark.parametrize("force_n", [11.0, 14.0])
def test_sliding_alert_fires_beyond_what_the_design_can_hold(force_n):
    """Three and four times the disturbance the gains are designed for (3.5 N). (Where the error
    stays inside the boundary layer, widened for the sampling rate, eq 42 is not violated by its
    definition, and a boat that never gets into formation has no sliding law to watch: there
    `formation.error` tells the crew, tests/test_node_core.py.)"""
    _, m = simulate("paper-circle", force=force_n)
    assert m["sliding_violations"] > 0


@pytest.mark.slow
def test_same_seed_same_metrics_bit_for_bit():
    first = simulate("paper-zigzag", duration_s=40.0, seed=7)
    second = simulate("paper-zigzag", duration_s=40.0, seed=7)
    for channel, values in first[0].series["F1"].items():
        assert np.array_equal(values, second[0].series["F1"][channel], equal_nan=True), channel
    assert json.dumps(first[1]) == json.dumps(second[1])
    other = simulate("paper-zigzag", duration_s=40.0, seed=8)
    assert not np.array_equal(first[0].series["F1"]["x"], other[0].series["F1"]["x"])


def test_sim_run_command_json_and_out(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["sim", "run", "paper-straight", "--engine", "inprocess", "--duration", "20",
                 "--seed", "3", "--disturbance-n", "2", "--disturbance-from-deg", "270",
                 "--out", str(out), "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["seed"] == 3 and report["disturbance_n"] == 2.0
    metrics = report["followers"]["F1"]
    for key in ("rms_error_m", "max_error_m", "converged_s", "saturated_fraction", "heading_final_deg",
                "lateral_drift_m", "sliding_violations", "min_separation_m"):
        assert key in metrics
    names = sorted(p.name for p in out.iterdir())
    assert names == ["F1.csv", "F1_inputs.png", "F1_outputs.png", "F1_states.png",
                     "F1_trajectory.png", "errors.png", "fleet.png", "metrics.json"]
    header = (out / "F1.csv").read_text().splitlines()[0]
    assert header.startswith("t,x,y,theta")


def test_a_run_with_a_kill_writes_every_figure_of_every_vessel(tmp_path, capsys):
    """The killed vessel has no place in the version in force at the end; its figures are drawn too."""
    scenario = tmp_path / "kill.toml"
    scenario.write_text(f'formation = "{EXAMPLES / "wedge-7.toml"}"\nduration_s = 10\n'
                        '[[events]]\nat_s = 4.0\nkill = "F2"\n')
    out = tmp_path / "run"
    assert main(["sim", "run", str(scenario), "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    for vid in (f"F{k}" for k in range(1, 8)):
        for kind in ("trajectory", "outputs", "inputs", "states"):
            assert (out / f"{vid}_{kind}.png").read_bytes()[:4] == b"\x89PNG", (vid, kind)
    assert (out / "fleet.png").is_file() and (out / "errors.png").is_file()


def test_scenario_file_and_bad_input(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'formation = "{EXAMPLES / "paper-zigzag.toml"}"\nduration_s = 10\nseed = 4\n'
                        "[environment]\ndisturbance_n = 1.5\nfrom_deg = 180\n[plant]\nperturbation = "
                        '"random"\n')
    loaded = load_scenario(str(scenario))
    assert loaded.environment.disturbance_n == 1.5 and loaded.perturbation == "random"
    assert main(["sim", "run", str(scenario), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["plant"] == "random"
    scenario.write_text('formation = "x.toml"\n[environment]\ndisturbance = 3\n')
    assert main(["sim", "run", str(scenario)]) == 2
    err = capsys.readouterr().err
    assert "environment.disturbance" in err and "Traceback" not in err
    assert main(["sim", "run", "no-such-scenario"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["sim", "run", "paper-straight", "--duration", "-5"]) == 2


def test_a_scenario_starts_vessels_where_it_says(tmp_path, capsys):
    """[[starts]]: a vessel's own offset from its steady place at t = 0 (ahead and to the right, as
    `RunSettings.start_offsets_m`), checked like every key."""
    from formation_config.steady import start_pose

    scenario = tmp_path / "s.toml"
    head = f'formation = "{EXAMPLES / "paper-straight.toml"}"\nduration_s = 1\n'
    scenario.write_text(head + '[[starts]]\nid = "F1"\nahead_m = 2.0\nright_m = -3.0\n')
    loaded = load_scenario(str(scenario))
    assert loaded.starts == (("F1", 2.0, -3.0),)
    settings = scenario_settings(loaded)
    x0 = run(loaded.formation, replace(settings, duration_s=0.0)).series["F1"]
    steady = start_pose(loaded.formation, "F1", (0.0, 0.0))  # its steady place, on the steady heading
    ahead = (x0["x"][0] - steady.x) * math.cos(steady.theta) + (x0["y"][0] - steady.y) * math.sin(steady.theta)
    right = -(x0["x"][0] - steady.x) * math.sin(steady.theta) + (x0["y"][0] - steady.y) * math.cos(steady.theta)
    assert (ahead, right) == (pytest.approx(2.0), pytest.approx(-3.0))
    for body, words in (('[[starts]]\nid = "F9"\n', "starts[0].id"), ('[[starts]]\nid = "F1"\nup_m = 1\n', "up_m"),
                        ('[[starts]]\nid = "F1"\n[[starts]]\nid = "F1"\n', "a second time")):
        scenario.write_text(head + body)
        assert main(["sim", "run", str(scenario)]) == 2
        err = capsys.readouterr().err
        assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_command_lists_match_their_modules():
    """The command line names these without importing the heavy modules; they must agree."""
    from sim_harness.commands import BUILT_IN_NAMES
    from sim_harness.scenarios import BUILT_INS
    from swarm.commands.analyze import COEFFICIENT_SOURCES
    from vessel.analysis.zero_dynamics import SOURCES

    assert tuple(BUILT_INS) == BUILT_IN_NAMES and SOURCES == COEFFICIENT_SOURCES
