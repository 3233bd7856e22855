"""Calibrating a boat: simulated trials of known hulls, `swarm identify`, eq 15 by hand, bad recordings,
and the identified file driving a formation as the true parameters do."""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from sim_harness.plant import plant_params
from sim_harness.trial import run_trial
from swarm.cli import main
from vessel.analysis.identification import NAMES, finite_difference_bounds, least_squares
from vessel.analysis.trial_plan import command_at, load_plan, parse_plan
from vessel.model.params import load_params, paper_boat

BASE = paper_boat()


def _plan_path(name: str) -> Path:
    return Path(str(resources.files("vessel").joinpath(f"data/trial-{name}.toml")))


def _hulls() -> list:
    # The paper's boat and two hulls drawn uniformly inside Table 2's box (seeded).
    return [BASE] + [plant_params(BASE, "random", np.random.default_rng(seed)) for seed in (11, 12)]


@pytest.fixture(scope="module")
def trial(tmp_path_factory):
    """A simulated trial of a plan on hull `index` of `_hulls()` with noise seed `seed` (None: no
    noise), recorded once for the tests of this file that share it."""
    folder = tmp_path_factory.mktemp("trials")
    hulls = _hulls()

    def get(plan: str, index: int, seed: int | None) -> Path:
        out = folder / f"{plan}-{index}-{seed}.mcap"
        if not out.exists():
            run_trial(load_plan(_plan_path(plan)), _plan_path(plan).read_text(), hulls[index], out,
                      seed=seed or 1, noise=seed is not None, recorded_params=BASE)
        return out

    return get


def _identify(tmp_path: Path, recording: Path, capsys: pytest.CaptureFixture[str], *more: str) -> dict:
    out = tmp_path / f"{recording.stem}{''.join(more)}-params.toml"
    assert main(["identify", str(recording), "--mass", "7.8", "-o", str(out), "--json", *more]) == 0
    return json.loads(capsys.readouterr().out)


def test_identify_recovers_three_hulls_from_the_zigzag_plan_and_bounds_hold(tmp_path, capsys, trial):
    for seed, hull in enumerate(_hulls(), start=1):
        report = _identify(tmp_path, trial("zigzag", seed - 1, seed), capsys)
        for name in NAMES:
            p = report["parameters"][name]
            true = getattr(hull, name)
            tolerance = 0.10 if name == "m33" else 0.03  # the acceptance
            assert abs(p["value"] / true - 1.0) < tolerance, (seed, name, p["value"], true)
            assert abs(p["value"] - true) <= p["bound"], (seed, name)  # the reported bound holds the truth
        written = load_params(report["out"])  # the file is one the project reads as it is
        assert written.m11 == 7.8 and written.uncertainty.m33 == pytest.approx(
            report["parameters"]["m33"]["relative_bound"])
        assert all(v["fit_track_pct"] > 80.0 for v in report["validation"])
        for channel, bound in zip(("u", "v", "r"), (0.01, 0.01, math.radians(0.5)), strict=True):
            assert report["noise_std"][channel] == pytest.approx(bound, rel=0.15)  # measured: Table 2's noise


def test_noise_is_measured_on_the_recording_and_the_derivative_of_the_velocities_serves(tmp_path, capsys, trial):
    # Without noise nothing is compensated away: the navigation's accelerations give the hull exactly.
    # A navigation without accelerations (NMEA) leaves them to the smoothing differentiator.
    quiet = trial("zigzag", 0, None)
    report = _identify(tmp_path, quiet, capsys)
    assert max(report["noise_std"].values()) < 1e-4
    for name in NAMES:
        assert report["parameters"][name]["value"] == pytest.approx(getattr(BASE, name), rel=0.002), name
    for recording, tolerance in ((quiet, 0.015), (trial("zigzag", 0, 1), 0.05)):
        smooth = _identify(tmp_path, recording, capsys, "--accelerations", "smooth")
        assert smooth["accelerations"] == "smoothing differentiator"
        for name in NAMES:
            p, true = smooth["parameters"][name], getattr(BASE, name)
            assert abs(p["value"] / true - 1.0) < tolerance and abs(p["value"] - true) <= p["bound"], (name, p)


