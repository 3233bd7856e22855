"""The in-process engine: every hull and controller of a formation stepped in one loop.

Each control tick (the formation rate) every vessel measures its state; every follower then sees
its leaders' states of the same tick (virtual leaders exactly, vessels as measured and published,
accelerations included) and computes its command; then every plant is integrated to the next tick
on a finer step in one shared environment. The order makes the run deterministic and equal to the
lockstep many-process run. Random streams are keyed by the seed and the vessel id, never by order.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from formation_config.model import Formation, Vessel
from formation_config.steady import steady_at
from sim_harness.environment import Environment, EnvironmentSpec
from sim_harness.plant import ActuatorModel, Perturbation, Plant, SensorNoise, plant_params
from vessel.autopilot import Telemetry, VesselController, desired_point
from vessel.dynamics import HullState
from vessel.geometry import PointKinematics, leader_kinematics
from vessel.modes import Command, Mode, ModeConfig
from vessel.smc import SlidingModeSettings

FloatArray = NDArray[np.float64]
MODES = list(Mode)
CHANNELS = ("t", "x", "y", "theta", "u", "v", "r", "px", "py", "pdx", "pdy", "error", "lateral",
            "n_cmd", "alpha_cmd", "n", "alpha", "mode", "y1", "y2", "yd1", "yd2", "s1", "s2", "k1", "k2",
            "saturated", "violation", "det_low")


@dataclass(frozen=True, slots=True)
class RunSettings:
    duration_s: float = 120.0
    seed: int = 1
    controller: Literal["smc", "pid"] = "smc"
    perturbation: Perturbation = "worst"
    noise: bool = True
    plant_step_s: float = 0.01
    environment: EnvironmentSpec = EnvironmentSpec()
    initial_offset_m: tuple[float, float] = (-1.0, 0.5)  # behind, to starboard of the steady place
    initial_speed_mps: float = 0.3
    init_timeout_s: float = 30.0
    planner_rate_mps: float = 0.2
    layer_sampling: float = 1.0  # 0 keeps the file's phi even where it chatters at this rate
    observer: bool = True  # False: w_hat = 0, the paper's law exactly
    actuators: ActuatorModel = ActuatorModel()


def stream(seed: int, name: str, purpose: int) -> np.random.Generator:
    """A random stream that depends only on the seed, the id and its purpose."""
    return np.random.default_rng([seed, zlib.crc32(name.encode("utf-8")), purpose])


@dataclass
class Boat:
    vessel: Vessel
    plant: Plant
    controller: VesselController
    sensor_rng: np.random.Generator
    noise: SensorNoise
    record: dict[str, list[float]] = field(default_factory=lambda: {c: [] for c in CHANNELS})


@dataclass(frozen=True, slots=True)
class RunResult:
    """Time series per vessel (arrays keyed by `CHANNELS`) and the run's settings."""

    formation: Formation
    settings: RunSettings
    series: dict[str, dict[str, FloatArray]]
    plant_params: dict[str, object]


def initial_states(formation: Formation, settings: RunSettings) -> dict[str, HullState]:
    steady = steady_at(formation, 0.0)
    out = {}
    back, right = settings.initial_offset_m
    for vessel in formation.vessels:
        s = steady[vessel.id]
        c, sn = math.cos(s.heading), math.sin(s.heading)
        out[vessel.id] = HullState(s.cg[0] + back * c - right * sn, s.cg[1] + back * sn + right * c,
                                   s.heading, settings.initial_speed_mps, 0.0, 0.0)
    return out


def build_boats(formation: Formation, settings: RunSettings) -> dict[str, Boat]:
    starts = initial_states(formation, settings)
    boats = {}
    for vessel in formation.vessels:
        s = vessel.settings
        true = plant_params(s.params, settings.perturbation, stream(settings.seed, vessel.id, 1), s.d_m)
        smc = SlidingModeSettings(s.d_m, s.lambda_per_s, s.phi_mps, s.eta_mps2, s.max_disturbance_n,
                                  settings.planner_rate_mps,
                                  sample_time_s=1.0 / formation.rate_hz * settings.layer_sampling)
        controller = VesselController(
            s.params, vessel.follow_spec(), smc,
            ModeConfig(settings.init_timeout_s, formation_enabled=settings.controller == "smc"),
            observer_time_constant_s=2.0 if settings.observer else None)
        boats[vessel.id] = Boat(vessel, Plant(true, starts[vessel.id], settings.actuators), controller,
                                stream(settings.seed, vessel.id, 2),
                                SensorNoise.table_2(s.params, settings.noise))
    return boats


