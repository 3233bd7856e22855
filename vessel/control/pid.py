"""PID course keeping for start-up (Sect. 6.1, eq 29-34, corrected: see ERRATA).

    n|n| - n_d|n_d| = -K_Pn u~ - K_Dn u~' - K_In int u~          u~ = u - u_d            (eq 29)
    alpha - alpha_d =  K_Pa th~ + K_Da th~' + K_Ia int th~       th~ = theta - theta_d   (eq 30)
    n_d|n_d| = sign(X_d) sqrt(X_d^2 + Y_d^2) / (2 rho D^4 K_t)    (eq 31, the factor 2 restored)
    alpha_d = atan(Y_d / X_d)                                                             (eq 32)
    X_d = m11 u_d' - m22 v r_d + d11 u_d                                                  (eq 33)
    Y_d = -(1/L)(m33 r_d' - (m11 - m22) u_d v + d33 r_d)          (eq 34, Fossen's sign)

Gains. Table 3's heading gains (3, 0.5 s, 0.4 1/s) work as printed: with about 10 N of thrust the
heading loop m33 s^2 + (d33 + L T K_Da) s + L T K_Pa has poles near -3.2 and -4.9 1/s. Its speed
gains cannot (K_Pn = 0.01 (rev/s)^2 per m/s moves the thrust by 1e-5 N). They are retuned as a thrust
change of 20 N per m/s of speed error and 10 N per m of its integral, divided by 2 rho D^4 K_t to
give n|n| units: with m11 u' = -d11 u + X the speed error then decays with m11 / (d11 + 20) = 0.19 s.
Anti-windup: an integrator only runs while its actuator is not saturated in the same direction, and
is clamped to a magnitude that alone could command the full range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vessel.model.dynamics import HullState
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand, limit_inputs
from vessel.values import quick_init


@dataclass(frozen=True, slots=True)
class PidGains:
    """Course-keeping gains: speed loop in thrust units [N per m/s, N per m, N s per m/s] (divided
    by 2 rho D^4 K_t at run time), heading loop as in Table 3 [rad/rad, s, 1/s]."""

    kp_thrust: float = 20.0
    ki_thrust: float = 10.0
    kd_thrust: float = 0.0
    kp_alpha: float = 3.0
    kd_alpha: float = 0.5
    ki_alpha: float = 0.4


@dataclass(frozen=True, slots=True)
class CourseReference:
    """Desired speed [m/s], its rate [m/s^2], heading [rad], yaw rate [rad/s] and its rate."""

    u: float
    u_dot: float
    theta: float
    r: float
    r_dot: float = 0.0


@dataclass
class CourseKeeping:
    """The PID autopilot; `reset` clears the integrators (on every entry to init)."""

    params: VesselParams
    gains: PidGains = PidGains()
    integral_u: float = 0.0
    integral_theta: float = 0.0

    def reset(self) -> None:
        self.integral_u = 0.0
        self.integral_theta = 0.0

    def feedforward(self, state: HullState, ref: CourseReference) -> tuple[float, float]:
        """Eq 31-34: (n_d|n_d| [(rev/s)^2], alpha_d [rad]) for the reference."""
        p = self.params
        x_d = p.m11 * ref.u_dot - p.m22 * state.v * ref.r + p.d11 * ref.u
        y_d = -(p.m33 * ref.r_dot - (p.m11 - p.m22) * ref.u * state.v + p.d33 * ref.r) / p.lever_arm_m
        n2 = math.copysign(math.hypot(x_d, y_d), x_d) / p.thrust_gain
        alpha = math.atan(y_d / x_d) if x_d != 0.0 else 0.0
        return n2, alpha

    def step(self, dt: float, state: HullState, u_dot: float, ref: CourseReference) -> ActuatorCommand:
        """One step with the measured state and surge acceleration u' [m/s^2]."""
        p, g = self.params, self.gains
        n2_d, alpha_d = self.feedforward(state, ref)
        speed_error = state.u - ref.u
        heading_error = math.remainder(state.theta - ref.theta, math.tau)
        to_n2 = 1.0 / p.thrust_gain
        n2 = n2_d - to_n2 * (g.kp_thrust * speed_error + g.kd_thrust * (u_dot - ref.u_dot)
                             + g.ki_thrust * self.integral_u)
        alpha = alpha_d + (g.kp_alpha * heading_error + g.kd_alpha * (state.r - ref.r)
                           + g.ki_alpha * self.integral_theta)
        n = math.copysign(math.sqrt(abs(n2)), n2)
        command = limit_inputs(n, alpha, p)
        # Anti-windup: integrate only when that does not push further into saturation.
        pushing_speed = command.speed_saturated and (
            (n > p.max_rps and speed_error < 0.0) or (n < 0.0 and speed_error > 0.0))
        if not pushing_speed:
            limit = p.max_thrust_n / max(g.ki_thrust, 1e-9)
            self.integral_u = min(max(self.integral_u + speed_error * dt, -limit), limit)
        pushing_angle = command.angle_saturated and (alpha > 0.0) == (heading_error > 0.0)
        if not pushing_angle:
            limit = p.rudder_limit_rad / max(g.ki_alpha, 1e-9)
            self.integral_theta = min(max(self.integral_theta + heading_error * dt, -limit), limit)
        return command


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (CourseReference,):
    quick_init(_value_type)
