"""The `swarm analyze` commands and the command line's errors, called through `main(argv)`."""

from __future__ import annotations

import json

import pytest

from swarm.cli import main


def run_json(capsys, argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_zero_dynamics_json_paper(capsys):
    out = run_json(capsys, ["analyze", "zero-dynamics", "--coefficients", "paper",
                            "--speed", "0.5", "--kappa-range", "0:20"])
    assert out["sweep"] == "kappa" and out["coefficients"] == "paper"
    assert [(b["from"], b["to"]) for b in out["boundaries"]] == [
        ("unstable", "underdamped"), ("underdamped", "overdamped")]
    assert [b["at"] for b in out["boundaries"]] == pytest.approx([2.86, 7.37], abs=0.02)
    assert len(out["points"]) == 401 and "note" in out


def test_zero_dynamics_json_speed_sweep(capsys):
    out = run_json(capsys, ["analyze", "zero-dynamics", "--kappa", "9.5", "--speed-range", "0:20"])
    assert out["sweep"] == "speed" and out["fixed"] == {"kappa": 9.5}
    assert [b["at"] for b in out["boundaries"]] == pytest.approx([1.46], abs=0.02)


def test_zero_dynamics_table_and_plot(capsys, tmp_path):
    plot = tmp_path / "fig5.png"
    assert main(["analyze", "zero-dynamics", "--coefficients", "numeric", "--plot", str(plot)]) == 0
    text = capsys.readouterr().out
    assert "numeric linearisation" in text and "unstable" in text and "1.735" in text
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["fig5.png"]  # no temporary left behind


def test_disturbance_and_singularity_json(capsys):
    out = run_json(capsys, ["analyze", "disturbance", "--rpm", "5800", "--rudder-deg", "8",
                            "--sway-mps", "0.4"])
    assert out["w_v_N"] == pytest.approx(8.95, abs=0.005)
    assert out["fraction_of_max_thrust"] == pytest.approx(8.95 / 22.06, abs=1e-3)
    out = run_json(capsys, ["analyze", "singularity"])
    assert out["d_singular_m"] == pytest.approx(0.2268, abs=5e-5)
    lo, hi = out["d_singular_band_m"]
    assert lo < out["d_singular_m"] < hi


def test_heading_offset_json(capsys):
    out = run_json(capsys, ["analyze", "heading-offset"])
    assert out["model_deg"] == pytest.approx(-12.6, abs=0.05)
    assert out["paper_eq23_deg"] == pytest.approx(43.5, abs=0.05)


@pytest.mark.parametrize(
    ("argv", "phrase"),
    [
        (["analyze", "zero-dynamics", "--speed", "0.5", "--kappa", "9"], "not both"),
        (["analyze", "zero-dynamics", "--kappa-range", "5"], "LO:HI"),
        (["analyze", "zero-dynamics", "--speed-range", "3:1"], "LO < HI"),
        (["analyze", "zero-dynamics", "--coefficients", "made-up"],
         "--coefficients must be one of model, paper, numeric, not 'made-up'"),
        (["analyze", "disturbance", "--rpm", "abc", "--rudder-deg", "1", "--sway-mps", "0"],
         "--rpm must be a number, not 'abc'"),
        (["analyze", "zero-dynamics", "--plot", "/nonexistent-dir/x.png"], "does not exist"),
        (["analyze", "singularity", "--params", "/nonexistent.toml"], "does not exist"),
        (["fleet", "up", "paper-straight.toml", "--port", "99999"], "--port 99999 is not a port (1 to 65535)"),
        (["fleet", "up", "paper-straight.toml", "--duration", "-3"],
         "--duration must be a positive number of seconds, not -3"),
        (["fleet", "up", "paper-straight.toml", "--side-force-n", "nan"],
         "--side-force-n must be a finite number, not nan"),
    ],
)
def test_bad_input_is_one_sentence_and_exit_2(capsys, argv, phrase):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert phrase in err and "Traceback" not in err and err.count("\n") == 1


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["sim", "run", "paper-straight", "--seed", "abc"],
         "swarm sim run: --seed must be an integer, not 'abc'"),
        (["sim", "run", "paper-straight", "--seed"], "swarm sim run: --seed needs a value"),
        (["analyze", "zero-dynamics", "--kappa-range", "-1:3"],
         "swarm analyze zero-dynamics: --kappa-range needs a value (write --kappa-range=VALUE for one "
         "that starts with '-')"),
        (["sim", "run", "paper-straight", "--plant", "wost"],
         "swarm sim run: --plant must be one of worst, random, nominal, not 'wost'; did you mean 'worst'?"),
        (["sim", "run", "paper-straight", "--bogus", "1"],
         "swarm sim run: '--bogus 1' is not an argument of this command"),
        (["sim", "sweep", "paper-straight", "--directions", "8.5"],
         "swarm sim sweep: --directions must be an integer, not '8.5'"),
        (["formation", "new", "x.toml"], "swarm formation new: --fleet is required"),
        (["formation", "set"], "swarm formation set: file and ID.key=value are required"),
        (["formation", "add-vessel", "f.toml", "--id", "F2", "--follow", "F1", "--l", "x"],
         "swarm formation add-vessel: --l must be comma-separated numbers, not 'x'"),
        (["analyz"], "swarm: 'analyz' is not a known command; use one of "),
        (["analyze"], "swarm analyze: ANALYSIS is required"),
        (["status", "--fleet"], "swarm status: --fleet needs a value"),
    ],
)
def test_argument_errors_are_one_line_and_exit_2(capsys, argv, line):
    assert main(argv) == 2
    captured = capsys.readouterr()
    prog = line.split(":")[0]
    assert captured.out == ""
    assert captured.err.startswith(line) and captured.err.endswith(f" (see '{prog} --help')\n")
    assert captured.err.count("\n") == 1 and "usage" not in captured.err


