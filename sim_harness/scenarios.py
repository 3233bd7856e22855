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
    [[contacts]]                    # other craft on scripted tracks (swarm.core.contact_tracks)
    id = "kayak"
    x_m = 150.0                     # North [m] at t = 0
    y_m = 0.0
    course_deg = 180.0
    speed_mps = 1.0
    manoeuvres = [{ at_s = 60.0, course_deg = 270.0 }]

A plain formation file is a scenario too, with no disturbance and the defaults below.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any, cast

from formation_config.fileformat import TOP_KEYS, load_formation, parse_formation
from formation_config.model import Formation
from sim_harness.engine import RunSettings
from sim_harness.environment import EnvironmentSpec, Event
from sim_harness.plant import Perturbation
from swarm.core.contact_tracks import ScriptedContact, read_tracks
from swarm.wire.keys import SUPERVISOR_ID as SUPERVISOR
from vessel.errors import InputError, UserFileError
from vessel.model.params import VesselParams
from vessel.userfile import NO_TABLE, TomlReader, parse_user_toml, read_user_file

BUILT_INS: dict[str, tuple[str, float, float]] = {
    # name: (bundled formation, disturbance [N] from the West, duration [s])
    "paper-straight": ("paper-straight.toml", 4.2, 120.0),
    "paper-circle": ("paper-circle.toml", 9.0, 80.0),  # the lead-in and one full circle
    "paper-zigzag": ("paper-zigzag.toml", 0.8, 120.0),
}
SCENARIO_KEYS = ("formation", "duration_s", "seed", "environment", "plant", "events", "starts", "contacts")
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
    starts: tuple[tuple[str, float, float], ...] = ()  # (id, ahead, right) [m]: a vessel started off its place
    contacts: tuple[ScriptedContact, ...] = ()  # other craft on scripted tracks ([[contacts]])


EVENT_ENVIRONMENT_KEYS = ("disturbance_n", "from_deg", "current_mps", "current_to_deg", "gust_fraction",
                          "wave_fraction")


class ScenarioFileError(UserFileError):
    """A scenario file cannot be used (the formation it names raises `FormationFileError`)."""

    kind = "scenario file"


def _events(reader: TomlReader, data: Mapping[str, Any], formation: Formation, base: Path) -> tuple[Event, ...]:
    """[[events]]: each `at_s` and one of `kill = "ID"` (a vessel, or "supervisor"), `restart = "ID"`
    (a killed vessel's computer comes back), `cut = "ID"`,
    `heal = "ID"`, `apply = "FILE"` (a new version of the formation, relative to the scenario file),
    or environment keys with new values."""
    vessels = {v.id for v in formation.vessels}
    nodes = vessels | {x.id for x in formation.leaders}
    out = []
    for k, table in enumerate(reader.tables(data, "events")):
        with reader.gather():  # each on its own: every bad one is named
            where = f"events[{k}]."
            allowed = ("at_s", "kill", "restart", "cut", "heal", "apply", *EVENT_ENVIRONMENT_KEYS)
            reader.only(table, allowed, where)
            if any(key not in allowed for key in table):
                continue  # named as unknown; what the event meant cannot be told
            at = reader.number(table, "at_s", where, at_least=0.0, below=1_000_000)
            changes = tuple((key, reader.number(table, key, where)) for key in table if key in EVENT_ENVIRONMENT_KEYS)
            kill = reader.string(table, "kill", where) if "kill" in table else None
            if kill is not None and kill not in vessels | {SUPERVISOR}:
                raise reader.fail(f"{where}kill", f"names {kill!r}, which is neither a vessel of the formation nor "
                                                  f"'{SUPERVISOR}'.")
            restart = reader.string(table, "restart", where) if "restart" in table else None
            if restart is not None and restart not in vessels:
                raise reader.fail(f"{where}restart", f"names {restart!r}, which is not a vessel of the formation.")
            applied = None
            if "apply" in table:
                name = Path(reader.string(table, "apply", where))
                applied = load_formation(name if name.is_absolute() else base / name)
                if applied.fleet != formation.fleet:
                    raise reader.fail(f"{where}apply", f"is a formation of fleet '{applied.fleet}', not "
                                                       f"'{formation.fleet}'.")
            links = {key: reader.string(table, key, where) for key in ("cut", "heal") if key in table}
            for key, node in links.items():
                if node not in nodes:
                    raise reader.fail(f"{where}{key}", f"names {node!r}, which is not a node of the formation.")
            if sum((kill is not None, restart is not None, bool(changes), bool(links), applied is not None)) != 1 \
                    or len(links) > 1:
                raise reader.fail(f"events[{k}]", "needs exactly one of kill = ID, restart = ID, cut = ID, heal = ID, "
                                                  "apply = FILE or environment changes.")
            out.append(Event(at, kill, changes, restart=restart, apply=applied, cut=links.get("cut"),
                             heal=links.get("heal")))
    return tuple(sorted(out, key=lambda e: e.at_s))


