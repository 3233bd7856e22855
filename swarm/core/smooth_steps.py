"""A value moved by smooth steps: the fleet's course alteration and speed factor while it gives way.

A step's rate comes on by S(s) = 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7 (0 to 1 with its first three
derivatives zero at both ends) over `RAMP_S`, holds, and goes off the same way, so the value, its
rate, acceleration and jerk are continuous and the value moves at the greatest rate allowed for
most of the step. A step asked for while others are under way adds to them, so the sum stays as
smooth whatever is asked when. The same `Course` gives the pilot's jets
(`jet`) and the rule's foresight of the fleet's track (`along`, on numpy arrays of times), so the
two cannot disagree on how the fleet turns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
RAMP_S = 20.0  # a step's rate comes on and goes off over this [s]


def smooth_step(s: float) -> tuple[float, float, float, float]:
    """S(s) on [0, 1] (0 before, 1 after) and its first three derivatives in s."""
    if s <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0, 0.0
    return (s ** 4 * (35.0 - 84.0 * s + 70.0 * s * s - 20.0 * s ** 3),
            s ** 3 * (140.0 - 420.0 * s + 420.0 * s * s - 140.0 * s ** 3),
            s * s * (420.0 - 1680.0 * s + 2100.0 * s * s - 840.0 * s ** 3),
            s * (840.0 - 5040.0 * s + 8400.0 * s * s - 4200.0 * s ** 3))


def _ramp_integral(s: float) -> float:
    """The integral of S from 0 to s."""
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return s - 0.5
    return s ** 5 * (7.0 - 14.0 * s + 10.0 * s * s - 2.5 * s ** 3)


Step = tuple[float, float, float]  # (start [s], size, cruise [s]): a ramped step of `RAMP_S` ramps


def cruise_s(size: float, max_rate: float) -> float:
    """How long a step of `size` runs at its rate between its ramps, at no more than `max_rate`."""
    return max(RAMP_S, abs(size) / max(max_rate, 1e-9))


@dataclass(frozen=True, slots=True)
class Course:
    """`base` plus the steps under way (times on one clock: the run's, or from now).

    A step of `size` from `start` has a rate r = size / cruise that comes on by S over `RAMP_S`,
    holds for the cruise and goes off by S over `RAMP_S`: it is done `cruise + RAMP_S` after its
    start, and its value, rate, acceleration and jerk are continuous throughout."""

    base: float
    steps: tuple[Step, ...] = ()

    @property
    def target(self) -> float:
        return self.base + sum(step[1] for step in self.steps)

    def then(self, target: float, start_s: float, max_rate: float) -> Course:
        """Another step from `start_s`, to `target`, no faster than `max_rate`."""
        size = target - self.target
        if size == 0.0:
            return self
        return Course(self.base, (*self.steps, (start_s, size, cruise_s(size, max_rate))))

    def settled(self, now_s: float) -> Course:
        """The same, the steps done by `now_s` folded into the base."""
        done = [s for s in self.steps if now_s >= s[0] + s[2] + RAMP_S]
        if not done:
            return self
        return Course(self.base + sum(s[1] for s in done), tuple(s for s in self.steps if s not in done))

    def from_now(self, now_s: float) -> Course:
        """The same with its times from `now_s`."""
        return Course(self.base, tuple((start - now_s, size, cruise) for start, size, cruise in self.steps))

    def jet(self, t: float) -> tuple[float, float, float, float, float]:
        """The value and its derivatives / j! at t (a jet of `formation_config.instant`)."""
        value, rate, accel, jerk = self.base, 0.0, 0.0, 0.0
        for start, size, cruise in self.steps:
            r = size / cruise
            a, b = (t - start) / RAMP_S, (t - start - cruise) / RAMP_S
            on, off = smooth_step(a), smooth_step(b)
            value += r * RAMP_S * (_ramp_integral(a) - _ramp_integral(b))
            rate += r * (on[0] - off[0])
            accel += r / RAMP_S * (on[1] - off[1])
            jerk += r / RAMP_S ** 2 * (on[2] - off[2])
        return (value, rate, 0.5 * accel, jerk / 6.0, 0.0)

    def along(self, t: FloatArray) -> FloatArray:
        """The value at each time of `t`."""
        out = np.full_like(t, self.base, dtype=float)
        for start, size, cruise in self.steps:
            a = (t - start) / RAMP_S
            out = out + size / cruise * RAMP_S * (_integrals(a) - _integrals(a - cruise / RAMP_S))
        return out


def _integrals(s: FloatArray) -> FloatArray:
    inside = np.clip(s, 0.0, 1.0)
    poly = inside ** 5 * (7.0 - 14.0 * inside + 10.0 * inside * inside - 2.5 * inside ** 3)
    out: FloatArray = np.where(s >= 1.0, s - 0.5, poly)
    return out
