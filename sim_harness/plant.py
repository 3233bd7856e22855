"""The simulated boat: a hull that is not the controller's model, its actuators and sensors.

- Parameters: drawn within the Table 2 box (seeded), at its worst corner for the controller
  (`vessel.control.gains.worst_corner`), or nominal.
- Actuators: the one-quadrant speed range and the servo range; a first-order motor lag and a rudder
  rate limit (neither is in the paper; the values are typical of RC drives and documented).
- Sensors: Gaussian noise with the Table 2 bounds as standard deviations on u, v, r and the
  accelerations; position and heading noise, which Table 2 does not give, default to 1 cm and 0.5 deg.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from vessel.control.gains import corner_params, worst_corner
from vessel.model.dynamics import BodyAcceleration, BodyForces, HullState, body_acceleration, rk4_step
from vessel.model.geometry import DEFAULT_CONTROL_POINT_M
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand, forces_from_inputs
from vessel.values import quick_init

Perturbation = Literal["worst", "random", "nominal"]


def plant_params(nominal: VesselParams, perturbation: Perturbation, rng: np.random.Generator,
                 d: float = DEFAULT_CONTROL_POINT_M) -> VesselParams:
    """The true hull for a run."""
    if perturbation == "nominal":
        return nominal
    if perturbation == "worst":
        return corner_params(nominal, worst_corner(nominal, d))
    u = nominal.uncertainty
    sigma = {"m22": u.m22, "m33": u.m33, "d11": u.d11, "d22": u.d22, "d33": u.d33,
             "thrust_coefficient": u.thrust_coefficient}
    return nominal.scaled(**{k: 1.0 + float(rng.uniform(-s, s)) for k, s in sigma.items()})


@dataclass(frozen=True, slots=True)
class ActuatorModel:
    """Motor lag [s] on the propeller speed and rudder rate limit [rad/s]."""

    motor_lag_s: float = 0.15
    rudder_rate_rad_s: float = math.radians(90.0)


@dataclass(frozen=True, slots=True)
class SensorNoise:
    """Standard deviations of the navigation errors (SI units); `enabled` switches all off."""

    position_m: float = 0.01
    heading_rad: float = math.radians(0.5)
    u_mps: float = 0.01
    v_mps: float = 0.01
    r_radps: float = math.radians(0.5)
    u_dot_mps2: float = 0.01
    v_dot_mps2: float = 0.01
    r_dot_radps2: float = math.radians(0.5)
    enabled: bool = True

    @staticmethod
    def table_2(params: VesselParams, enabled: bool = True) -> SensorNoise:
        n = params.noise
        return SensorNoise(u_mps=n.u_mps, v_mps=n.v_mps, r_radps=n.r_radps, u_dot_mps2=n.u_dot_mps2,
                           v_dot_mps2=n.v_dot_mps2, r_dot_radps2=n.r_dot_radps2, enabled=enabled)


@dataclass(frozen=True, slots=True)
class Measurement:
    """What the navigation unit reports: the state and the body accelerations."""

    state: HullState
    accel: BodyAcceleration


class NormalStream:
    """A generator's standard normals drawn ahead, `batch` at a time: `take(n)` gives the same
    numbers in the same order as `rng.standard_normal(n)` would, one call of numpy per batch
    instead of per measurement (a test holds the two equal)."""

    def __init__(self, rng: np.random.Generator, batch: int = 9 * 64) -> None:
        self.rng, self.batch = rng, batch
        self._normals: list[float] = []
        self._next = 0

    def take(self, n: int) -> list[float]:
        if self._next + n > len(self._normals):
            self._normals = self._normals[self._next:] + self.rng.standard_normal(max(n, self.batch)).tolist()
            self._next = 0
        out = self._normals[self._next:self._next + n]
        self._next += n
        return out

    def next(self) -> float:
        """The stream's next number (`take(1)`, without the list)."""
        if self._next == len(self._normals):
            self._normals, self._next = self.rng.standard_normal(self.batch).tolist(), 0
        x = self._normals[self._next]
        self._next += 1
        return x


