"""Formation files: reading, errors, round trips, and the editor commands."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from formation_config.errors import FormationFileError
from formation_config.fileformat import load_formation, parse_formation
from swarm.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "formation_config" / "examples"

HAND_WRITTEN = """\
# Our lake test, written by hand.
fleet = "lake"   # the fleet name
rate_hz = 20.0

[defaults]
d_m = 2.0        # Table 4

# The virtual leaders.
[[leaders]]
id = "L1"
trajectory = "line"
speed_mps = 0.5
start = { x_m = 3.5, y_m = -0.75 }

[[leaders]]
id = "L2"
trajectory = "line"
speed_mps = 0.5
start = { x_m = 3.5, y_m = 0.75 }

[[vessels]]
id = "F1"   # the boat with the yellow stripe
follow = { scheme = "l-l", leaders = ["L1", "L2"], l_m = [1.677, 1.677], side = "right" }
"""


def summary(formation):
    """Everything that defines the graph, comparable across loads."""
    t = np.linspace(0.0, 60.0, 7)
    leaders = [(n.id, n.trajectory.kind, tuple(np.round(n.trajectory.sample(t).x, 12)),
                tuple(np.round(n.trajectory.sample(t).y, 12))) for n in formation.leaders]
    return (formation.fleet, formation.rate_hz, formation.origin, formation.checks, leaders,
            [(v.id, v.follow, v.settings) for v in formation.vessels])


@pytest.fixture()
def hand(tmp_path):
    path = tmp_path / "lake.toml"
    path.write_text(HAND_WRITTEN)
    return path


@pytest.mark.parametrize("name", ["paper-straight", "paper-circle", "paper-zigzag", "wedge-7"])
def test_examples_pass_check(name, capsys):
    assert main(["formation", "check", str(EXAMPLES / f"{name}.toml")]) == 0
    assert "ok" in capsys.readouterr().out


def test_load_save_load_is_the_same_graph(tmp_path):
    from formation_config import editor

    for name in ("paper-straight", "paper-circle", "paper-zigzag", "wedge-7"):
        source = EXAMPLES / f"{name}.toml"
        copy = tmp_path / f"{name}.toml"
        editor.save_document(editor.read_document(source), copy)
        assert copy.read_text() == source.read_text()
        assert summary(load_formation(copy)) == summary(load_formation(source))


def test_editor_keeps_comments_and_key_order(hand, capsys):
    assert main(["formation", "add-vessel", str(hand), "--id", "F2", "--follow", "F1", "--l", "3",
                 "--psi-deg", "150"]) == 0
    assert main(["formation", "set", str(hand), "F1.d_m=2.5", "defaults.phi_mps=0.1"]) == 0
    text = hand.read_text()
    for comment in ("# Our lake test, written by hand.", "# the fleet name", "# Table 4",
                    "# The virtual leaders.", "# the boat with the yellow stripe"):
        assert comment in text
    # Keys keep their order: trajectory before speed before start, as written.
    l1 = text[text.index('id = "L1"'):]
    assert l1.index("trajectory") < l1.index("speed_mps") < l1.index("start")
    f = load_formation(hand)
    assert [v.id for v in f.vessels] == ["F1", "F2"]
    assert f.vessel("F1").settings.d_m == 2.5 and f.vessel("F2").settings.phi_mps == 0.1
    assert f.vessel("F2").follow.psi_rad == pytest.approx(math.radians(150))


def test_remove_refuses_while_followed_and_reassigns(hand, capsys):
    main(["formation", "add-vessel", str(hand), "--id", "F2", "--follow", "F1", "--l", "3",
          "--psi-deg", "180"])
    before = hand.read_text()
    assert main(["formation", "remove", str(hand), "F1"]) == 2
    assert "F2 follows F1" in capsys.readouterr().err
    assert hand.read_text() == before
    from formation_config.steady import steady_at

    old = steady_at(load_formation(hand), 0.0)["F2"].point
    assert main(["formation", "remove", str(hand), "F1", "--reassign"]) == 0
    f = load_formation(hand)
    assert [v.id for v in f.vessels] == ["F2"] and f.vessel("F2").follow.leaders[0] == "L1"
    assert steady_at(f, 0.0)["F2"].point == pytest.approx(old, abs=1e-3)
    assert "# the fleet name" in hand.read_text()


def test_add_leader_and_new_with_shape(tmp_path, capsys):
    path = tmp_path / "new.toml"
    assert main(["formation", "new", str(path), "--fleet", "x"]) == 0
    assert main(["formation", "add-leader", str(path), "--id", "L1", "--trajectory", "circle",
                 "--speed", "0.5", "--yaw-rate-deg-s", "-3"]) == 0
    assert main(["formation", "add-leader", str(path), "--id", "W", "--trajectory", "waypoints",
                 "--speed", "0.5", "--points", "0,0 30,0 30,30"]) == 0
    f = load_formation(path)
    assert [n.trajectory.kind for n in f.leaders] == ["circle", "waypoints"]
    assert main(["formation", "new", str(path), "--fleet", "x"]) == 2  # exists
    assert main(["formation", "new", str(path), "--fleet", "y", "--shape", "diamond", "--count",
                 "9", "--force"]) == 0
    assert len(load_formation(path).vessels) == 9


def test_show_prints_tree_and_geometry(capsys):
    assert main(["formation", "show", str(EXAMPLES / "wedge-7.toml")]) == 0
    out = capsys.readouterr().out
    assert "L1  virtual leader, line" in out and "`-- F6" in out
    assert "steady formation at t = 0 s" in out and "-9.00" in out


def test_check_json_and_exit_codes(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(HAND_WRITTEN.replace('leaders = ["L1", "L2"]', 'leaders = ["L1", "L9"]'))
    assert main(["formation", "check", str(bad), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] is False
    assert report["findings"][0]["code"] == "structure.unknown-leader"
    assert set(report["findings"][0]) == {"code", "severity", "subject", "message", "hint"}
    assert main(["formation", "check", str(tmp_path / "missing.toml")]) == 2


def test_draw_writes_png(tmp_path, capsys):
    out = tmp_path / "wedge.png"
    assert main(["formation", "draw", str(EXAMPLES / "wedge-7.toml"), "-o", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("text", "phrase"),
    [
        ("fleet = \"x\"\nrate_hz = [", "is not valid TOML"),
        (HAND_WRITTEN.replace("rate_hz", "rate_hzz"), "did you mean 'rate_hz'"),
        (HAND_WRITTEN.replace("speed_mps = 0.5\nstart", "sped_mps = 0.5\nstart", 1),
         "did you mean 'speed_mps'"),
        (HAND_WRITTEN.replace('side = "right"', 'side = "aft"'), "'left' or 'right'"),
        (HAND_WRITTEN.replace("rate_hz = 20.0", 'rate_hz = "fast"'), "must be a number"),
        (HAND_WRITTEN.replace('trajectory = "line"', 'trajectory = "lne"', 1), "did you mean 'line'"),
        (HAND_WRITTEN.replace("d_m = 2.0", "d_m = true"), "must be a number"),
        (HAND_WRITTEN.replace('scheme = "l-l"', 'scheme = "ll"'), "'l-psi' or 'l-l'"),
        (HAND_WRITTEN.replace("rate_hz = 20.0", "rate_hz = 20.0\ntelemetry_hz = 25.0"), "must be at most rate_hz"),
        (HAND_WRITTEN.replace("rate_hz = 20.0", "rate_hz = 20.0\ntelemetry_hz = 0"), "must be greater than 0"),
    ],
)
def test_bad_files_give_one_sentence_and_exit_2(tmp_path, capsys, text, phrase):
    path = tmp_path / "f.toml"
    path.write_text(text)
    with pytest.raises(FormationFileError, match=phrase.replace("(", r"\(")):
        parse_formation(text, str(path))
    for argv in (["formation", "check", str(path)], ["formation", "show", str(path)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert phrase in err and str(path) in err
        assert err.count("\n") == 1 and "Traceback" not in err


def test_failed_edits_leave_the_file_untouched(hand, capsys):
    before = hand.read_bytes()
    attempts = [
        ["formation", "add-vessel", str(hand), "--id", "F1", "--follow", "L1", "--l", "3",
         "--psi-deg", "0"],  # duplicate id
        ["formation", "add-vessel", str(hand), "--id", "F9", "--follow", "Q", "--l", "3",
         "--psi-deg", "0"],  # unknown leader
        ["formation", "add-leader", str(hand), "--id", "L3", "--trajectory", "circle",
         "--speed", "0.5"],  # circle without a yaw rate
        ["formation", "set", str(hand), "F1.d_m=fast"],  # a string where a number belongs
        ["formation", "set", str(hand), "F1.follow.side=aft"],
        ["formation", "set", str(hand), "F7.d_m=2"],
        ["formation", "remove", str(hand), "nobody"],
        ["formation", "add-vessel", str(hand), "--id", "F2", "--follow", "L1,L2", "--l", "3"],
    ]
    for argv in attempts:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("swarm: error: ") and "Traceback" not in err
        assert hand.read_bytes() == before
    assert [p.name for p in hand.parent.iterdir()] == ["lake.toml"]  # no temporary left


def test_rudder_limit_of_the_file_is_the_boats_servo_range():
    """`rudder_limit_deg` replaces the parameter file's servo range for that vessel (the controller
    and a simulated plant both use it); without it the parameter file's range holds."""
    from sim_harness.engine import RunSettings, run
    from tests.formations import base, formation

    doc = base()
    plain = formation(doc)
    assert plain.vessel("F1").settings.params.rudder_limit_rad == pytest.approx(math.radians(30.0))
    doc["vessels"][0]["rudder_limit_deg"] = 5.0
    narrow = formation(doc)
    assert narrow.vessel("F1").settings.params.rudder_limit_rad == pytest.approx(math.radians(5.0))
    s = run(narrow, RunSettings(duration_s=20.0, initial_offset_m=(-1.0, 3.0))).series["F1"]
    assert np.max(np.abs(s["alpha_cmd"])) <= math.radians(5.0) + 1e-12
    assert np.max(np.abs(s["alpha_cmd"])) == pytest.approx(math.radians(5.0))  # it did need the limit


def test_a_file_of_more_vessels_or_leaders_than_the_format_holds_is_refused_in_one_sentence():
    from formation_config.fileformat import MAX_LEADERS, MAX_VESSELS, parse_formation
    from tests.test_floods import big_fleet_text
    from vessel.errors import InputError

    assert len(parse_formation(big_fleet_text(MAX_VESSELS), "most.toml").vessels) == MAX_VESSELS
    with pytest.raises(InputError, match=f"has {MAX_VESSELS + 1} entries: a formation has at most {MAX_VESSELS} "
                                         "vessels"):
        parse_formation(big_fleet_text(MAX_VESSELS + 1), "over.toml")
    leaders = "".join(f'[[leaders]]\nid = "X{k}"\ntrajectory = "line"\nspeed_mps = 0.5\n'
                      f'start = {{ x_m = 0.0, y_m = {3.0 * k} }}\n' for k in range(MAX_LEADERS + 1))
    with pytest.raises(InputError, match=f"at most {MAX_LEADERS} leaders"):
        parse_formation('fleet = "many"\n' + leaders, "leaders.toml")
