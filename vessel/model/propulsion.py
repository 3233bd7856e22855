"""Propulsion: thrust (eq 6-9), its inverse (eq 10-11) and the actuator limits.

Two parallel fixed-blade propellers on one steerable mount, at lever arm L behind the CG:

    T_h = 2 rho D^4 K_t n|n|        n in rev/s                     (eq 6)
    X = T_h cos(alpha), Y = T_h sin(alpha), N = -L T_h sin(alpha)  (eq 7-9)

The speed controller is one-quadrant (n in [0, max_rps]); the servo limits alpha to
[-rudder_limit, +rudder_limit]. The inverse maps a requested force (X, Y) to the nearest force the
actuators can give: the Euclidean projection onto the sector of reachable thrusts, reported with a
flag for each saturated input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vessel.model.dynamics import BodyForces
from vessel.model.params import VesselParams
from vessel.values import quick_init


@dataclass(frozen=True, slots=True)
class ActuatorCommand:
    """Physical inputs: propeller speed n [rev/s] and propeller angle alpha [rad].

    `speed_saturated` / `angle_saturated` say that the request lay outside the limits and was
    brought back to them.
    """

    n_rps: float
    alpha_rad: float
    speed_saturated: bool = False
    angle_saturated: bool = False

    @property
    def n_rpm(self) -> float:
        return self.n_rps * 60.0

    @property
    def saturated(self) -> bool:
        return self.speed_saturated or self.angle_saturated


def thrust_n(n_rps: float, params: VesselParams) -> float:
    """Eq 6: total thrust of both propellers [N]."""
    return params.thrust_gain * n_rps * abs(n_rps)


def forces_from_inputs(n_rps: float, alpha_rad: float, params: VesselParams) -> BodyForces:
    """Eq 6-9: the wrench (X, Y, N) of propeller speed n and angle alpha."""
    thrust = params.thrust_gain * n_rps * abs(n_rps)
    sway = thrust * math.sin(alpha_rad)
    return BodyForces(thrust * math.cos(alpha_rad), sway, -params.lever_arm_m * sway)


def limit_inputs(n_rps: float, alpha_rad: float, params: VesselParams) -> ActuatorCommand:
    """Clamp (n, alpha) to the one-quadrant speed range and the servo range."""
    n_limited = min(max(n_rps, 0.0), params.max_rps)
    limit = params.rudder_limit_rad
    alpha_limited = min(max(alpha_rad, -limit), limit)
    return ActuatorCommand(
        n_limited, alpha_limited, n_limited != n_rps, alpha_limited != alpha_rad
    )


def inputs_from_force(surge_n: float, sway_n: float, params: VesselParams) -> ActuatorCommand:
    """Eq 10-11 with limits: the inputs whose thrust is nearest to the requested (X, Y).

    Inside the limits this is exactly eq 10-11 (n = sqrt(|F| / (2 rho D^4 K_t)),
    alpha = atan2(Y, X)). Outside, the request is projected onto the reachable set (thrust in
    [0, T_max] along an angle in the servo range): a direction beyond the servo range is replaced by
    the nearer limit and the thrust by the component of the request along it.
    """
    limit = params.rudder_limit_rad
    requested = math.hypot(surge_n, sway_n)
    angle = math.atan2(sway_n, surge_n) if requested > 0.0 else 0.0
    angle_saturated = abs(angle) > limit
    if angle_saturated:
        angle = math.copysign(limit, angle)
        magnitude = max(0.0, surge_n * math.cos(angle) + sway_n * math.sin(angle))
    else:
        magnitude = requested
    max_thrust = params.max_thrust_n
    speed_saturated = magnitude > max_thrust
    magnitude = min(magnitude, max_thrust)
    n_rps = math.sqrt(magnitude / params.thrust_gain)
    if requested > 0.0 and magnitude == 0.0:
        speed_saturated = True  # the request points backwards: the drive cannot reverse
    return ActuatorCommand(n_rps, angle, speed_saturated, angle_saturated)


def inputs_from_controller_input(u1: float, u2: float, params: VesselParams) -> ActuatorCommand:
    """The controller input of eq 25, u = [X, Y] / K_t, to (n, alpha) with limits.

    n|n| = |u| / (2 rho D^4) (ERRATA): the nominal K_t cancels.
    """
    k_t = params.thrust_coefficient
    return inputs_from_force(u1 * k_t, u2 * k_t, params)


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (ActuatorCommand,):
    quick_init(_value_type)
