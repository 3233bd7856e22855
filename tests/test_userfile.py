"""The one reader of user TOML files: each check names the file, the key and the problem."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from formation_config.errors import FormationFileError
from formation_config.fileformat import load_formation
from sim_harness.scenarios import ScenarioFileError, load_scenario
from vessel.errors import InputError, ParameterFileError, UserFileError
from vessel.hw.config import HardwareFileError, load_hardware
from vessel.model.params import load_params
from vessel.userfile import TomlReader, parse_user_toml, read_user_file

SOURCE = "lake/boat.toml"
EXAMPLE = Path(__file__).resolve().parents[1] / "formation_config" / "examples" / "paper-straight.toml"
PAPER_BOAT = (Path(__file__).resolve().parents[1] / "vessel" / "data" / "paper_boat.toml").read_text()


def _problem(call, key):
    """Run `call`, which must fail on `key`; return the problem it states."""
    with pytest.raises(UserFileError) as info:
        call()
    error = info.value
    assert isinstance(error, InputError) and isinstance(error, ValueError)
    assert (error.path, error.key) == (SOURCE, key)
    assert str(error) == f"key '{key}' in file '{SOURCE}' {error.problem}"
    assert "\n" not in str(error) and error.problem.endswith((".", "?"))
    return error.problem


@pytest.fixture
def reader():
    return TomlReader(SOURCE)


DOC = {"n": 2, "x": 1.5, "flag": True, "word": "left", "empty": "", "xs": [1, 2.5], "t": {"a": 1},
       "arr": [{"a": 1}, {"a": 2}], "nan": math.nan, "inf": math.inf}


def test_valid_values_are_returned_typed(reader):
    assert reader.number(DOC, "n") == 2.0 and isinstance(reader.number(DOC, "n"), float)
    assert reader.number(DOC, "absent", "", 7) == 7.0
    assert reader.positive(DOC, "x") == 1.5
    assert reader.number(DOC, "x", at_least=1.5, at_most=1.5) == 1.5
    assert reader.integer(DOC, "n", at_least=0, at_most=2) == 2
    assert reader.integer({"b": 9600}, "b", "", at_least=300, at_most=4_000_000) == 9600
    assert reader.boolean(DOC, "flag") is True and reader.boolean(DOC, "absent", "", False) is False
    assert reader.string(DOC, "word", choices=("left", "right")) == "left"
    assert reader.string(DOC, "empty") == ""
    assert reader.numbers(DOC, "xs") == [1.0, 2.5] and reader.numbers(DOC, "absent", "", (1, 2)) == [1.0, 2.0]
    assert reader.table(DOC, "t", keys=("a",)) == {"a": 1} and reader.table(DOC, "absent") == {}
    assert reader.tables(DOC, "arr") == [{"a": 1}, {"a": 2}] and reader.tables(DOC, "absent") == []
    reader.only(DOC, tuple(DOC))


@pytest.mark.parametrize(
    ("check", "key", "problem"),
    [
        (lambda r: r.number(DOC, "absent", "sec."), "sec.absent", "is missing."),
        (lambda r: r.number(DOC, "word"), "word", "must be a number, not 'left'."),
        (lambda r: r.number(DOC, "flag"), "flag", "must be a number, not True."),
        (lambda r: r.number(DOC, "nan"), "nan", "must be finite, not nan."),
        (lambda r: r.number(DOC, "inf", "", at_most=1.0), "inf", "must be finite, not inf."),
        (lambda r: r.number(DOC, "x", at_least=2), "x", "is 1.5 but must be at least 2."),
        (lambda r: r.number(DOC, "x", greater_than=1.5), "x", "is 1.5 but must be greater than 1.5."),
        (lambda r: r.number(DOC, "x", at_most=0.99), "x", "is 1.5 but must be at most 0.99."),
        (lambda r: r.number(DOC, "x", below=1.5), "x", "is 1.5 but must be below 1.5."),
        (lambda r: r.positive({"p": 0}, "p"), "p", "is 0 but must be greater than 0."),
        (lambda r: r.integer(DOC, "x"), "x", "must be a whole number, not 1.5."),
        (lambda r: r.integer(DOC, "flag"), "flag", "must be a whole number, not True."),
        (lambda r: r.integer({"b": 5_000_000}, "b", "nav.", at_most=4_000_000), "nav.b",
         "is 5000000 but must be at most 4000000."),
        (lambda r: r.boolean(DOC, "n"), "n", "must be true or false, not 2."),
        (lambda r: r.string(DOC, "n"), "n", "must be a string, not 2."),
        (lambda r: r.string(DOC, "empty", "", empty=False), "empty", "must not be empty."),
        (lambda r: r.string(DOC, "word", "f.", choices=("l-psi", "l-l")), "f.word",
         "is 'left' but must be 'l-psi' or 'l-l'."),
        (lambda r: r.string(DOC, "word", "", choices=("a", "b", "c")), "word",
         "is 'left' but must be 'a', 'b' or 'c'."),
        (lambda r: r.numbers(DOC, "word"), "word", "must be a list of finite numbers, not 'left'."),
        (lambda r: r.numbers({"v": [1, True]}, "v"), "v", "must be a list of finite numbers, not [1, True]."),
        (lambda r: r.numbers({"v": [1, math.nan]}, "v"), "v", "must be a list of finite numbers, not [1, nan]."),
        (lambda r: r.table(DOC, "n", "card."), "card.n", "must be a table, not 2."),
        (lambda r: r.table(DOC, "t", "card.", keys=("b",)), "card.t.a", "is not a known key; known keys: b."),
        (lambda r: r.tables(DOC, "t"), "t", "must be an array of tables ([[t]])."),
        (lambda r: r.tables({"xs": [1]}, "xs"), "xs", "must be an array of tables ([[xs]])."),
    ],
)
def test_each_check_raises_the_file_error_naming_file_and_key(reader, check, key, problem):
    assert _problem(lambda: check(reader), key) == problem


def test_unknown_keys_get_a_did_you_mean_or_the_known_keys(reader):
    assert _problem(lambda: reader.only({"rate_hzz": 1}, ("fleet", "rate_hz")), "rate_hzz") == (
        "is not a known key; did you mean 'rate_hz'?")
    assert _problem(lambda: reader.only({"x": 1, "q": 1}, ("x", "lat", "lon"), "origin."), "origin.q") == (
        "is not a known key; known keys: x, lat, lon.")


def test_the_kind_names_the_file_in_the_message():
    for error, kind in ((ParameterFileError, "vessel parameter file"), (HardwareFileError, "hardware file"),
                        (FormationFileError, "formation file"), (ScenarioFileError, "scenario file"),
                        (UserFileError, "file")):
        with pytest.raises(error) as info:
            TomlReader("f.toml", error).number({}, "d_m", "vessels[F1].")
        assert str(info.value) == f"key 'vessels[F1].d_m' in {kind} 'f.toml' is missing."
        assert str(error("f.toml", None, "does not exist.")) == f"{kind} 'f.toml' does not exist."
        assert issubclass(error, UserFileError) and issubclass(error, InputError)


def test_missing_file_unreadable_file_and_invalid_toml(tmp_path):
    with pytest.raises(FormationFileError) as info:
        read_user_file(tmp_path / "absent.toml", FormationFileError)
    assert str(info.value) == f"formation file '{tmp_path / 'absent.toml'}' does not exist."
    assert (info.value.path, info.value.key) == (str(tmp_path / "absent.toml"), None)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(UserFileError, match=r"cannot be read \("):
        read_user_file(binary)
    with pytest.raises(UserFileError, match=r"cannot be read \("):
        read_user_file(tmp_path)  # a directory
    with pytest.raises(ParameterFileError) as info:
        parse_user_toml("[mass\nm11_kg = 7.8\n", "boat.toml", ParameterFileError)
    assert str(info.value).startswith("vessel parameter file 'boat.toml' is not valid TOML (")
    assert info.value.key is None and "\n" not in str(info.value)
    good = tmp_path / "good.toml"
    good.write_text('name = "b"\n[mass]\nm11_kg = 7.8\n')
    assert parse_user_toml(read_user_file(good), str(good)) == {"name": "b", "mass": {"m11_kg": 7.8}}


@pytest.mark.parametrize(
    ("load", "error", "text", "key", "problem"),
    [
        (load_params, ParameterFileError, PAPER_BOAT.replace("m22_kg = 8.4\n", ""), "mass.m22_kg", "is missing."),
        (load_hardware, HardwareFileError, "[card]\nbaud = 9600.5\n", "card.baud",
         "must be a whole number, not 9600.5."),
        (load_formation, FormationFileError, 'fleet = "x"\nrate_hz = 20.0\nrate = 1\n', "rate",
         "is not a known key; did you mean 'rate_hz'?"),
        (load_scenario, ScenarioFileError, f'formation = "{EXAMPLE}"\n[plant]\nnoise = 1\n', "plant.noise",
         "must be true or false, not 1."),
    ],
)
def test_every_file_format_raises_its_kind_of_the_one_error(tmp_path, load, error, text, key, problem):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(error) as info:
        load(str(path))
    assert isinstance(info.value, UserFileError)
    assert (info.value.path, info.value.key, info.value.problem) == (str(path), key, problem)
    assert str(info.value) == f"key '{key}' in {error.kind} '{path}' {problem}"


@pytest.mark.parametrize(
    ("load", "error", "text", "problems"),
    [
        (load_params, ParameterFileError,
         PAPER_BOAT.replace("m11_kg", "m11_kgg").replace("d11_kg_per_s = 20.7", 'd11_kg_per_s = "x"')
         .replace("max_rpm", "max_rppm"),
         ["key 'mass.m11_kgg' is not a known key; did you mean 'm11_kg'?",
          "key 'damping.d11_kg_per_s' must be a number, not 'x'.",
          "key 'propulsion.max_rppm' is not a known key; did you mean 'max_rpm'?"]),
        (load_hardware, HardwareFileError,
         '[card]\nkeepalive_hzz = 20\nbaud = 9600.5\n[card.rudder]\ncentre_us = 9000\n[nav]\nmax_ages = 1\n',
         ["key 'card.keepalive_hzz' is not a known key; did you mean 'keepalive_hz'?",
          "key 'card.rudder.centre_us' is 9000 but must be at most 2500.",
          "key 'card.baud' must be a whole number, not 9600.5.",
          "key 'nav.max_ages' is not a known key; did you mean 'max_age_s'?"]),
        (load_scenario, ScenarioFileError,
         'formation = "f.toml"\nduraton_s = 10\nseed = "x"\n[environment]\nfrom_deg = "w"\n[plant]\nnoise = 1\n',
         ["key 'duraton_s' is not a known key; did you mean 'duration_s'?",
          "key 'environment.from_deg' must be a number, not 'w'.",
          "key 'plant.noise' must be true or false, not 1.",
          "key 'seed' must be a whole number, not 'x'.",
          "formation file '{dir}/f.toml' does not exist."]),
    ],
    ids=["params", "hardware", "scenario"],
)
def test_every_file_format_names_all_its_problems_at_once(tmp_path, load, error, text, problems):
    """Problems in several tables of one file, of several kinds (an unknown key, a wrong type, a
    value out of range, a file it names): one error, a line for each, every line with its key."""
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(error) as info:
        load(str(path))
    lines = str(info.value).splitlines()
    assert lines[0] == f"{error.kind} '{path}' has {len(problems)} problems:"
    assert lines[1:] == [f"  {p.format(dir=tmp_path)}" for p in problems]