def test_the_installed_command_prints_one_line_and_exits_2():
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "swarm", "sim", "run", "paper-straight", "--seed", "abc"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr == ("swarm sim run: --seed must be an integer, not 'abc' "
                           "(see 'swarm sim run --help')\n")


def test_output_into_a_closed_pipe_ends_quietly():
    """`swarm ... | head`: the reader goes away; the command stops with the exit status of a
    SIGPIPE (128 + 13) and no traceback. The pipe is closed before the interpreter has even
    started, so the first write meets it closed."""
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-m", "swarm", "analyze", "zero-dynamics", "--json"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    child.stdout.close()
    err = child.stderr.read().decode()
    assert child.wait(timeout=60) == 141 and err == ""


@pytest.mark.parametrize(
    ("argv", "phrase"),
    [
        (["zero-dynamics", "--speed", "-1"], "--speed must be at least 0, not -1"),
        (["zero-dynamics", "--speed", "nan"], "--speed must be a finite number, not 'nan'"),
        (["zero-dynamics", "--kappa", "-2"], "--kappa must be at least 0, not -2"),
        (["zero-dynamics", "--kappa-range=-1:3"], "--kappa-range must not start below 0, not '-1:3'"),
        (["zero-dynamics", "--speed-range=-1:3"], "--speed-range must not start below 0, not '-1:3'"),
        (["zero-dynamics", "--speed-range", "2:2"], "--speed-range must be finite LO < HI, not '2:2'"),
        (["zero-dynamics", "--points", "1"], "--points must lie in 2..100000, not 1"),
        (["zero-dynamics", "--points", "1e9"], "--points must be a whole number, not '1e9'"),
        (["heading-offset", "--speed", "-1"], "--speed must be greater than 0, not -1"),
        (["heading-offset", "--speed", "0"], "--speed must be greater than 0, not 0"),
        (["heading-offset", "--kappa", "-9.5"], "--kappa must be greater than 0, not -9.5"),
        (["heading-offset", "--radius", "0"], "--radius must not be 0"),
        (["disturbance", "--rpm", "-5", "--rudder-deg", "8", "--sway-mps", "0.4"],
         "--rpm must be at least 0, not -5"),
        (["disturbance", "--rpm", "9000", "--rudder-deg", "8", "--sway-mps", "0.4"],
         "--rpm must lie in 0..7920, the speed controller's range, not 9000"),
        (["disturbance", "--rpm", "5800", "--rudder-deg", "-31", "--sway-mps", "0.4"],
         "--rudder-deg must lie in -30..30, the servo's range, not -31"),
        (["disturbance", "--rpm", "5800", "--rudder-deg", "8", "--sway-mps", "inf"],
         "--sway-mps must be a finite number, not 'inf'"),
    ],
)
def test_analyze_options_out_of_range_are_refused(capsys, argv, phrase):
    assert main(["analyze", *argv]) == 2
    err = capsys.readouterr().err
    assert phrase in err and err.count("\n") == 1 and "Traceback" not in err


def test_analyze_accepts_the_edges_of_its_ranges(capsys):
    """The paper's boat: 7920 rpm at most, a servo range of 30 deg; speed and kappa from 0."""
    assert main(["analyze", "disturbance", "--rpm", "7920", "--rudder-deg", "-30", "--sway-mps", "0",
                 "--json"]) == 0
    assert main(["analyze", "disturbance", "--rpm", "0", "--rudder-deg", "30", "--sway-mps", "-0.2",
                 "--json"]) == 0
    assert main(["analyze", "zero-dynamics", "--speed", "0", "--kappa-range", "0:5", "--points", "2",
                 "--json"]) == 0
    capsys.readouterr()


@pytest.mark.parametrize(
    ("argv", "suggestion"),
    [
        (["sim", "run", "paper-stright"], "; did you mean 'paper-straight'?"),
        (["sim", "sweep", "paper-circel"], "; did you mean 'paper-circle'?"),
        (["sim", "run", "runs/lake.toml"], "; the built-ins are paper-straight, paper-circle, paper-zigzag"),
    ],
)
def test_a_misspelt_scenario_is_neither_built_in_nor_a_file(capsys, argv, suggestion):
    assert main(argv) == 2
    err = capsys.readouterr().err
    name = argv[2]
    assert err == (f"swarm: error: '{name}' is neither a built-in scenario nor a file ('{name}' does not "
                   f"exist){suggestion}\n")
