"""The formation editor and the errors of formation files: keys added in a row, edits that `check`
refuses, the keys `set --help` lists, and every problem of a file reported at once."""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path

import pytest

from formation_config import editor
from formation_config.errors import FormationFileError
from formation_config.fileformat import load_formation, parse_formation
from swarm.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "formation_config" / "examples"

# Keys a vessel does not have in wedge-7.toml, each with a value `check` accepts.
NEW_VESSEL_KEYS = [("d_m", 2.5), ("lambda_per_s", 0.25), ("phi_mps", 0.3), ("eta_mps2", 1.5),
                   ("max_speed_mps", 0.9)]


@pytest.fixture()
def wedge(tmp_path):
    path = tmp_path / "r.toml"
    shutil.copy(EXAMPLES / "wedge-7.toml", path)
    return path


@pytest.mark.parametrize("vessel", ["F1", "F4", "F7"])  # first, middle and last [[vessels]]
def test_new_keys_in_a_row_on_one_vessel_keep_the_file_valid(wedge, capsys, vessel):
    original = tomllib.loads(wedge.read_text())
    comments = [line for line in wedge.read_text().splitlines() if line.startswith("#")]
    index = [v["id"] for v in original["vessels"]].index(vessel)
    expected = dict(original["vessels"][index])
    for key, value in NEW_VESSEL_KEYS:
        assert main(["formation", "set", str(wedge), f"{vessel}.{key}={value}"]) == 0, key
        capsys.readouterr()
        text = wedge.read_text()
        data = tomllib.loads(text)  # valid TOML after every edit
        expected[key] = value
        assert data["vessels"][index] == expected
        others = [v for k, v in enumerate(data["vessels"]) if k != index]
        assert others == [v for k, v in enumerate(original["vessels"]) if k != index]
        assert data["leaders"] == original["leaders"] and data["defaults"] == original["defaults"]
    assert [line for line in text.splitlines() if line.startswith("#")] == comments
    # Round trip: read and written again it is the same text, and it reads as the values set.
    copy = wedge.with_name("copy.toml")
    editor.save_document(editor.read_document(wedge), copy)
    assert copy.read_text() == text
    settings = load_formation(wedge).vessel(vessel).settings
    assert (settings.d_m, settings.lambda_per_s, settings.phi_mps, settings.eta_mps2,
            settings.max_speed_mps) == tuple(value for _, value in NEW_VESSEL_KEYS)


def test_new_keys_on_leaders_tables_and_nested_values(wedge, capsys):
    steps = [["L1.ramp_s=4"], ["L2.ramp_s=4"], ["F2.follow.side=\"right\""],
             ["checks.min_separation_m=0.8"], ["checks.horizon_s=60"], ["F2.rudder_limit_deg=25"],
             ["F2.max_disturbance_n=[3, 3]"], ["origin.lat=48.5", "origin.lon=9.1"]]
    for step in steps:
        assert main(["formation", "set", str(wedge), *step]) == 0, step
        capsys.readouterr()
        tomllib.loads(wedge.read_text())
    data = tomllib.loads(wedge.read_text())
    assert [leader["ramp_s"] for leader in data["leaders"]] == [4, 4]
    assert data["checks"] == {"min_separation_m": 0.8, "horizon_s": 60}
    assert data["origin"] == {"lat": 48.5, "lon": 9.1}
    assert data["vessels"][1]["max_disturbance_n"] == [3, 3]
    formation = load_formation(wedge)
    assert formation.origin == (48.5, 9.1) and formation.checks.min_separation_m == 0.8
    assert formation.vessel("F2").settings.max_disturbance_n == (3.0, 3.0, 0.0)


@pytest.mark.parametrize(
    ("assignment", "phrases"),
    [
        ("F1.d_m=-1", ["F1.d_m=-1", "control-point distance d = -1 m"]),
        ("F4.d_m=0.23", ["F4.d_m=0.23", "singular band"]),
        ("F3.follow.l_m=[1, 1]", ["F3.follow.l_m=[1, 1]", "collinear"]),
    ],
)
def test_set_refuses_what_check_calls_an_error(wedge, capsys, assignment, phrases):
    before = wedge.read_bytes()
    assert main(["formation", "set", str(wedge), assignment]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"swarm: error: cannot set {assignment} in '{wedge}': ")
    assert all(p in err for p in phrases) and err.count("\n") == 1 and "Traceback" not in err
    assert wedge.read_bytes() == before
    assert [p.name for p in wedge.parent.iterdir()] == ["r.toml"]  # no temporary left
    # The same value written by hand is what `check` reports as an error (exit 1).
    owner, rest = assignment.split(".", 1)
    key, value = rest.split("=", 1)
    data = tomllib.loads(before.decode())
    vessel = next(v for v in data["vessels"] if v["id"] == owner)
    if key.startswith("follow."):
        vessel["follow"][key.split(".")[1]] = tomllib.loads(f"v = {value}")["v"]
    else:
        vessel[key] = tomllib.loads(f"v = {value}")["v"]
    from formation_config.checks import check_formation, has_errors
    from formation_config.fileformat import formation_from_mapping

    assert has_errors(check_formation(formation_from_mapping(data, str(wedge))))