def test_the_paper_plan_alone_leaves_m33_uncertain_and_says_so(tmp_path, capsys, trial):
    paper = _identify(tmp_path, trial("paper", 0, 1), capsys)
    zigzag = _identify(tmp_path, trial("zigzag", 0, 1), capsys)
    m33_paper = paper["parameters"]["m33"]["relative_bound"]
    assert m33_paper > 0.2 and m33_paper > 2.5 * zigzag["parameters"]["m33"]["relative_bound"]
    assert any(w.startswith("m33 is poorly excited") and "zig-zag" in w for w in paper["warnings"])
    assert not any(w.startswith("m33") for w in zigzag["warnings"])
    # From the velocities' derivative alone (NMEA navigation), as the paper's +-96 %: m33 capped.
    derived = _identify(tmp_path, trial("paper", 0, 1), capsys, "--accelerations", "smooth")
    assert derived["parameters"]["m33"]["relative_bound"] > 0.96 and derived["parameters"]["m33"]["capped"]
    assert any(w.startswith("m33 is poorly excited") for w in derived["warnings"])


def test_eq15_against_a_case_solved_by_hand():
    # One parameter d from m u' = -d u (m = 1), two samples u = (1, 2), u' = (-1, -2): least squares
    # d = -sum(u u') / sum(u^2) = 1. Moving u by +-0.1: d' = 5.3/5.62 = 0.943060 and 4.7/4.42 = 1.063348;
    # moving u' by +-0.1: d' = 4.7/5 = 0.94 and 5.3/5 = 1.06. Eq 15: Delta d = max |d - d'| = 0.063348.
    def estimate(ch):
        return np.array([-np.sum(ch["u"] * ch["u_dot"]) / np.sum(ch["u"] ** 2)])

    channels = {"u": np.array([1.0, 2.0]), "u_dot": np.array([-1.0, -2.0])}
    assert estimate(channels)[0] == pytest.approx(1.0)
    bound = finite_difference_bounds(estimate, channels, {"u": 0.1, "u_dot": 0.1})
    assert bound[0] == pytest.approx(4.7 / 4.42 - 1.0, rel=1e-12)
    only_acc = finite_difference_bounds(estimate, channels, {"u_dot": 0.1})
    assert only_acc[0] == pytest.approx(0.06, rel=1e-12)

    def solved(ch):  # the same case through the least squares of eq 13-14 (one column -u, y = m u')
        return least_squares(-ch["u"][:, None], ch["u_dot"])

    assert finite_difference_bounds(solved, channels, {"u": 0.1, "u_dot": 0.1})[0] == pytest.approx(
        4.7 / 4.42 - 1.0, rel=1e-12)


def test_plans_give_the_papers_engine_profile_and_neutral_between_legs():
    plan = parse_plan('rate_hz = 10\nneutral_s = 2\n[[leg]]\nkind = "ramp"\nrudder_deg = 10\nrpm = 600\n'
                      'ramp_s = 1\nhold_s = 2\n[[leg]]\nkind = "zigzag"\nrudder_deg = 20\nrpm = 600\n'
                      'step_s = 1\nsteps = 3\nramp_s = 1\n', "p.toml")
    assert command_at(plan, 1.0) == (0.0, 0.0, -1)
    n, alpha, leg = command_at(plan, 2.5)
    assert (leg, n, alpha) == (0, pytest.approx(5.0), pytest.approx(math.radians(10)))  # half-way up the ramp
    assert command_at(plan, 4.0)[0] == pytest.approx(10.0)
    assert command_at(plan, 6.5)[2] == -1  # neutral between the legs
    zig = [command_at(plan, t)[1] for t in (9.5, 10.5, 11.5)]
    assert zig == pytest.approx([math.radians(20), -math.radians(20), math.radians(20)])
    assert command_at(plan, plan.duration_s - 0.01) == (0.0, 0.0, -1)