def _starts(reader: TomlReader, data: Mapping[str, Any], formation: Formation) -> tuple[tuple[str, float, float], ...]:
    """[[starts]]: `id` (a vessel) started `ahead_m` ahead of and `right_m` to the right of its place in
    the steady formation at t = 0, instead of the default 1 m behind and 0.5 m to the right."""
    vessels = {v.id for v in formation.vessels}
    out: dict[str, tuple[str, float, float]] = {}
    for k, table in enumerate(reader.tables(data, "starts")):
        with reader.gather():  # each on its own: every bad one is named
            where = f"starts[{k}]."
            reader.only(table, ("id", "ahead_m", "right_m"), where)
            vid = reader.string(table, "id", where)
            if vid not in vessels:
                raise reader.fail(f"{where}id", f"names {vid!r}, which is not a vessel of the formation.")
            if vid in out:
                raise reader.fail(f"{where}id", f"names {vid!r} a second time.")
            out[vid] = (vid, reader.number(table, "ahead_m", where, 0.0, at_least=-1000.0, below=1000.0),
                        reader.number(table, "right_m", where, 0.0, at_least=-1000.0, below=1000.0))
    return tuple(out.values())


def bundled_formation(file_name: str) -> Formation:
    text = resources.files("formation_config").joinpath(f"examples/{file_name}").read_text("utf-8")
    return parse_formation(text, f"formation_config/examples/{file_name}")


def _nearest_built_ins(name: str) -> str:
    """"; did you mean 'paper-straight'?" for the built-ins closest to `name` (difflib's ratio at
    least 0.6 and within 0.1 of the best), else the list of them."""
    score = {b: difflib.SequenceMatcher(None, Path(name).stem, b).ratio() for b in BUILT_INS}
    best = max(score.values())
    close = sorted((b for b in BUILT_INS if score[b] >= max(0.6, best - 0.1)), key=lambda b: -score[b])
    if close:
        return f"; did you mean {' or '.join(repr(c) for c in close)}?"
    return f"; the built-ins are {', '.join(BUILT_INS)}"


def built_in(name: str) -> Scenario:
    file_name, force, duration = BUILT_INS[name]
    return Scenario(name, bundled_formation(file_name),
                    EnvironmentSpec(disturbance_n=force, from_deg=270.0), duration)


