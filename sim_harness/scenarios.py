"""Scenarios: a formation, its environment, the plant, the run length.

Built-ins reproduce the paper's field tests (Sect. 7) with their estimated disturbances from the
West (eq 50-53): `paper-straight` 4.2 N, `paper-circle` 9.0 N, `paper-zigzag` 0.8 N. A scenario file
is TOML:

    formation = "fleet.toml"        # relative to the scenario file
    duration_s = 120.0
    seed = 1
    [environment]                   # keys of EnvironmentSpec
    disturbance_n = 4.2
    from_deg = 270.0
    [plant]
    perturbation = "worst"          # worst | random | nominal
    noise = true

A plain formation file is a scenario too, with no disturbance and the defaults below.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from formation_config.errors import FormationFileError
from formation_config.fileformat import TOP_KEYS, load_formation, parse_formation
from formation_config.model import Formation
from sim_harness.environment import EnvironmentSpec, Event
from sim_harness.plant import Perturbation
from vessel.userfile import read_user_file

BUILT_INS: dict[str, tuple[str, float, float]] = {
    # name: (bundled formation, disturbance [N] from the West, duration [s])
    "paper-straight": ("paper-straight.toml", 4.2, 120.0),
    "paper-circle": ("paper-circle.toml", 9.0, 80.0),  # the lead-in and one full circle
    "paper-zigzag": ("paper-zigzag.toml", 0.8, 120.0),
}
SCENARIO_KEYS = ("formation", "duration_s", "seed", "environment", "plant", "events")
PLANT_KEYS = ("perturbation", "noise")


@dataclass(frozen=True, slots=True)
class Scenario:
    name: str
    formation: Formation
    environment: EnvironmentSpec
    duration_s: float = 120.0
    seed: int = 1
    perturbation: Perturbation = "worst"
    noise: bool = True
    events: tuple[Event, ...] = ()


EVENT_ENVIRONMENT_KEYS = ("disturbance_n", "from_deg", "current_mps", "current_to_deg", "gust_fraction",
                          "wave_fraction")


def _events(path: Path, raw: Any, formation: Formation) -> tuple[Event, ...]:
    """[[events]]: each `at_s` and either `kill = "ID"` or environment keys with new values."""
    if not isinstance(raw, list) or not all(isinstance(e, dict) for e in raw):
        raise _fail(path, "events", "must be an array of tables ([[events]]).")
    vessels = {v.id for v in formation.vessels}
    out = []
    for k, table in enumerate(raw):
        where = f"events[{k}]"
        at = table.get("at_s")
        if isinstance(at, bool) or not isinstance(at, int | float) or not 0.0 <= at < 1e6:
            raise _fail(path, f"{where}.at_s", f"must be a time in seconds, not {at!r}.")
        kill = table.get("kill")
        changes = []
        for key, value in table.items():
            if key in ("at_s", "kill"):
                continue
            if key not in EVENT_ENVIRONMENT_KEYS:
                allowed = ", ".join(EVENT_ENVIRONMENT_KEYS)
                raise _fail(path, f"{where}.{key}", f"is not an event key; use kill or {allowed}.")
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise _fail(path, f"{where}.{key}", f"must be a number, not {value!r}.")
            changes.append((key, float(value)))
        if kill is not None and (not isinstance(kill, str) or kill not in vessels):
            raise _fail(path, f"{where}.kill", f"names {kill!r}, which is not a vessel of the formation.")
        if (kill is None) == (not changes):
            raise _fail(path, where, "needs either kill = ID or environment changes, not both or neither.")
        out.append(Event(float(at), kill, tuple(changes)))
    return tuple(sorted(out, key=lambda e: e.at_s))


def bundled_formation(file_name: str) -> Formation:
    text = resources.files("formation_config").joinpath(f"examples/{file_name}").read_text("utf-8")
    return parse_formation(text, f"formation_config/examples/{file_name}")


def built_in(name: str) -> Scenario:
    file_name, force, duration = BUILT_INS[name]
    return Scenario(name, bundled_formation(file_name),
                    EnvironmentSpec(disturbance_n=force, from_deg=270.0), duration)


def _fail(path: Path, key: str | None, problem: str) -> FormationFileError:
    return FormationFileError(str(path), key, problem)


def load_scenario(name_or_path: str) -> Scenario:
    """A built-in by name, a scenario file, or a formation file."""
    if name_or_path in BUILT_INS:
        return built_in(name_or_path)
    path = Path(name_or_path)
    text = read_user_file(path, FormationFileError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _fail(path, None, f"is not valid TOML ({exc}).") from exc
    if "formation" not in data:
        return Scenario(path.stem, load_formation(path), EnvironmentSpec())
    for key in data:
        if key not in SCENARIO_KEYS:
            hint = " (is this a formation file with a stray 'formation' key?)" if key in TOP_KEYS else ""
            raise _fail(path, key, f"is not a scenario key; use {', '.join(SCENARIO_KEYS)}{hint}.")
    env_table: Any = data.get("environment", {})
    allowed = {f.name for f in fields(EnvironmentSpec)}
    if not isinstance(env_table, dict):
        raise _fail(path, "environment", "must be a table.")
    env = EnvironmentSpec()
    for key, value in env_table.items():
        if key not in allowed:
            raise _fail(path, f"environment.{key}", f"is not a known key; use {', '.join(sorted(allowed))}.")
        if key == "wave_periods_s":
            if not isinstance(value, list) or not all(isinstance(v, int | float) for v in value):
                raise _fail(path, f"environment.{key}", "must be a list of numbers.")
            value = tuple(float(v) for v in value)
        elif isinstance(value, bool) or not isinstance(value, int | float):
            raise _fail(path, f"environment.{key}", f"must be a number, not {value!r}.")
        env = replace(env, **{key: value})
    plant: Any = data.get("plant", {})
    if not isinstance(plant, dict):
        raise _fail(path, "plant", "must be a table.")
    for key in plant:
        if key not in PLANT_KEYS:
            raise _fail(path, f"plant.{key}", f"is not a known key; use {', '.join(PLANT_KEYS)}.")
    perturbation = plant.get("perturbation", "worst")
    if perturbation not in ("worst", "random", "nominal"):
        raise _fail(path, "plant.perturbation", f"is {perturbation!r}; use worst, random or nominal.")
    noise = plant.get("noise", True)
    if not isinstance(noise, bool):
        raise _fail(path, "plant.noise", f"must be true or false, not {noise!r}.")
    duration = data.get("duration_s", 120.0)
    seed = data.get("seed", 1)
    if isinstance(duration, bool) or not isinstance(duration, int | float) or duration <= 0:
        raise _fail(path, "duration_s", f"must be a positive number, not {duration!r}.")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise _fail(path, "seed", f"must be an integer, not {seed!r}.")
    formation_path = Path(str(data["formation"]))
    formation = load_formation(formation_path if formation_path.is_absolute()
                               else path.parent / formation_path)
    events = _events(path, data.get("events", []), formation)
    return Scenario(path.stem, formation, env, float(duration), seed, perturbation, noise, events)


