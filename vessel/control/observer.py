"""Disturbance estimation: the paper's eq 50 generalised to all three axes and run continuously.

Eq 50 reads the sway disturbance off a steady run as w_v = d22 v - Y. With the navigation unit's
accelerations the same balance holds at any instant (eq 3 rearranged):

    w_l = m q_l' - A(q_l) q_l - tau

evaluated with the nominal parameters and the commanded wrench, and smoothed by a first-order filter
of time constant `time_constant_s`. What it returns is the lumped disturbance: the environment plus
whatever the nominal model gets wrong about the hull, which is what the controller must cancel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vessel.model.dynamics import BodyAcceleration, BodyForces, HullState
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand


def instantaneous_disturbance(state: HullState, accel: BodyAcceleration, tau: BodyForces,
                              params: VesselParams) -> BodyForces:
    """w_l = m q_l' - A q_l - tau (eq 3 solved for the disturbance)."""
    p = params
    u, v, r = state.u, state.v, state.r
    return BodyForces(
        p.m11 * accel.u_dot - (p.m22 * v * r - p.d11 * u) - tau.surge_n,
        p.m22 * accel.v_dot - (-p.m11 * u * r - p.d22 * v) - tau.sway_n,
        p.m33 * accel.r_dot - ((p.m11 - p.m22) * u * v - p.d33 * r) - tau.yaw_nm,
    )


@dataclass
class DisturbanceObserver:
    """Low-pass filtered eq 3 residual, each component bounded in its own unit: `limit_n` [N] the
    surge and sway forces, `limit_nm` [N m] the yaw moment (default: the force limit at the
    propellers' lever arm L, the largest moment a force of that size makes on this boat)."""

    params: VesselParams
    time_constant_s: float = 2.0
    limit_n: float = 30.0
    limit_nm: float | None = None
    estimate: BodyForces = BodyForces()
    _primed: bool = False
    _gain_of: tuple[float, float] = (math.nan, math.nan)  # (dt, time constant) of the last gain computed
    _gain: float = 0.0

    def __post_init__(self) -> None:
        if self.limit_nm is None:
            self.limit_nm = self.limit_n * self.params.lever_arm_m

    def reset(self) -> None:
        self.estimate = BodyForces()
        self._primed = False

    def update(self, dt: float, state: HullState, accel: BodyAcceleration,
               applied: ActuatorCommand) -> BodyForces:
        """One step with the measured state and accelerations and the inputs in force meanwhile:
        `instantaneous_disturbance` under `forces_from_inputs` of `applied`, written out here with
        the same operations in the same order (a test holds the two equal to the bit)."""
        p = self.params
        n = applied.n_rps
        thrust = p.thrust_gain * n * abs(n)  # forces_from_inputs
        sway = thrust * math.sin(applied.alpha_rad)
        yaw = -p.lever_arm_m * sway
        u, v, r = state.u, state.v, state.r
        raw_surge = p.m11 * accel.u_dot - (p.m22 * v * r - p.d11 * u) - thrust * math.cos(applied.alpha_rad)
        raw_sway = p.m22 * accel.v_dot - (-p.m11 * u * r - p.d22 * v) - sway
        raw_yaw = p.m33 * accel.r_dot - ((p.m11 - p.m22) * u * v - p.d33 * r) - yaw
        lim_n = self.limit_n
        lim_nm = self.limit_nm if self.limit_nm is not None else lim_n * p.lever_arm_m
        if not self._primed:
            a = 1.0
            self._primed = True
        elif (dt, self.time_constant_s) == self._gain_of:
            a = self._gain
        else:
            a = 1.0 - math.exp(-dt / self.time_constant_s)
            self._gain_of, self._gain = (dt, self.time_constant_s), a
        e = self.estimate
        self.estimate = BodyForces(min(max(e.surge_n + a * (raw_surge - e.surge_n), -lim_n), lim_n),
                                   min(max(e.sway_n + a * (raw_sway - e.sway_n), -lim_n), lim_n),
                                   min(max(e.yaw_nm + a * (raw_yaw - e.yaw_nm), -lim_nm), lim_nm))
        return self.estimate
