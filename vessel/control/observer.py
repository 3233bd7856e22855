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
from vessel.model.propulsion import ActuatorCommand, forces_from_inputs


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
    """Low-pass filtered eq 3 residual; `limit_n` bounds each force component."""

    params: VesselParams
    time_constant_s: float = 2.0
    limit_n: float = 30.0
    estimate: BodyForces = BodyForces()
    _primed: bool = False

    def reset(self) -> None:
        self.estimate = BodyForces()
        self._primed = False

    def update(self, dt: float, state: HullState, accel: BodyAcceleration,
               applied: ActuatorCommand) -> BodyForces:
        """One step with the measured state and accelerations and the inputs in force meanwhile."""
        raw = instantaneous_disturbance(state, accel, forces_from_inputs(applied.n_rps, applied.alpha_rad,
                                                                         self.params), self.params)
        lim = self.limit_n

        def clip(x: float) -> float:
            return min(max(x, -lim), lim)

        if not self._primed:
            a = 1.0
            self._primed = True
        else:
            a = 1.0 - math.exp(-dt / self.time_constant_s)
        e = self.estimate
        self.estimate = BodyForces(clip(e.surge_n + a * (raw.surge_n - e.surge_n)),
                                   clip(e.sway_n + a * (raw.sway_n - e.sway_n)),
                                   clip(e.yaw_nm + a * (raw.yaw_nm - e.yaw_nm)))
        return self.estimate
