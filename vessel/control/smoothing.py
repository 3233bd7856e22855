"""The follower's own body rates with their sensor noise taken down, before any controller reads them.

The sliding surface s = e' + Lambda e of eq 36 holds the measured rates u, v, r (through y' of eq 20
and 22), and inside the boundary layer the law multiplies s by K / phi (eq 39-40), which in discrete
time may be as large as the control rate (the layer is at least one sample of the gain). With the
Table 2 bounds as white noise at 20 Hz, that passes about 0.02 m/s of noise in s straight to the
actuators: under a following force, where the thrust wanted is small, the command flips between zero
thrust and full rudder from one tick to the next (5 % of a 240 s run saturated, with the servo, slew
limited, never reaching the half of its range).

The navigation gives the body accelerations as well (u', v', r', with their own Table 2 bounds), so
each rate is taken from a complementary filter:

    x_k = a (x_{k-1} + T (x'_{k-1} + x'_k) / 2) + (1 - a) x_measured,k,     a = tau / (tau + T)

The first term carries the rate forward by the measured acceleration (the trapezoid rule), the second
pulls it to the measured rate. For true signals the two agree, so the filter has no lag: its error is
the trapezoid rule's, O(T^3) per step. White rate noise of sigma is cut to
sigma sqrt((1 - a) / (1 + a)) (a = 2/3, tau = 0.1 s at 20 Hz: 0.45 of it), while the acceleration
noise enters integrated over about tau, a T sigma' / sqrt(1 - a^2) (under 0.001 m/s for Table 2). A
bias b in a measured acceleration leaves a bias of about tau b in the rate.

The time constant is a balance: what the filter leaves of the noise is slower than what it takes
away, and the slow part passes into the tracking error. On the 7-vessel wedge, tau = 0.2 s cut the
saturated ticks under a following force from 5 % to 0.15 % but raised the worst calm-water rms
from 0.011 to 0.015 m; 0.1 s gives 0.5 % and 0.012 m, 0.05 s 1 % and 0.012 m.

Positions and heading are left as measured: their noise enters s through Lambda = 0.2 and the
control point's lever d only. A gap in the samples (dt outside (0, `max_gap_s`]) starts the filter
again from the measurement.
"""

from __future__ import annotations

from dataclasses import dataclass

from vessel.model.dynamics import BodyAcceleration, HullState

TIME_CONSTANT_S = 0.1  # tau: a = 2/3 at 20 Hz (see the module docstring)


@dataclass
class RateSmoother:
    """Complementary filter of u, v, r with the measured body accelerations (see the module)."""

    time_constant_s: float = TIME_CONSTANT_S
    max_gap_s: float = 0.5
    _last: tuple[float, float, float, BodyAcceleration] | None = None

    def reset(self) -> None:
        self._last = None

    def update(self, dt: float, state: HullState, accel: BodyAcceleration) -> HullState:
        """The state with its rates filtered; the first call, and the first after a gap, return
        the measured state as it is."""
        last = self._last
        if last is None or not 0.0 < dt <= self.max_gap_s:
            self._last = (state.u, state.v, state.r, accel)
            return state
        u, v, r, before = last
        a = self.time_constant_s / (self.time_constant_s + dt)
        b = 1.0 - a
        h = 0.5 * dt
        u = a * (u + h * (before.u_dot + accel.u_dot)) + b * state.u
        v = a * (v + h * (before.v_dot + accel.v_dot)) + b * state.v
        r = a * (r + h * (before.r_dot + accel.r_dot)) + b * state.r
        self._last = (u, v, r, accel)
        return HullState(state.x, state.y, state.theta, u, v, r)