def test_bad_plans_and_bad_recordings_get_one_sentence_each(tmp_path, capsys):
    bad_plan = tmp_path / "bad.toml"
    bad_plan.write_text('[[leg]]\nkind = "ramp"\nrudder_deg = 40\nrpm = 9000\nramp_s = 1\nhold_s = 1\n')
    assert main(["sim", "trial", str(bad_plan), "-o", str(tmp_path / "x.mcap")]) == 2
    err = capsys.readouterr().err
    assert "leg[0].rudder_deg" in err and "leg[0].rpm" in err and not (tmp_path / "x.mcap").exists()

    def recording(text: str, name: str) -> Path:
        plan = tmp_path / f"{name}.toml"
        plan.write_text(text)
        out = tmp_path / f"{name}.mcap"
        assert main(["sim", "trial", str(plan), "-o", str(out)]) == 0
        return out

    still = recording('neutral_s = 1\n[[leg]]\nkind = "ramp"\nrudder_deg = 0\nrpm = 1\nramp_s = 1\nhold_s = 1\n',
                      "still")
    saturated = recording('neutral_s = 1\n[[leg]]\nkind = "ramp"\nrudder_deg = 30\nrpm = 5000\nramp_s = 2\n'
                          'hold_s = 3\n', "saturated")
    not_mcap = tmp_path / "other.mcap"
    not_mcap.write_bytes(b"not an mcap file")
    cases = [(still, "shows no motion"), (saturated, "holds the rudder at its limit"),
             (not_mcap, "cannot be read as MCAP"), *_recordings_missing_channels(tmp_path)]
    for path, words in cases:
        capsys.readouterr()
        assert main(["identify", str(path), "--mass", "7.8", "-o", str(tmp_path / "out.toml")]) == 2
        err = capsys.readouterr().err.strip()
        assert words in err and "Traceback" not in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "out.toml").exists()


def _recordings_missing_channels(tmp_path: Path) -> list[tuple[Path, str]]:
    """An MCAP of another kind, a trial without its navigation channel, one whose yaw rate is missing."""
    from mcap.writer import Writer

    from swarm.observe.trial_log import TrialLog

    other = tmp_path / "run.mcap"
    with other.open("wb") as fh:
        writer = Writer(fh)
        writer.start()
        schema = writer.register_schema(name="s", encoding="jsonschema", data=b"{}")
        channel = writer.register_channel(topic="telemetry/F1", message_encoding="json", schema_id=schema)
        writer.add_message(channel_id=channel, log_time=0, publish_time=0, data=b"{}")
        writer.finish()
    out = [(other, "has no trial/boat, trial/nav, trial/act channel")]
    for name, yaw_rate in (("no-nav", None), ("no-r", math.nan)):
        log = TrialLog(tmp_path / f"{name}.mcap", BASE, "", name, motor_lag_s=0.15, rudder_rate_rad_s=1.5,
                       accelerations="measured", source="simulation")
        for k in range(40):
            if yaw_rate is not None:
                log.nav(0.05 * k, (0.01 * k, 0.0, 0.0, 0.2, 0.0, yaw_rate, 0.0, 0.0, 0.0))
            log.act(0.05 * k, 50.0, 0.1, 0)
        log.close()
        out.append((tmp_path / f"{name}.mcap", "has no trial/nav channel" if yaw_rate is None
                    else "lacks navigation channel(s) r"))
    return out


def test_the_identified_file_flies_the_formation_as_the_true_parameters_do(tmp_path, capsys, trial):
    # A hull drawn inside Table 2's box: the controllers on its true parameters (with Table 2's
    # uncertainty, as every figure so far) and on those identified from its simulated trials, both
    # flying that true hull: `swarm sim run paper-straight --params FILE --hull TRUE`. The file is
    # also named by a formation's params key and passes `swarm formation check`.
    from vessel.model.params_text import format_params

    hull = _hulls()[1]
    report = _identify(tmp_path, trial("zigzag", 1, 2), capsys)
    true_file = tmp_path / "true.toml"
    true_file.write_text(format_params(hull))
    example = Path(str(resources.files("formation_config").joinpath("examples/paper-straight.toml"))).read_text()
    rms = {}
    for label, params in (("true", true_file), ("identified", Path(report["out"]))):
        path = tmp_path / f"straight-{label}.toml"
        path.write_text(example.replace('params = "paper"', f'params = "{params}"', 1))
        assert main(["formation", "check", str(path)]) == 0
        capsys.readouterr()
        assert main(["sim", "run", "paper-straight", "--params", str(params), "--hull", str(true_file),
                     "--duration", "40", "--json"]) == 0
        run = json.loads(capsys.readouterr().out)
        assert run["plant"] == f"hull {true_file}"
        rms[label] = max(m["rms_error_m"] for m in run["followers"].values())
    assert abs(rms["identified"] - rms["true"]) < 0.005, rms
    for more, words in ((["--engine", "processes"], "for the in-process engine"), (["--plant", "worst"], "not both")):
        assert main(["sim", "run", "paper-straight", "--params", str(true_file), "--hull", str(true_file), *more]) == 2
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1, err