def virtual_kinematics(formation: Formation, t: float) -> dict[str, PointKinematics]:
    out = {}
    for leader in formation.leaders:
        s = leader.trajectory.sample(t)
        out[leader.id] = PointKinematics(float(s.x), float(s.y), float(s.x_dot), float(s.y_dot),
                                         float(s.x_ddot), float(s.y_ddot), float(s.theta), float(s.r),
                                         float(s.r_dot))
    return out


def _record(boat: Boat, t: float, tel: Telemetry, true_leaders: tuple[PointKinematics, ...]) -> None:
    st = boat.plant.state
    d = boat.vessel.settings.d_m
    px, py = st.x + d * math.cos(st.theta), st.y + d * math.sin(st.theta)
    target = desired_point(boat.controller.spec, true_leaders)
    if target is None:
        pdx = pdy = err = lat = math.nan
    else:
        (pdx, pdy), (vx, vy) = target
        err = math.hypot(px - pdx, py - pdy)
        speed = math.hypot(vx, vy)
        lat = ((py - pdy) * vx - (px - pdx) * vy) / speed if speed > 1e-9 else math.nan
    smc = tel.smc
    nan2 = (math.nan, math.nan)
    y, yd, s, k = (smc.y, smc.y_d, smc.s, smc.k) if smc is not None else (nan2, nan2, nan2, nan2)
    values = (t, st.x, st.y, st.theta, st.u, st.v, st.r, px, py, pdx, pdy, err, lat,
              tel.command.n_rps, tel.command.alpha_rad, boat.plant.n_rps, boat.plant.alpha_rad,
              float(MODES.index(tel.mode)), y[0], y[1], yd[0], yd[1], s[0], s[1], k[0], k[1],
              float(tel.command.saturated and tel.mode in (Mode.FORMATION, Mode.DEGRADED)),
              float(tel.sliding_violation), float(tel.det_margin_low))
    rec = boat.record
    for name, value in zip(CHANNELS, values, strict=True):
        rec[name].append(value)


def run(formation: Formation, settings: RunSettings) -> RunResult:
    """Simulate `formation` for `settings.duration_s` and return the time series."""
    boats = build_boats(formation, settings)
    env = Environment(settings.environment, stream(settings.seed, "environment", 0))
    dt = 1.0 / formation.rate_hz
    substeps = max(1, round(dt / settings.plant_step_s))
    h = dt / substeps
    ticks = round(settings.duration_s * formation.rate_hz)
    order = [b for b in boats.values()]
    for k in range(ticks + 1):
        t = k * dt
        virtual = virtual_kinematics(formation, t)
        measured = {b.vessel.id: b.plant.measure(b.sensor_rng, b.noise) for b in order}
        published = dict(virtual)
        truth = dict(virtual)
        for vid, m in measured.items():
            published[vid] = leader_kinematics(m.state, m.accel)
            truth[vid] = leader_kinematics(boats[vid].plant.state, boats[vid].plant.acceleration())
        commands = {}
        for boat in order:
            vid = boat.vessel.id
            leaders = tuple(published[x] for x in boat.vessel.follow.leaders)
            m = measured[vid]
            tel = boat.controller.tick(t, dt, m.state, m.accel, leaders,
                                       Command.START if k == 0 else None)
            commands[vid] = tel.command
            _record(boat, t, tel, tuple(truth[x] for x in boat.vessel.follow.leaders))
        if k == ticks:
            break
        for _ in range(substeps):
            for boat in order:
                force = env.force_on(boat.plant.state, boat.plant.params)
                boat.plant.step(h, commands[boat.vessel.id], force)
            env.advance(h)
    series = {vid: {c: np.asarray(v, dtype=float) for c, v in b.record.items()}
              for vid, b in boats.items()}
    truths = {vid: b.plant.params for vid, b in boats.items()}
    return RunResult(formation, settings, series, dict(truths))