def test_set_names_only_the_assignment_at_fault(wedge, capsys):
    assert main(["formation", "set", str(wedge), "F2.phi_mps=0.3", "F5.d_m=-2"]) == 2
    err = capsys.readouterr().err
    assert "cannot set F5.d_m=-2 in" in err and "F2.phi_mps" not in err


def test_set_and_remove_name_the_file_and_every_assignment_they_cannot_make(wedge, capsys):
    before = wedge.read_bytes()
    assert main(["formation", "set", str(wedge), "F9.d_m=2", "F1.d_m", "F1.id=F8", "F2.d_m=2.5"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"swarm: error: cannot set 3 of the assignments in '{wedge}' (the file is unchanged):",
        "  F9.d_m=2: there is no leader or vessel 'F9' in this formation",
        "  F1.d_m: 'F1.d_m' is not of the form ID.key=value",
        "  F1.id=F8: ids cannot be changed with set; remove and add the node instead"]
    assert main(["formation", "set", str(wedge), "F9.d_m=2"]) == 2
    assert capsys.readouterr().err == (f"swarm: error: cannot set F9.d_m=2 in '{wedge}': there is no leader or "
                                       "vessel 'F9' in this formation; the file is unchanged\n")
    assert main(["formation", "remove", str(wedge), "F9"]) == 2
    assert capsys.readouterr().err == f"swarm: error: formation file '{wedge}' has no leader or vessel 'F9'\n"
    assert wedge.read_bytes() == before



def test_a_top_table_is_set_whole_and_a_top_key_without_an_owner_is_named(wedge, capsys):
    assert main(["formation", "set", str(wedge), "origin={lat=47.28, lon=8.56}"]) == 0
    assert load_formation(wedge).origin is not None
    capsys.readouterr()
    before = wedge.read_bytes()
    assert main(["formation", "set", str(wedge), "origin=3"]) == 2
    assert "'origin' is a table: write origin={key=value, ...} or origin.key=value" in capsys.readouterr().err
    assert main(["formation", "set", str(wedge), "speed_mps=3"]) == 2
    err = capsys.readouterr().err
    assert "'speed_mps' is not a key of the file's top (fleet, " in err and "ID.speed_mps=..." in err
    assert wedge.read_bytes() == before


def test_add_vessel_and_add_leader_refuse_what_check_calls_an_error(wedge, capsys):
    before = wedge.read_bytes()
    assert main(["formation", "add-vessel", str(wedge), "--id", "F8", "--follow", "F1", "--l", "0.5",
                 "--psi-deg", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"swarm: error: cannot add F8 in '{wedge}': ") and "the file is unchanged" in err
    assert wedge.read_bytes() == before
    assert main(["formation", "add-vessel", str(wedge), "--id", "F8", "--follow", "F7", "--l", "6",
                 "--psi-deg", "180"]) == 0
    assert "check: 0 errors" in capsys.readouterr().out
    assert [v.id for v in load_formation(wedge).vessels][-1] == "F8"


def test_check_json_of_an_unreadable_file_is_json(tmp_path, capsys):
    import json

    bad = tmp_path / "bad.toml"
    bad.write_text("garbage [[[\n")
    assert main(["formation", "check", str(bad), "--json"]) == 2
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is False and out["readable"] is False and "is not valid TOML" in out["error"]
    assert main(["formation", "check", str(tmp_path / "none.toml"), "--json"]) == 2
    assert "does not exist" in json.loads(capsys.readouterr().out)["error"]

# --- every problem of a file at once ---------------------------------------------------------------

MISSPELT = """\
fleet = "lake"
rate_hz = 20.0
fleeet = "x"

[defaults]
dm = 2.0
phi_mps = "fast"

[[leaders]]
id = "L1"
trajectory = "line"
sped_mps = 0.5
start = { x_m = 3.5, y_m = 0.0 }

[[vessels]]
id = "F1"
follow = { scheme = "l-psi", leader = "L1", l_m = 3.0, psi_deg = 180.0, sidee = "left" }
lamda_per_s = 0.2

[[vessels]]
id = "F2"
follow = { scheme = "l-psi", leader = "F1", l_m = 3.0, psi_deg = 180.0 }
d_m = "far"
"""

# (key, problem) of each mistake above, in file order.
MISTAKES = [
    ("fleeet", "is not a known key; did you mean 'fleet'?"),
    ("defaults.dm", "is not a known key; did you mean 'd_m'?"),
    ("defaults.phi_mps", "must be a number, not 'fast'."),
    ("leaders[L1].sped_mps", "is not a known key; did you mean 'speed_mps'?"),
    ("vessels[F1].lamda_per_s", "is not a known key; did you mean 'lambda_per_s'?"),
    ("vessels[F1].follow.sidee", "is not a known key; did you mean 'side'?"),
    ("vessels[F2].d_m", "must be a number, not 'far'."),
]


def test_a_file_error_lists_every_problem_with_its_key(tmp_path, capsys):
    path = tmp_path / "lake.toml"
    path.write_text(MISSPELT)
    with pytest.raises(FormationFileError) as info:
        parse_formation(MISSPELT, str(path))
    lines = str(info.value).splitlines()
    assert lines[0] == f"formation file '{path}' has {len(MISTAKES)} problems:"
    assert lines[1:] == [f"  key '{key}' {problem}" for key, problem in MISTAKES]
    for argv in (["formation", "check", str(path)], ["sim", "run", str(path)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err == f"swarm: error: {info.value}\n"
    # Fixed one by one, the list shrinks to the one problem left, reported as a single sentence.
    text = MISSPELT
    for (key, _), (wrong, right) in zip(MISTAKES[:-1], [
            ('fleeet = "x"\n', ""), ("dm = 2.0\n", ""), ('phi_mps = "fast"\n', ""),
            ("sped_mps", "speed_mps"), ("lamda_per_s", "lambda_per_s"), (', sidee = "left"', "")],
            strict=True):
        with pytest.raises(FormationFileError) as info:
            parse_formation(text, "f.toml")
        assert f"'{key}'" in str(info.value)
        text = text.replace(wrong, right)
    with pytest.raises(FormationFileError) as info:
        parse_formation(text, "f.toml")
    assert str(info.value) == "key 'vessels[F2].d_m' in formation file 'f.toml' must be a number, not 'far'."
    assert (info.value.key, info.value.problem) == ("vessels[F2].d_m", "must be a number, not 'far'.")
    assert len(parse_formation(text.replace('d_m = "far"', "d_m = 2.0"), "f.toml").vessels) == 2


def test_several_unknown_keys_of_one_table_in_any_file(tmp_path):
    """Every file format reads its tables with the same reader: a parameter file with two
    misspelt keys names both."""
    from vessel.errors import ParameterFileError
    from vessel.model.params import load_params

    source = Path(__file__).resolve().parents[1] / "vessel" / "data" / "paper_boat.toml"
    path = tmp_path / "boat.toml"
    path.write_text(source.read_text().replace("m11_kg", "m11_kgg").replace("m22_kg", "m22kg"))
    with pytest.raises(ParameterFileError) as info:
        load_params(path)
    assert str(info.value).splitlines() == [
        f"vessel parameter file '{path}' has 2 problems:",
        "  key 'mass.m11_kgg' is not a known key; did you mean 'm11_kg'?",
        "  key 'mass.m22kg' is not a known key; did you mean 'm22_kg'?"]


# --- set --help --------------------------------------------------------------------------------------


def _leaf_keys(table, prefix=""):
    """Every key of a parsed table, dotted: "start.x_m"."""
    for key, value in table.items():
        if isinstance(value, dict):
            yield from _leaf_keys(value, f"{prefix}{key}.")
        else:
            yield prefix + key


def test_set_help_lists_every_key_of_the_examples_and_the_documented_file(capsys):
    assert main(["formation", "set", "--help"]) == 0
    text = capsys.readouterr().out
    lines = text[text.index("keys (see"):].replace("\n      ", " ").splitlines()
    groups = {}  # the title of each line of keys: the keys it lists
    for line in lines[1:]:
        if line.startswith("  ") and ": " in line:
            title, keys = line.strip().split(": ", 1)
            groups[title] = set(keys.split(", "))
    assert lines[1] == ("  fleet=..., rate_hz=..., repair_delay_s=..., telemetry_hz=..., stale_periods=..., "
                        "link_latency_s=...")
    assert {f'ID.KEY of a leader, trajectory = "{kind}"' for kind in ("line", "circle", "zigzag",
                                                                       "waypoints")} <= set(groups)
    documented = Path(__file__).resolve().parents[1] / "docs" / "formation-format.md"
    block = documented.read_text().split("```toml\n", 1)[1].split("```", 1)[0]
    sources = [tomllib.loads(block)] + [tomllib.loads(p.read_text()) for p in EXAMPLES.glob("*.toml")]
    seen = 0
    for data in sources:
        for table in ("defaults", "checks", "origin"):
            title = "defaults.KEY, and ID.KEY of a vessel" if table == "defaults" else f"{table}.KEY"
            for key in data.get(table, {}):
                assert key in groups[title], (table, key)
                seen += 1
        for leader in data.get("leaders", []):
            for dotted in _leaf_keys(leader):
                where, _, key = dotted.rpartition(".")
                title = ("ID.start.KEY of a leader" if where == "start" else
                         f'ID.KEY of a leader, trajectory = "{leader["trajectory"]}"')
                assert key in ("id", "trajectory", "boat") or key in groups[title], dotted
                seen += 1
        for vessel in data.get("vessels", []):
            for dotted in _leaf_keys(vessel):
                where, _, key = dotted.rpartition(".")
                title = "ID.follow.KEY of a vessel" if where == "follow" else "defaults.KEY, and ID.KEY of a vessel"
                assert key == "id" or key in groups[title], dotted
                seen += 1
    assert seen > 100  # the examples and the documented file did have keys to look up
