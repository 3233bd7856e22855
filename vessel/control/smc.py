"""Sliding-mode formation control (Sect. 6.2, eq 35-47, corrected: see ERRATA).

For outputs y (l13, l23 for l-l; l, psi for l-psi) and their planned values y_d(t):

    e = y - y_d,  s = e' + Lambda e                                      (eq 35, 43)
    s_r' = y_d'' - Lambda (y' - y_d')                                    (eq 36, differentiated)
    u = b_hat^-1 (-f_hat - w_hat + s_r' - K sat(s, phi))                 (eq 39)
    sat(s, phi) = s / phi inside the boundary layer, sign(s) outside     (eq 40)

u = [X, Y] / K_t is turned into (n, alpha) with the actuator limits. K comes from eq 45-47 over the
corners of the Table 2 box (`vessel.control.gains`), refreshed every `gain_period_ticks` ticks since it
changes slowly with the state. Units: s and phi in m/s, eta and k in m/s^2 for distances; for the
psi channel of l-psi, phi, eta and the planner rate are divided by the target distance l, so that the
same lateral speed and acceleration at the control point are meant. The distance is the current one
(the measured l), not the target: a follower entering at 11 m for a 3 m slot would otherwise plan
3.7 times the lateral speed meant. At entry the psi plan's rate is xi / max(l0, l_target), so that
l(t) psi'(t) <= xi all along the plan (l moves monotonically between the two).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vessel.control.gains import GainBound, gain_bound, output_rows
from vessel.control.planner import OutputPlan, seed
from vessel.model.dynamics import NO_FORCE, BodyForces, HullState
from vessel.model.geometry import DEFAULT_CONTROL_POINT_M, PointKinematics
from vessel.model.io_models import OutputModel, ll_model, lpsi_model
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand, inputs_from_controller_input
from vessel.model.relation import Scheme
from vessel.values import quick_init

Desired = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
"""(y_d, y_d', y_d''), each for both outputs."""

GAIN_CAP = 50.0  # m/s^2: used only where the eq 45 bound is infinite


@dataclass(frozen=True, slots=True)
class SlidingModeSettings:
    """Table 4 settings and the planner's rate limit (the control point's d is the vessel's, not here).

    lambda_per_s: Lambda. phi_mps: boundary layer.
    eta_mps2: sliding margin. max_disturbance_n: w_l max (surge N, sway N, yaw N m).
    planner_rate_mps: xi of eq 28 (peak rate of the planned distances).
    """

    lambda_per_s: float = 0.2
    phi_mps: float = 0.2
    eta_mps2: float = 1.4
    max_disturbance_n: tuple[float, float, float] = (3.5, 3.5, 0.0)
    planner_rate_mps: float = 0.2
    gain_period_ticks: int = 10
    sample_time_s: float = 0.0  # the control period; 0 keeps phi exactly as set
    layer_factor: float = 1.0


@dataclass(frozen=True, slots=True)
class SlidingModeOutput:
    """One step: the actuator command and what the monitors need."""

    command: ActuatorCommand
    u: tuple[float, float]
    y: tuple[float, float]
    y_d: tuple[float, float]
    error: tuple[float, float]
    s: tuple[float, float]
    phi: tuple[float, float]
    eta: tuple[float, float]
    k: tuple[float, float]
    det_b: float
    det_margin: float
    model: OutputModel


def sat(s: float, phi: float) -> float:
    """Eq 40: s / phi inside the boundary layer, sign(s) outside."""
    if abs(s) <= phi:
        return s / phi
    return math.copysign(1.0, s)


def _wrap(angle: float) -> float:
    return math.remainder(angle, math.tau)


@dataclass
class SlidingModeController:
    """The sliding-mode law for one follower with its control point `d_m` [m] ahead of the CG;
    `enter` re-seeds the planner from the measured outputs."""

    params: VesselParams
    settings: SlidingModeSettings
    scheme: Scheme
    targets: tuple[float, float]
    d_m: float = DEFAULT_CONTROL_POINT_M
    plan: OutputPlan | None = None
    _gains: GainBound | None = field(default=None, repr=False)
    _ticks: int = 0

    def channel_scales(self, distance_m: float) -> tuple[float, float]:
        """Per-output scaling of phi, eta and the planner rate: 1/l for the psi channel of l-psi,
        with l the distance given (the measured one at run time)."""
        if self.scheme == "l-psi":
            return 1.0, 1.0 / max(distance_m, 1e-3)
        return 1.0, 1.0

    def model(self, follower: HullState, leaders: tuple[PointKinematics, ...],
              disturbance: BodyForces = NO_FORCE) -> OutputModel:
        d = self.d_m
        if self.scheme == "l-l":
            return ll_model(follower, leaders[0], leaders[1], self.params, d, disturbance)
        return lpsi_model(follower, leaders[0], self.params, d, disturbance)

    def enter(self, t: float, follower: HullState, leaders: tuple[PointKinematics, ...],
              at_slot: bool = False) -> None:
        """Start formation control at t: the planned outputs begin where the outputs are (eq 26-28);
        `at_slot`, they are the targets from the start (the boat was brought there, and a plan of a
        few centimetres at the rate xi would last a fraction of a second: a jolt, not a plan)."""
        m = self.model(follower, leaders)
        targets = self.targets
        if self.scheme == "l-psi":  # move psi the short way round
            targets = (targets[0], m.y[1] + _wrap(targets[1] - m.y[1]))
        scales = self.channel_scales(max(m.y[0], targets[0]))
        rate = self.settings.planner_rate_mps
        self.plan = seed(t, targets if at_slot else m.y, targets, (rate * scales[0], rate * scales[1]))
        self._gains = None
        self._ticks = 0

    def step(self, t: float, follower: HullState, leaders: tuple[PointKinematics, ...],
             disturbance_estimate: BodyForces = NO_FORCE, desired: Desired | None = None) -> SlidingModeOutput:
        """One control step. `disturbance_estimate` is w_hat as a body force (zero in the paper,
        Sect. 6.2; `vessel.control.observer` estimates it). `desired`: the planned outputs and their
        first two derivatives from elsewhere (`vessel.control.transition`) instead of the planner's."""
        if desired is None:
            if self.plan is None:
                self.enter(t, follower, leaders)
            assert self.plan is not None
            desired = self.plan.sample(t)
        m = self.model(follower, leaders, disturbance_estimate)
        (yd1, yd2), (ydd1, ydd2), (yddd1, yddd2) = desired
        settings = self.settings
        lam = settings.lambda_per_s
        y1, y2 = m.y
        e1 = y1 - yd1
        e2 = y2 - yd2
        if self.scheme == "l-psi":
            e2 = math.remainder(e2, math.tau)  # _wrap
        y1_dot, y2_dot = m.y_dot
        ed1 = y1_dot - ydd1
        ed2 = y2_dot - ydd2
        s1 = ed1 + lam * e1
        s2 = ed2 + lam * e2
        sr1 = yddd1 - lam * ed1
        sr2 = yddd2 - lam * ed2
        q1 = sr1 - m.f[0] - m.w[0]
        q2 = sr2 - m.f[1] - m.w[1]
        scale1, scale2 = self.channel_scales(y1)
        phi = (settings.phi_mps * scale1, settings.phi_mps * scale2)
        eta = (settings.eta_mps2 * scale1, settings.eta_mps2 * scale2)
        if self._gains is None or self._ticks % max(1, settings.gain_period_ticks) == 0:
            gamma = (m.bearing[0] - follower.theta, m.bearing[1] - follower.theta)
            rows = output_rows(gamma, self.d_m, None if self.scheme == "l-l" else (y1, y1))
            bound = gain_bound(self.params, follower, rows, (q1, q2), settings.max_disturbance_n, eta)
            if bound.finite or self._gains is None:
                # Where some corner's D is singular the bound is infinite: keep the last finite gains
                # (or, at the very first tick, a large finite one) rather than command infinities.
                self._gains = bound if bound.finite else GainBound((GAIN_CAP, GAIN_CAP), (0, 0), False)
        self._ticks += 1
        k1, k2 = self._gains.k
        if settings.sample_time_s > 0.0:
            # In discrete time the layer must be at least as wide as one sample of the gain moves s,
            # or the law chatters between the actuator limits (see the module docstring).
            beta = settings.sample_time_s * settings.layer_factor
            phi = (max(phi[0], beta * k1), max(phi[1], beta * k2))
        r1 = q1 - k1 * sat(s1, phi[0])
        r2 = q2 - k2 * sat(s2, phi[1])
        (b11, b12), (b21, b22) = m.b
        det = m.det_b
        if abs(det) < 1e-12:  # singular b_hat: no input moves the outputs; leave it to the modes
            u1 = u2 = 0.0
            command = ActuatorCommand(0.0, 0.0, True, True)
        else:
            u1 = (b22 * r1 - b12 * r2) / det
            u2 = (-b21 * r1 + b11 * r2) / det
            command = inputs_from_controller_input(u1, u2, self.params)
        margin = abs(math.sin(m.bearing[1] - m.bearing[0])) if self.scheme == "l-l" else 1.0
        return SlidingModeOutput(command, (u1, u2), m.y, (yd1, yd2), (e1, e2), (s1, s2), phi, eta,
                                 (k1, k2), det, margin, m)


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (SlidingModeOutput,):
    quick_init(_value_type)
