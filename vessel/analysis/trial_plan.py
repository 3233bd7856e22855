"""Open-loop trial plans: what the boat is told to do, leg by leg, for parameter identification.

A plan is a TOML file (docs/calibration.md shows one):

    name = "zigzag"
    rate_hz = 20.0          # navigation and command rate of the trial
    neutral_s = 4.0         # motor stopped and rudder centred before the first leg and between legs

    [[leg]]                 # the paper's leg (Sect. 3.2): a fixed rudder angle, the engine ramped
    kind = "ramp"           # up from zero, held, and ramped down to zero
    rudder_deg = 10.0
    rpm = 5000.0
    ramp_s = 4.0
    hold_s = 10.0

    [[leg]]                 # rudder steps +a, -a, +a, ... at a held engine speed (ramped up first
    kind = "zigzag"         # and down after): it excites the yaw inertia m33, which fixed rudder
    rpm = 5000.0            # angles hardly do
    rudder_deg = 20.0
    step_s = 1.5
    steps = 8
    ramp_s = 2.0

`command_at(plan, t)` gives the commanded (n, alpha) and the leg at time t from the start of the
trial; between legs and after the last the command is neutral (n = 0, alpha = 0) and the leg is -1.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vessel.errors import UserFileError
from vessel.userfile import TomlReader, parse_user_toml, read_user_file


class TrialPlanError(UserFileError):
    """A trial plan file cannot be used."""

    kind = "trial plan"


@dataclass(frozen=True, slots=True)
class RampLeg:
    """Fixed rudder angle [rad]; propeller speed [rev/s] ramped 0 -> n over ramp_s, held, ramped down."""

    alpha_rad: float
    n_rps: float
    ramp_s: float
    hold_s: float

    @property
    def duration_s(self) -> float:
        return 2.0 * self.ramp_s + self.hold_s

    def command(self, t: float) -> tuple[float, float]:
        return _ramped(self.n_rps, self.ramp_s, self.hold_s, t), self.alpha_rad


@dataclass(frozen=True, slots=True)
class ZigzagLeg:
    """Rudder steps of +-alpha [rad], each step_s long, `steps` of them, at speed n [rev/s]; the
    engine is ramped up over ramp_s (rudder centred), then the steps, then ramped down."""

    alpha_rad: float
    n_rps: float
    step_s: float
    steps: int
    ramp_s: float

    @property
    def duration_s(self) -> float:
        return 2.0 * self.ramp_s + self.steps * self.step_s

    def command(self, t: float) -> tuple[float, float]:
        n = _ramped(self.n_rps, self.ramp_s, self.steps * self.step_s, t)
        k = (t - self.ramp_s) / self.step_s
        if 0.0 <= k < self.steps:
            return n, self.alpha_rad if int(k) % 2 == 0 else -self.alpha_rad
        return n, 0.0


Leg = RampLeg | ZigzagLeg


def _ramped(n_rps: float, ramp_s: float, hold_s: float, t: float) -> float:
    """Speed 0 -> n over ramp_s, n for hold_s, n -> 0 over ramp_s (the paper's engine profile)."""
    if t < 0.0 or t >= 2.0 * ramp_s + hold_s:
        return 0.0
    if t < ramp_s:
        return n_rps * t / ramp_s
    if t < ramp_s + hold_s:
        return n_rps
    return n_rps * (2.0 * ramp_s + hold_s - t) / ramp_s


@dataclass(frozen=True, slots=True)
class TrialPlan:
    """Legs run one after another, each preceded by neutral_s of neutral; rate_hz: trial rate."""

    name: str
    rate_hz: float
    neutral_s: float
    legs: tuple[Leg, ...]

    def leg_start_s(self, index: int) -> float:
        return sum(self.neutral_s + leg.duration_s for leg in self.legs[:index]) + self.neutral_s

    @property
    def duration_s(self) -> float:
        """Every leg, with neutral before each and after the last."""
        return self.leg_start_s(len(self.legs))


def command_at(plan: TrialPlan, t: float) -> tuple[float, float, int]:
    """(n [rev/s], alpha [rad], leg index or -1 for neutral) at t [s] from the start of the trial."""
    start = 0.0
    for index, leg in enumerate(plan.legs):
        start += plan.neutral_s
        if start <= t < start + leg.duration_s:
            n, alpha = leg.command(t - start)
            return n, alpha, index
        start += leg.duration_s
    return 0.0, 0.0, -1


_RAMP_KEYS = ("kind", "rudder_deg", "rpm", "ramp_s", "hold_s")
_ZIGZAG_KEYS = ("kind", "rudder_deg", "rpm", "step_s", "steps", "ramp_s")


def plan_from_mapping(data: Mapping[str, Any], source: str, max_rpm: float = math.inf,
                      rudder_limit_deg: float = 90.0) -> TrialPlan:
    """Check a parsed plan completely (every problem named at once) against the boat's limits."""
    reader = TomlReader(source, TrialPlanError)
    with reader.gather():
        reader.only(data, ("name", "rate_hz", "neutral_s", "leg"))
    name = reader.string(data, "name", "", Path(source).stem)
    rate = reader.number(data, "rate_hz", "", 20.0, greater_than=0.0, at_most=200.0)
    neutral = reader.number(data, "neutral_s", "", 4.0, at_least=0.0)
    legs: list[Leg] = []
    for i, leg in enumerate(reader.tables(data, "leg")):
        where = f"leg[{i}]."
        values: dict[str, float] = {}
        kind = "ramp"
        with reader.gather():
            kind = reader.string(leg, "kind", where, choices=("ramp", "zigzag"))
        reader.only(leg, _RAMP_KEYS if kind == "ramp" else _ZIGZAG_KEYS, where)
        bounds: dict[str, dict[str, float]] = {
            "rudder_deg": {"at_least": -rudder_limit_deg, "at_most": rudder_limit_deg},
            "rpm": {"greater_than": 0.0, "at_most": max_rpm}, "ramp_s": {"greater_than": 0.0},
            "hold_s": {"at_least": 0.0}, "step_s": {"greater_than": 0.0}}
        for key in (_RAMP_KEYS if kind == "ramp" else _ZIGZAG_KEYS)[1:]:
            with reader.gather():
                values[key] = (float(reader.integer(leg, key, where, at_least=1)) if key == "steps"
                               else reader.number(leg, key, where, **bounds[key]))
        if len(values) < len(_RAMP_KEYS if kind == "ramp" else _ZIGZAG_KEYS) - 1:
            continue
        rudder, n = math.radians(values["rudder_deg"]), values["rpm"] / 60.0
        if kind == "ramp":
            legs.append(RampLeg(rudder, n, values["ramp_s"], values["hold_s"]))
        else:
            legs.append(ZigzagLeg(abs(rudder), n, values["step_s"], int(values["steps"]), values["ramp_s"]))
    reader.finish()
    if not legs:
        raise TrialPlanError(source, "leg", "is missing: a plan needs at least one [[leg]].")
    return TrialPlan(name, rate, neutral, tuple(legs))


def parse_plan(text: str, source: str, max_rpm: float = math.inf, rudder_limit_deg: float = 90.0) -> TrialPlan:
    return plan_from_mapping(parse_user_toml(text, source, TrialPlanError), source, max_rpm, rudder_limit_deg)


def load_plan(path: str | Path, max_rpm: float = math.inf, rudder_limit_deg: float = 90.0) -> TrialPlan:
    path = Path(path)
    return parse_plan(read_user_file(path, TrialPlanError), str(path), max_rpm, rudder_limit_deg)
