"""Output trajectory planner (Sect. 5.3, eq 26-28, in closed form as in ERRATA).

From the outputs at the moment formation control is entered, each desired output moves to its final
value along the quintic with zero rate and acceleration at both ends:

    y_d(t) = y0 + (yf - y0)(10 s^3 - 15 s^4 + 6 s^5),  s = (t - t0) / T      (eq 27)

Its peak rate 15 |yf - y0| / (8 T) is held to `max_rate` (eq 28): T = 15 |yf - y0| / (8 max_rate).
The printed right-hand side of eq 27 should read [l0, 0, 0, l_d, 0, 0] (ERRATA).

Both outputs share one duration, the longer of the two that eq 28 gives (each channel's peak rate
then stays within its bound). With one shared s(t), the planned outputs move along the straight
segment from (y1_0, y2_0) to (y1_f, y2_f). For l-l this matters: the distances a point can have from
two leaders a base b apart form the convex set |l13 - l23| <= b <= l13 + l23, whose edge is the
collinear (singular, det(b_hat) = 0) configuration, so the margin to each edge moves linearly along
the plan and is never less than at its ends. Planned apart, the shorter move finishes first and the
plan can bend to the edge: a follower 6 m behind a 3 m slot in the wedge was planned to within 1 m of
its leaders' line and never got in. Each planned distance also moves monotonically between its start
and its target, so the follower never comes nearer a leader than the nearer of the two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class QuinticSegment:
    """One output's planned move from `start` to `target` over `duration_s` from `t0`."""

    t0: float
    start: float
    target: float
    duration_s: float

    def sample(self, t: float) -> tuple[float, float, float]:
        """(y_d, y_d', y_d'') at time t; constant at the ends."""
        if self.duration_s <= 0.0 or t >= self.t0 + self.duration_s:
            return self.target, 0.0, 0.0
        if t <= self.t0:
            return self.start, 0.0, 0.0
        T = self.duration_s
        s = (t - self.t0) / T
        delta = self.target - self.start
        s2 = s * s
        value = self.start + delta * s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
        rate = delta * 30.0 * s2 * (1.0 - s) ** 2 / T
        accel = delta * 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (T * T)
        return value, rate, accel


def plan(t0: float, start: float, target: float, max_rate: float) -> QuinticSegment:
    """Eq 27-28: the quintic from `start` to `target` whose peak rate is `max_rate` (> 0)."""
    if max_rate <= 0.0 or not math.isfinite(max_rate):
        raise ValueError(f"the planner's maximum rate must be positive, not {max_rate}")
    return QuinticSegment(t0, start, target, 15.0 * abs(target - start) / (8.0 * max_rate))


@dataclass(frozen=True, slots=True)
class OutputPlan:
    """Both outputs' plans; seeded from the measured outputs whenever formation control starts."""

    first: QuinticSegment
    second: QuinticSegment

    def sample(self, t: float) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """((y1_d, y2_d), (y1_d', y2_d'), (y1_d'', y2_d''))."""
        a = self.first.sample(t)
        b = self.second.sample(t)
        return (a[0], b[0]), (a[1], b[1]), (a[2], b[2])

    @property
    def end_s(self) -> float:
        return max(self.first.t0 + self.first.duration_s, self.second.t0 + self.second.duration_s)


def seed(t0: float, measured: tuple[float, float], targets: tuple[float, float],
         max_rates: tuple[float, float]) -> OutputPlan:
    """Both outputs from where they are to their targets over one shared duration (eq 27-28, the
    longer of the two channels' own; see the module docstring)."""
    first = plan(t0, measured[0], targets[0], max_rates[0])
    second = plan(t0, measured[1], targets[1], max_rates[1])
    duration = max(first.duration_s, second.duration_s)
    return OutputPlan(QuinticSegment(t0, measured[0], targets[0], duration),
                      QuinticSegment(t0, measured[1], targets[1], duration))
