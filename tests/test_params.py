"""Vessel parameter files: the bundled boat and the errors a user file can cause."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from swarm.cli import main
from vessel.errors import ParameterFileError
from vessel.model.params import load_params, paper_boat

BUNDLED = Path(__file__).resolve().parents[1] / "vessel" / "data" / "paper_boat.toml"


def test_paper_boat_is_table_1_and_2(boat):
    assert (boat.m11, boat.m22, boat.m33) == (7.8, 8.4, 0.4)
    assert (boat.d11, boat.d22, boat.d33) == (20.7, 26.5, 2.2)
    assert boat.thrust_coefficient == 0.13
    assert boat.lever_arm_m == 0.21
    assert boat.max_rps == pytest.approx(132.0)
    assert boat.rudder_limit_rad == pytest.approx(math.radians(30.0))
    u = boat.uncertainty
    assert (u.m22, u.m33, u.d11, u.d22, u.d33, u.thrust_coefficient) == (
        0.049, 0.963, 0.059, 0.028, 0.047, 0.071)
    assert boat.noise.r_radps == pytest.approx(math.radians(0.5))


def test_thrust_gain_and_maximum_thrust(boat):
    # ERRATA: 2 rho D^4 K_t = 1.266e-3 N s^2; 22.1 N at 7920 rpm.
    assert boat.thrust_gain == pytest.approx(2 * 998 * 0.047**4 * 0.13, rel=1e-12)
    assert boat.thrust_gain == pytest.approx(1.266e-3, abs=1e-6)
    assert boat.max_thrust_n == pytest.approx(22.1, abs=0.05)


def _write(tmp_path: Path, old: str, new: str) -> Path:
    text = BUNDLED.read_text()
    assert old in text
    path = tmp_path / "boat.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    ("old", "new", "key", "phrase"),
    [
        ("m22_kg = 8.4\n", "", "mass.m22_kg", "is missing"),
        ("d22_kg_per_s = 26.5", "d22_kg_per_s = -26.5", "damping.d22_kg_per_s", "greater than 0"),
        ("m33_kg_m2 = 0.4", 'm33_kg_m2 = "heavy"', "mass.m33_kg_m2", "must be a number"),
        ("lever_arm_m = 0.21", "lever_arm_m = true", "propulsion.lever_arm_m", "must be a number"),
        ("max_rpm = 7920.0", "max_rpm = nan", "propulsion.max_rpm", "finite"),
        ("m33 = 0.963", "m33 = 1.5", "uncertainty.m33", "at most"),
        ("u_mps = 0.01", "u_mps = 0.01\nw_mps = 0.01", "measurement_noise.w_mps", "not a known key"),
        ("rudder_limit_deg = 30.0", "rudder_limit_deg = 0", "propulsion.rudder_limit_deg",
         "greater than 0"),
    ],
)
def test_bad_values_name_key_and_file(tmp_path, old, new, key, phrase):
    path = _write(tmp_path, old, new)
    with pytest.raises(ParameterFileError) as info:
        load_params(path)
    message = str(info.value)
    assert key in message and str(path) in message and phrase in message
    assert message.count(".") >= 1 and "\n" not in message


def test_syntax_error_and_missing_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[mass\nm11_kg = 7.8\n")
    with pytest.raises(ParameterFileError, match="is not valid TOML"):
        load_params(path)
    with pytest.raises(ParameterFileError, match="does not exist"):
        load_params(tmp_path / "absent.toml")


def test_bundled_file_loads_identically(boat):
    assert load_params(BUNDLED) == boat == paper_boat()


def test_cli_reports_bad_file_in_one_sentence(tmp_path, capsys):
    path = _write(tmp_path, "d11_kg_per_s = 20.7", "d11_kg_per_s = -1")
    code = main(["analyze", "singularity", "--params", str(path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("swarm: error: key 'damping.d11_kg_per_s'") and str(path) in err
    assert err.strip().count("\n") == 0 and "Traceback" not in err


def test_console_script_prints_no_traceback(tmp_path):
    path = _write(tmp_path, "m11_kg = 7.8\n", "")
    proc = subprocess.run(
        [sys.executable, "-c", "from swarm.cli import run; run()", "analyze", "disturbance",
         "--rpm", "5400", "--rudder-deg", "6", "--sway-mps", "0.2", "--params", str(path)],
        capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode == 2
    assert "mass.m11_kg" in proc.stderr and "is missing" in proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