def load_scenario(name_or_path: str) -> Scenario:
    """A built-in by name, a scenario file, or a formation file."""
    if name_or_path in BUILT_INS:
        return built_in(name_or_path)
    path = Path(name_or_path)
    if not path.exists():
        raise InputError(f"'{name_or_path}' is neither a built-in scenario nor a file "
                         f"('{path}' does not exist){_nearest_built_ins(name_or_path)}")
    data = parse_user_toml(read_user_file(path, ScenarioFileError), str(path), ScenarioFileError)
    if "formation" not in data:
        return Scenario(path.stem, load_formation(path), EnvironmentSpec())
    reader = TomlReader(str(path), ScenarioFileError)
    for key in data:
        if key in TOP_KEYS:
            raise reader.fail(key, f"is not a scenario key; use {', '.join(SCENARIO_KEYS)} "
                              "(is this a formation file with a stray 'formation' key?).")
    # Every problem of the file at once: each part is read on its own (the events and starts, which
    # name the formation's vessels, once the formation is read).
    with reader.gather():
        reader.only(data, SCENARIO_KEYS)
    env = EnvironmentSpec()
    with reader.gather():
        known = sorted(f.name for f in fields(EnvironmentSpec))
        env_table = reader.table(data, "environment", "", known)
        for key in (k for k in env_table if k in known):  # the others are reported as unknown
            with reader.gather():
                value: Any
                if key == "wave_periods_s":
                    value = tuple(reader.numbers(env_table, key, "environment."))
                else:
                    reader.number(env_table, key, "environment.")
                    value = env_table[key]  # as written: an integer stays one in the run summary
                env = replace(env, **{key: value})
    plant = reader.gathered(lambda: reader.table(data, "plant", "", PLANT_KEYS), NO_TABLE)
    perturbation = reader.gathered(lambda: reader.string(plant, "perturbation", "plant.", "worst",
                                                         choices=("worst", "random", "nominal")), "worst")
    noise = reader.gathered(lambda: reader.boolean(plant, "noise", "plant.", True), True)
    duration = reader.gathered(lambda: reader.number(data, "duration_s", "", 120.0, greater_than=0.0), 120.0)
    seed = reader.gathered(lambda: reader.integer(data, "seed", "", 1), 1)
    formation: Formation | None = None
    with reader.gather():
        formation_path = Path(reader.string(data, "formation"))
        formation = load_formation(formation_path if formation_path.is_absolute()
                                   else path.parent / formation_path)
    if formation is None:
        reader.finish()  # the formation's own error, with those of this file
    assert formation is not None
    events: tuple[Event, ...] = reader.gathered(lambda: _events(reader, data, formation, path.parent), ())
    starts: tuple[tuple[str, float, float], ...] = reader.gathered(lambda: _starts(reader, data, formation), ())
    nodes = frozenset([x.id for x in formation.leaders] + [v.id for v in formation.vessels])
    contacts: tuple[ScriptedContact, ...] = reader.gathered(lambda: read_tracks(reader, data, nodes), ())
    reader.finish()
    return Scenario(path.stem, formation, env, duration, seed, cast(Perturbation, perturbation), noise, events,
                    starts, contacts)


def scenario_settings(scenario: Scenario, *, seed: int | None = None, duration: float | None = None,
                      disturbance_n: float | None = None, disturbance_from_deg: float | None = None,
                      plant: str | None = None, no_noise: bool = False, controller: str = "smc",
                      no_observer: bool = False) -> RunSettings:
    """The RunSettings of `scenario` with the values of the flags of
    `swarm sim run` over it (None: the scenario's own); `swarm sim sweep` builds its runs here too."""
    env = scenario.environment
    if disturbance_n is not None:
        if disturbance_n < 0.0:
            raise InputError(f"--disturbance-n must not be negative, not {disturbance_n:g}")
        env = replace(env, disturbance_n=disturbance_n)
    if disturbance_from_deg is not None:
        env = replace(env, from_deg=disturbance_from_deg)
    duration = scenario.duration_s if duration is None else duration
    if duration <= 0.0 or duration > 24 * 3600:
        raise InputError(f"--duration must lie in (0, 86400] s, not {duration:g}")
    return RunSettings(
        duration_s=duration, seed=scenario.seed if seed is None else seed,
        controller=controller, perturbation=cast(Perturbation, plant or scenario.perturbation),
        noise=scenario.noise and not no_noise, environment=env,
        observer=not no_observer, events=scenario.events, start_offsets_m=scenario.starts,
        contacts=scenario.contacts)


def with_params(scenario: Scenario, params: VesselParams, source: str) -> Scenario:
    """`scenario` with every vessel on the parameter file `params` (`swarm sim run --params`): its
    controllers' model and gains, and the hull that --plant perturbs unless a true hull is given."""
    vessels = tuple(replace(v, settings=replace(v.settings, params=params, params_source=source))
                    for v in scenario.formation.vessels)
    return replace(scenario, formation=replace(scenario.formation, vessels=vessels))
