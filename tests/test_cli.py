"""The `swarm analyze` commands, called through `main(argv)`."""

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
        (["analyze", "zero-dynamics", "--coefficients", "made-up"], "invalid choice"),
        (["analyze", "disturbance", "--rpm", "abc", "--rudder-deg", "1", "--sway-mps", "0"],
         "expected a number"),
        (["analyze", "zero-dynamics", "--plot", "/nonexistent-dir/x.png"], "does not exist"),
        (["analyze", "singularity", "--params", "/nonexistent.toml"], "does not exist"),
    ],
)
def test_bad_input_is_one_sentence_and_exit_2(capsys, argv, phrase):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert phrase in err and "Traceback" not in err
