"""Formation files (TOML): reading into a `Formation`, with one clear sentence for each problem.

The layout is documented with a full example in docs/formation-format.md. Reading checks syntax, key
names (with a did-you-mean), types and the trajectory parameters, and reports every such problem of
the file at once (one error, a line per key); everything about the graph and the physics (duplicate
ids, unknown leaders, cycles, singular geometry, ...) is left to the checks (`formation_config.checks`),
which also report every problem at once.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from formation_config.errors import FormationFileError
from formation_config.model import (
    LINK_LATENCY_S,
    LL,
    REPAIR_DELAY_S,
    STALE_PERIODS,
    TELEMETRY_HZ,
    CheckSettings,
    Follow,
    Formation,
    Leader,
    LPsi,
    Vessel,
    VesselSettings,
)
from formation_config.places import read_fence, read_hazards, read_home, read_origin
from formation_config.trajectories import Circle, StraightLine, Trajectory, Waypoints, ZigZag
from vessel.control.base import DEFAULT_FAILSAFE, FAILSAFE_ACTIONS
from vessel.control.smc import SlidingModeSettings
from vessel.errors import InputError
from vessel.model.fence import Fence
from vessel.model.geometry import DEFAULT_CONTROL_POINT_M
from vessel.model.hazards import Hazard
from vessel.model.params import VesselParams, load_params, paper_boat
from vessel.userfile import TomlReader, did_you_mean, parse_user_toml, read_user_file

TOP_VALUES = ("fleet", "rate_hz", "repair_delay_s", "telemetry_hz", "stale_periods", "link_latency_s")
TOP_TABLES = ("origin", "home", "fence", "defaults", "checks")
TOP_KEYS = (*TOP_VALUES, *TOP_TABLES, "hazards", "leaders", "vessels")
SETTING_KEYS = ("params", "d_m", "lambda_per_s", "phi_mps", "eta_mps2", "max_disturbance_n",
                "rudder_limit_deg", "max_speed_mps", "leader_feedback", "failsafe")
CHECK_KEYS = ("min_separation_m", "collinear_margin_deg", "horizon_s", "step_s", "error_alert_m", "lost_drift_mps")
FOLLOW_KEYS = ("scheme", "leader", "leaders", "l_m", "psi_deg", "side")
START_KEYS = ("x_m", "y_m", "heading_deg")
TRAJECTORY_KEYS: dict[str, tuple[str, ...]] = {
    "line": ("start", "speed_mps", "initial_speed_mps", "ramp_s"),
    "circle": ("start", "speed_mps", "yaw_rate_deg_s", "lead_in_s", "lead_in_speed_mps"),
    "zigzag": ("start", "speed_mps", "amplitude_deg", "leg_s", "turn_s"),
    "waypoints": ("points", "speed_mps", "max_yaw_rate_deg_s"),
}
_SMC = SlidingModeSettings()
# The defaults of a vessel's settings: the controller's own (one table, vessel.control.smc), the
# paper's d, and the boat's top speed. Without rudder_limit_deg the parameter file's servo limit holds.
DEFAULT_SETTINGS: dict[str, Any] = {
    "params": "paper", "d_m": DEFAULT_CONTROL_POINT_M, "lambda_per_s": _SMC.lambda_per_s, "phi_mps": _SMC.phi_mps,
    "eta_mps2": _SMC.eta_mps2, "max_disturbance_n": list(_SMC.max_disturbance_n), "max_speed_mps": 1.0,
    "leader_feedback": 0.5, "failsafe": DEFAULT_FAILSAFE,
}


def _settings(reader: TomlReader, table: Mapping[str, Any], base: Mapping[str, Any], where: str,
              base_dir: Path, cache: dict[str, tuple[VesselParams, str]],
              home: tuple[float, float] | None = None, fence: Fence | None = None,
              hazards: tuple[Hazard, ...] = ()) -> VesselSettings:
    merged = dict(base)
    merged.update({k: table[k] for k in SETTING_KEYS if k in table})
    params_name = reader.string(merged, "params", where)
    if params_name not in cache:
        if params_name == "paper":
            cache[params_name] = (paper_boat(), "paper")
        else:
            path = Path(params_name)
            path = path if path.is_absolute() else base_dir / path
            cache[params_name] = (load_params(path), str(path))
    params, source = cache[params_name]
    disturbance = reader.numbers(merged, "max_disturbance_n", where)
    if len(disturbance) not in (2, 3):
        raise reader.fail(f"{where}max_disturbance_n",
                          f"must hold 2 or 3 numbers (surge, sway[, yaw]), not {len(disturbance)}.")
    disturbance = ([*disturbance, 0.0])[:3]
    if "rudder_limit_deg" in merged:  # this boat's servo range, in place of the parameter file's
        rudder_deg = reader.number(merged, "rudder_limit_deg", where, greater_than=0.0, below=90.0)
        params = replace(params, rudder_limit_rad=math.radians(rudder_deg))
    return VesselSettings(
        params=params,
        params_source=source,
        d_m=reader.number(merged, "d_m", where),
        lambda_per_s=reader.positive(merged, "lambda_per_s", where),
        phi_mps=reader.positive(merged, "phi_mps", where),
        eta_mps2=reader.positive(merged, "eta_mps2", where),
        max_disturbance_n=(disturbance[0], disturbance[1], disturbance[2]),
        max_speed_mps=reader.positive(merged, "max_speed_mps", where),
        leader_feedback=reader.number(merged, "leader_feedback", where, at_least=0.0, at_most=1.0),
        failsafe=_failsafe(reader, merged, where, home),
        home=home,
        fence=fence,
        hazards=hazards,
    )


def _failsafe(reader: TomlReader, merged: Mapping[str, Any], where: str, home: tuple[float, float] | None) -> str:
    action = reader.string(merged, "failsafe", where)
    if action not in FAILSAFE_ACTIONS:
        hint = did_you_mean(action, list(FAILSAFE_ACTIONS)) or f"; use one of {', '.join(FAILSAFE_ACTIONS)}."
        raise reader.fail(f"{where}failsafe", f"{action!r} is not a failsafe action{hint}")
    if action == "return" and home is None:
        raise reader.fail(f"{where}failsafe", '"return" needs the file\'s home point: home = { x_m = ..., y_m = ... }.')
    return action


PLAN_SUFFIX = "_plan"  # the virtual leader a leader boat flies: "L1_plan" for the boat "L1"


def plan_of(boat_id: str) -> str:
    """The id of the virtual leader whose plan the leader boat `boat_id` flies."""
    return f"{boat_id}{PLAN_SUFFIX}"


def trajectory_from_table(reader: TomlReader, table: Mapping[str, Any], where: str) -> Trajectory:
    kind = reader.string(table, "trajectory", where)
    if kind not in TRAJECTORY_KEYS:
        hint = did_you_mean(kind, list(TRAJECTORY_KEYS)) or f"; use one of {', '.join(TRAJECTORY_KEYS)}."
        raise reader.fail(f"{where}trajectory", f"is '{kind}', not a known trajectory{hint}")
    reader.only(table, ("id", "trajectory", *TRAJECTORY_KEYS[kind]), where)
    speed = reader.positive(table, "speed_mps", where)
    try:
        if kind == "waypoints":
            raw = table.get("points")
            if not isinstance(raw, list) or not all(
                isinstance(p, list) and len(p) == 2 and all(
                    isinstance(c, int | float) and not isinstance(c, bool) for c in p) for p in raw
            ):
                raise reader.fail(f"{where}points", "must be a list of [x_m, y_m] pairs.")
            return Waypoints([(float(p[0]), float(p[1])) for p in raw], speed,
                             math.radians(reader.positive(table, "max_yaw_rate_deg_s", where, 6.0)))
        start = reader.table(table, "start", where)
        reader.only(start, START_KEYS, f"{where}start.")
        x0 = reader.number(start, "x_m", f"{where}start.")
        y0 = reader.number(start, "y_m", f"{where}start.")
        heading = math.radians(reader.number(start, "heading_deg", f"{where}start.", 0.0))
        if kind == "line":
            initial = table.get("initial_speed_mps")
            return StraightLine(x0, y0, heading, speed,
                                None if initial is None else
                                reader.number(table, "initial_speed_mps", where),
                                reader.number(table, "ramp_s", where, 5.0))
        if kind == "circle":
            rate = reader.number(table, "yaw_rate_deg_s", where)
            if rate == 0.0:
                raise reader.fail(f"{where}yaw_rate_deg_s", "must not be 0 (use a line).")
            lead_speed = table.get("lead_in_speed_mps")
            return Circle(x0, y0, heading, speed, math.radians(rate),
                          reader.number(table, "lead_in_s", where, 0.0),
                          None if lead_speed is None else
                          reader.positive(table, "lead_in_speed_mps", where))
        return ZigZag(x0, y0, heading, speed,
                      math.radians(reader.number(table, "amplitude_deg", where)),
                      reader.number(table, "leg_s", where), reader.positive(table, "turn_s", where))
    except FormationFileError:
        raise
    except InputError as exc:
        raise reader.fail(f"{where}trajectory", f"cannot be built: {exc}.") from exc


def _follow(reader: TomlReader, table: Mapping[str, Any], where: str) -> Follow:
    reader.only(table, FOLLOW_KEYS, where)
    scheme = reader.string(table, "scheme", where, choices=("l-psi", "l-l"))
    if "leader" in table and "leaders" in table:
        raise reader.fail(f"{where}leader", "and 'leaders' cannot both be given.")
    if "leaders" in table:
        raw = table["leaders"]
        if not isinstance(raw, list) or not all(isinstance(x, str) for x in raw):
            raise reader.fail(f"{where}leaders", f"must be a list of ids, not {raw!r}.")
        leaders = tuple(raw)
    else:
        leaders = (reader.string(table, "leader", where),)
    if scheme == "l-psi":
        for key in ("side",):
            if key in table:
                raise reader.fail(f"{where}{key}", "belongs to l-l relations, not l-psi.")
        return LPsi(leaders[0],
                    reader.number(table, "l_m", where),
                    math.radians(reader.number(table, "psi_deg", where)),
                    extra_leaders=leaders[1:])
    if "psi_deg" in table:  # scheme l-l
        raise reader.fail(f"{where}psi_deg", "belongs to l-psi relations, not l-l.")
    side = reader.string(table, "side", where, choices=("left", "right"))
    return LL(leaders, tuple(reader.numbers(table, "l_m", where)), side)  # type: ignore[arg-type]


def _checks(reader: TomlReader, data: Mapping[str, Any]) -> CheckSettings:
    checks_table = reader.table(data, "checks", "")
    reader.only(checks_table, CHECK_KEYS, "checks.")
    plain = CheckSettings()
    return CheckSettings(
        min_separation_m=reader.positive(checks_table, "min_separation_m", "checks.",
                                         plain.min_separation_m),
        collinear_margin_rad=math.radians(reader.positive(
            checks_table, "collinear_margin_deg", "checks.", math.degrees(plain.collinear_margin_rad))),
        horizon_s=reader.positive(checks_table, "horizon_s", "checks.", plain.horizon_s),
        step_s=reader.positive(checks_table, "step_s", "checks.", plain.step_s),
        error_alert_m=reader.positive(checks_table, "error_alert_m", "checks.", plain.error_alert_m),
        lost_drift_mps=(reader.positive(checks_table, "lost_drift_mps", "checks.")
                        if "lost_drift_mps" in checks_table else None),
    )


def _leaders(reader: TomlReader, data: Mapping[str, Any], default_settings: VesselSettings,
             settings_of: Callable[[Mapping[str, Any], str], VesselSettings]) -> tuple[list[Leader], list[Vessel]]:
    """[[leaders]]: each a virtual leader; a leader boat (`boat = true`) a vessel whose CG flies the
    plan, its control point d ahead of a point of the plan that is a virtual leader of its own
    (`plan_of`), with the vessel keys of its table (`settings_of`)."""
    leaders, vessels = [], []
    for k, table in enumerate(_tables(reader, data, "leaders")):
        with reader.gather():
            where = f"leaders[{k}]."
            node_id = reader.string(table, "id", where)
            where = f"leaders[{node_id}]."
            boat = reader.boolean(table, "boat", where, False)
            plan = {x: v for x, v in table.items() if x != "boat" and (not boat or x not in SETTING_KEYS)}
            if not boat:
                leaders.append(Leader(node_id, trajectory_from_table(reader, plan, where)))
                continue
            leaders.append(Leader(plan_of(node_id), trajectory_from_table(reader, plan, where)))
            settings = default_settings if not any(x in table for x in SETTING_KEYS) else settings_of(table, where)
            vessels.append(Vessel(node_id, LPsi(plan_of(node_id), settings.d_m, 0.0), settings))
    return leaders, vessels


def formation_from_mapping(data: Mapping[str, Any], source: str, base_dir: Path | None = None) -> Formation:
    """Build a `Formation` from a parsed document; `source` names it in errors.

    Each part (the top keys, origin, defaults, checks, every leader and vessel) is read on its own,
    so that one error lists every problem of the file, not just the first.
    """
    reader = TomlReader(source, FormationFileError)
    base_dir = base_dir if base_dir is not None else Path(source).parent
    fleet, rate, origin, checks = "", 0.0, None, CheckSettings()
    with reader.gather():
        reader.only(data, TOP_KEYS, "")
        fleet = reader.string(data, "fleet", "")
    with reader.gather():
        rate = reader.number(data, "rate_hz", "")
    repair_delay = REPAIR_DELAY_S
    with reader.gather():
        repair_delay = reader.number(data, "repair_delay_s", "", REPAIR_DELAY_S, greater_than=0.0, at_most=600.0)
    telemetry = min(TELEMETRY_HZ, rate) if rate > 0.0 else TELEMETRY_HZ  # the default: 5 Hz, or every tick
    with reader.gather():
        telemetry = reader.number(data, "telemetry_hz", "", telemetry, greater_than=0.0)
        if rate > 0.0 and telemetry > rate:
            raise reader.fail("telemetry_hz", f"must be at most rate_hz ({rate:g} Hz): telemetry goes out on "
                              f"some of the ticks, not {telemetry:g} times a second.")
    stale, latency = STALE_PERIODS, LINK_LATENCY_S
    with reader.gather():
        stale = reader.number(data, "stale_periods", "", STALE_PERIODS, greater_than=0.0, at_most=1000.0)
    with reader.gather():
        latency = reader.number(data, "link_latency_s", "", LINK_LATENCY_S, at_least=0.0, at_most=60.0)
    with reader.gather():
        origin = read_origin(reader, data)
    home, fence = None, None
    hazards: tuple[Hazard, ...] = ()
    with reader.gather():
        home = read_home(reader, data)
    with reader.gather():
        fence = read_fence(reader, data, origin)
    with reader.gather():
        hazards = read_hazards(reader, data, origin)
    cache: dict[str, tuple[VesselParams, str]] = {}
    base = dict(DEFAULT_SETTINGS)
    default_settings = _settings(reader, {}, base, "defaults.", base_dir, cache, home, fence, hazards)
    with reader.gather():
        defaults_table = reader.table(data, "defaults", "")
        reader.only(defaults_table, SETTING_KEYS, "defaults.")
        merged = {**DEFAULT_SETTINGS, **defaults_table}
        default_settings = _settings(reader, {}, merged, "defaults.", base_dir, cache, home, fence, hazards)
        base = merged  # a broken [defaults] is reported once, not again under every vessel
    with reader.gather():
        checks = _checks(reader, data)
    leaders, vessels = _leaders(reader, data, default_settings,
                                lambda table, where: _settings(reader, table, base, where, base_dir, cache, home,
                                                               fence, hazards))
    for k, table in enumerate(_tables(reader, data, "vessels")):
        with reader.gather():
            where = f"vessels[{k}]."
            node_id = reader.string(table, "id", where)
            where = f"vessels[{node_id}]."
            reader.only(table, ("id", "follow", *SETTING_KEYS), where)
            if "follow" not in table:
                raise reader.fail(f"{where}follow", "is missing.")
            follow = _follow(reader, reader.table(table, "follow", where), f"{where}follow.")
            settings = (default_settings if not any(k in table for k in SETTING_KEYS)
                        else _settings(reader, table, base, where, base_dir, cache, home, fence, hazards))
            vessels.append(Vessel(node_id, follow, settings))
    reader.finish()
    return Formation(fleet, rate, tuple(leaders), tuple(vessels), origin, checks, source, repair_delay,
                     telemetry, fence, hazards, stale, latency)


# The most a formation file holds: a fleet of small boats on one mesh, and what one announcement
# can carry with room to spare (the file's checks grow with the square of the vessels). A file over
# it is refused before any of its entries is read, so that a forged announcement costs nothing.
MAX_VESSELS = 64
MAX_LEADERS = 8


def _tables(reader: TomlReader, data: Mapping[str, Any], key: str) -> list[Mapping[str, Any]]:
    with reader.gather():
        tables = reader.tables(data, key)
        limit = MAX_VESSELS if key == "vessels" else MAX_LEADERS
        if len(tables) > limit:
            raise reader.fail(key, f"has {len(tables)} entries: a formation has at most {limit} {key}.")
        return tables
    return []


def parse_formation(text: str, source: str, base_dir: Path | None = None) -> Formation:
    return formation_from_mapping(parse_user_toml(text, source, FormationFileError), source, base_dir)


def load_formation(path: str | Path) -> Formation:
    """Read a formation file; every problem raises `InputError` with one sentence."""
    path = Path(path)
    return parse_formation(read_user_file(path, FormationFileError), str(path), path.parent)