class Plant:
    """One hull with actuators; `step` integrates it over one plant step with RK4."""

    def __init__(self, params: VesselParams, state: HullState,
                 actuators: ActuatorModel = ActuatorModel()) -> None:
        self.params = params
        self.state = state
        self.actuators = actuators
        self.n_rps = 0.0
        self.alpha_rad = 0.0
        self.applied = BodyForces()
        self._acc: tuple[HullState, BodyAcceleration] | None = None  # acceleration() of this state

    def step(self, dt: float, command: ActuatorCommand, disturbance: BodyForces) -> None:
        a = self.actuators
        p = self.params
        target_n = min(max(command.n_rps, 0.0), p.max_rps)
        self.n_rps += (target_n - self.n_rps) * (1.0 - math.exp(-dt / a.motor_lag_s))
        limit = p.rudder_limit_rad
        target_alpha = min(max(command.alpha_rad, -limit), limit)
        move = a.rudder_rate_rad_s * dt
        self.alpha_rad += min(max(target_alpha - self.alpha_rad, -move), move)
        tau = forces_from_inputs(self.n_rps, self.alpha_rad, p)
        self.applied = disturbance
        self.state = rk4_step(self.state, tau, p, dt, disturbance)
        self._acc = None

    def advance(self, dt: float, command: ActuatorCommand, forcing: Sequence[float],
                direction: tuple[float, float], current: tuple[float, float]) -> None:
        """`step` once for each disturbance magnitude in `forcing` [N] (the shared environment's at
        each plant step, `Environment.magnitude_n`), the disturbance on this hull being
        `Environment.force_on`'s; the same operations in the same order, written out in one loop
        (a test holds the two equal to the bit)."""
        a, p = self.actuators, self.params
        m11, m22, m33, d11, d22, d33 = p.m11, p.m22, p.m33, p.d11, p.d22, p.d33
        dm = m11 - m22
        neg_m11 = -m11
        gain, lever = p.thrust_gain, -p.lever_arm_m
        target_n = min(max(command.n_rps, 0.0), p.max_rps)
        lag = 1.0 - math.exp(-dt / a.motor_lag_s)
        limit = p.rudder_limit_rad
        target_alpha = min(max(command.alpha_rad, -limit), limit)
        move = a.rudder_rate_rad_s * dt
        n, alpha = self.n_rps, self.alpha_rad
        st = self.state
        x, y, th, u, v, r = st.x, st.y, st.theta, st.u, st.v, st.r
        h2, h6 = 0.5 * dt, dt / 6.0
        dx, dy = direction
        cx, cy = current
        wx = wy = 0.0
        cos, sin = math.cos, math.sin
        for f in forcing:
            n += (target_n - n) * lag
            alpha += min(max(target_alpha - alpha, -move), move)
            thrust = gain * n * abs(n)
            sway = thrust * sin(alpha)
            gx, gy = f * dx, f * dy
            c, s = cos(th), sin(th)
            wx = gx * c + gy * s + d11 * (cx * c + cy * s)
            wy = -gx * s + gy * c + d22 * (-cx * s + cy * c)
            fx, fy, fn = thrust * cos(alpha) + wx, sway + wy, lever * sway + 0.0
            # k1 .. k4 of vessel.model.dynamics.rk4_step, its _rhs written out (each k's six
            # components as x', y', theta', u', v', r'; theta' is the stage's r)
            k1x, k1y = u * c - v * s, u * s + v * c
            k1u = (m22 * v * r - d11 * u + fx) / m11
            k1v = (neg_m11 * u * r - d22 * v + fy) / m22
            k1r = (dm * u * v - d33 * r + fn) / m33
            u2, v2, r2, t2 = u + h2 * k1u, v + h2 * k1v, r + h2 * k1r, th + h2 * r
            c, s = cos(t2), sin(t2)
            k2x, k2y = u2 * c - v2 * s, u2 * s + v2 * c
            k2u = (m22 * v2 * r2 - d11 * u2 + fx) / m11
            k2v = (neg_m11 * u2 * r2 - d22 * v2 + fy) / m22
            k2r = (dm * u2 * v2 - d33 * r2 + fn) / m33
            u3, v3, r3, t3 = u + h2 * k2u, v + h2 * k2v, r + h2 * k2r, th + h2 * r2
            c, s = cos(t3), sin(t3)
            k3x, k3y = u3 * c - v3 * s, u3 * s + v3 * c
            k3u = (m22 * v3 * r3 - d11 * u3 + fx) / m11
            k3v = (neg_m11 * u3 * r3 - d22 * v3 + fy) / m22
            k3r = (dm * u3 * v3 - d33 * r3 + fn) / m33
            u4, v4, r4, t4 = u + dt * k3u, v + dt * k3v, r + dt * k3r, th + dt * r3
            c, s = cos(t4), sin(t4)
            k4x, k4y = u4 * c - v4 * s, u4 * s + v4 * c
            k4u = (m22 * v4 * r4 - d11 * u4 + fx) / m11
            k4v = (neg_m11 * u4 * r4 - d22 * v4 + fy) / m22
            k4r = (dm * u4 * v4 - d33 * r4 + fn) / m33
            x = x + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            y = y + h6 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y)
            th = th + h6 * (r + 2.0 * r2 + 2.0 * r3 + r4)
            u = u + h6 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u)
            v = v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            r = r + h6 * (k1r + 2.0 * k2r + 2.0 * k3r + k4r)
        if forcing:
            self.n_rps, self.alpha_rad = n, alpha
            self.applied = BodyForces(wx, wy, 0.0)
            self.state = HullState(x, y, th, u, v, r)
            self._acc = None

    def acceleration(self) -> BodyAcceleration:
        """True body accelerations at the current state under the current forces (computed once
        a state: the measurement and the world's truth both ask)."""
        if self._acc is not None and self._acc[0] is self.state:
            return self._acc[1]
        tau = forces_from_inputs(self.n_rps, self.alpha_rad, self.params)
        acc = body_acceleration(self.state, tau, self.params, self.applied)
        self._acc = (self.state, acc)
        return acc

    def measure(self, rng: np.random.Generator | NormalStream, noise: SensorNoise) -> Measurement:
        s = self.state
        acc = self.acceleration()
        if not noise.enabled:
            return Measurement(s, acc)
        # floats: the same numbers, cheaper arithmetic
        e = rng.take(9) if isinstance(rng, NormalStream) else rng.standard_normal(9).tolist()
        return Measurement(
            HullState(s.x + noise.position_m * e[0], s.y + noise.position_m * e[1],
                      s.theta + noise.heading_rad * e[2], s.u + noise.u_mps * e[3],
                      s.v + noise.v_mps * e[4], s.r + noise.r_radps * e[5]),
            BodyAcceleration(acc.u_dot + noise.u_dot_mps2 * e[6], acc.v_dot + noise.v_dot_mps2 * e[7],
                             acc.r_dot + noise.r_dot_radps2 * e[8]),
        )


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (Measurement,):
    quick_init(_value_type)
