"""Virtual-leader trajectories: pure functions of time, exact in position, velocity and acceleration.

Every trajectory answers `sample(t)` for a float or an array of times with heading, yaw rate and yaw
acceleration as well (the followers' models need leader accelerations). Times before 0 extrapolate
straight back along the initial heading at the initial speed.

- `StraightLine`: eq 49 (ERRATA: x is the integral of the speed), speed ramping from an initial
  value to the cruise value with time constant `ramp_s`: u(t) = u_f + (u_0 - u_f) exp(-t / ramp_s).
- `Circle`: eq 52 (ERRATA: concentric circles), constant speed and yaw rate, optionally after a
  straight lead-in at its own speed.
- `ZigZag`: constant forward speed, heading swinging between base +- amplitude; each turn is a
  7th-order polynomial in time (zero yaw rate, yaw acceleration and jerk at both ends), so the motion
  is smooth through the joins (the paper's "seven-order polynomial").
- `Waypoints`: straight legs joined by the same 7th-order turns, placed symmetrically about each
  corner; constant speed; straight on past the last point.

Positions inside polynomial turns come from 24-point Gauss-Legendre quadrature of the velocity, exact
to rounding for these smooth integrands (the tests compare with adaptive quadrature).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vessel.errors import InputError

FloatArray = NDArray[np.float64]
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(24)
SMOOTHSTEP_PEAK_RATE = 35.0 / 16.0  # max of S7'(s) on [0, 1], at s = 1/2


@dataclass(frozen=True, slots=True)
class TrajectorySample:
    """Kinematics of a leader's CG, each field shaped like the times asked for.

    x, y [m], x_dot, y_dot [m/s], x_ddot, y_ddot [m/s^2]: global NED.
    theta [rad], r [rad/s], r_dot [rad/s^2]: heading (tangent to the path) and its derivatives.
    """

    x: FloatArray
    y: FloatArray
    x_dot: FloatArray
    y_dot: FloatArray
    x_ddot: FloatArray
    y_ddot: FloatArray
    theta: FloatArray
    r: FloatArray
    r_dot: FloatArray

    @property
    def speed(self) -> FloatArray:
        return np.hypot(self.x_dot, self.y_dot)


class Trajectory(Protocol):
    """A virtual leader's motion."""

    @property
    def kind(self) -> str: ...

    def sample(self, t: ArrayLike) -> TrajectorySample: ...


def _heading_vectors(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    return np.cos(theta), np.sin(theta)


def _constant_turn(
    x: FloatArray, y: FloatArray, theta: FloatArray, speed: FloatArray, accel: FloatArray,
    r: FloatArray, r_dot: FloatArray,
) -> TrajectorySample:
    """Assemble a sample of motion tangent to the path: v = u e, a = u' e + u r e_perp."""
    c, s = _heading_vectors(theta)
    return TrajectorySample(
        x=x, y=y,
        x_dot=speed * c, y_dot=speed * s,
        x_ddot=accel * c - speed * r * s, y_ddot=accel * s + speed * r * c,
        theta=theta, r=r, r_dot=r_dot,
    )


@dataclass(frozen=True, slots=True)
class StraightLine:
    """Eq 49 generalised: start (x0, y0) [m], heading [rad], cruise speed [m/s] reached from
    `initial_speed` with time constant `ramp_s` [s] (the paper: 5 s from the follower's speed)."""

    x0: float
    y0: float
    heading: float
    speed: float
    initial_speed: float | None = None
    ramp_s: float = 5.0
    kind: str = "line"

    def sample(self, t: ArrayLike) -> TrajectorySample:
        t = np.asarray(t, dtype=float)
        u0 = self.speed if self.initial_speed is None else self.initial_speed
        du = u0 - self.speed
        if self.ramp_s > 0.0 and du != 0.0:
            decay = np.exp(-np.maximum(t, 0.0) / self.ramp_s)
            dist = self.speed * t + du * self.ramp_s * (1.0 - decay)
            speed = self.speed + du * decay
            accel = -du / self.ramp_s * decay
            before = t < 0.0
            dist = np.where(before, u0 * t, dist)
            speed = np.where(before, u0, speed)
            accel = np.where(before, 0.0, accel)
        else:
            dist, speed, accel = self.speed * t, np.full_like(t, self.speed), np.zeros_like(t)
        c, s = math.cos(self.heading), math.sin(self.heading)
        zero = np.zeros_like(t)
        return _constant_turn(self.x0 + dist * c, self.y0 + dist * s, zero + self.heading,
                              speed, accel, zero, zero)


@dataclass(frozen=True, slots=True)
class Circle:
    """Eq 52 generalised: from (x0, y0) on `heading` [rad], a straight lead-in of `lead_in_s` [s] at
    `lead_in_speed` [m/s] (default: `speed`), then a circle at `speed` [m/s] and `yaw_rate`
    [rad/s] (< 0 a port turn; radius speed / |yaw_rate|)."""

    x0: float
    y0: float
    heading: float
    speed: float
    yaw_rate: float
    lead_in_s: float = 0.0
    lead_in_speed: float | None = None
    kind: str = "circle"

    @property
    def radius_m(self) -> float:
        return abs(self.speed / self.yaw_rate)

    def sample(self, t: ArrayLike) -> TrajectorySample:
        t = np.asarray(t, dtype=float)
        v_in = self.speed if self.lead_in_speed is None else self.lead_in_speed
        c0, s0 = math.cos(self.heading), math.sin(self.heading)
        ex = self.x0 + v_in * self.lead_in_s * c0
        ey = self.y0 + v_in * self.lead_in_s * s0
        signed_radius = self.speed / self.yaw_rate
        cx, cy = ex - signed_radius * s0, ey + signed_radius * c0
        turning = t >= self.lead_in_s
        tau = np.where(turning, t - self.lead_in_s, 0.0)
        theta = self.heading + self.yaw_rate * tau
        zero = np.zeros_like(t)
        on_circle = _constant_turn(
            cx + signed_radius * np.sin(theta), cy - signed_radius * np.cos(theta), theta,
            zero + self.speed, zero, zero + self.yaw_rate, zero,
        )
        dist = v_in * t
        straight = _constant_turn(self.x0 + dist * c0, self.y0 + dist * s0, zero + self.heading,
                                  zero + v_in, zero, zero, zero)
        return _select(turning, on_circle, straight)


def _select(mask: NDArray[np.bool_], yes: TrajectorySample, no: TrajectorySample) -> TrajectorySample:
    return TrajectorySample(*(np.where(mask, getattr(yes, f), getattr(no, f))
                              for f in TrajectorySample.__slots__))


def smoothstep7(s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """S(s) = 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7 and its first two derivatives, s in [0, 1].

    S(0) = 0, S(1) = 1, and S', S'', S''' vanish at both ends.
    """
    s2 = s * s
    value = s2 * s2 * (35.0 - 84.0 * s + 70.0 * s2 - 20.0 * s2 * s)
    one = 1.0 - s
    first = 140.0 * s2 * s * one**3
    second = 420.0 * s2 * one * one * (1.0 - 2.0 * s)
    return value, first, second


@dataclass(frozen=True, slots=True)
class _Segment:
    start_s: float  # time the segment starts [s]
    duration_s: float  # math.inf for the last, open-ended straight
    theta0: float
    turn: float  # heading change over the segment (0 for a straight) [rad]
    x0: float
    y0: float


class _SegmentPath:
    """Constant speed along straights and 7th-order turns laid end to end."""

    def __init__(self, x0: float, y0: float, speed: float,
                 pieces: list[tuple[float, float]], theta0: float) -> None:
        """`pieces`: (duration_s, heading change) in order; a zero change is a straight."""
        self.speed = speed
        segments: list[_Segment] = []
        t, x, y, theta = 0.0, x0, y0, theta0
        for duration, turn in pieces:
            segments.append(_Segment(t, duration, theta, turn, x, y))
            if math.isfinite(duration):
                dx, dy = self._advance(segments[-1], np.array([duration]))
                x, y = x + float(dx[0]), y + float(dy[0])
                t += duration
                theta += turn
        self.segments = segments
        self.end = (t, x, y, theta)
        self._starts = np.array([seg.start_s for seg in segments])

    def _advance(self, seg: _Segment, tau: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Displacement after `tau` seconds into `seg`."""
        if seg.turn == 0.0:
            return (self.speed * tau * math.cos(seg.theta0), self.speed * tau * math.sin(seg.theta0))
        nodes = 0.5 * (tau[:, None] * (_GL_NODES[None, :] + 1.0))
        theta = seg.theta0 + seg.turn * smoothstep7(nodes / seg.duration_s)[0]
        half = 0.5 * tau * self.speed
        return (half * (np.cos(theta) @ _GL_WEIGHTS), half * (np.sin(theta) @ _GL_WEIGHTS))

    def sample(self, t: FloatArray) -> TrajectorySample:
        """Sample at times within [0, end] (or beyond, if the last segment is open)."""
        index = np.clip(np.searchsorted(self._starts, t, side="right") - 1, 0, len(self.segments) - 1)
        x = np.empty_like(t)
        y = np.empty_like(t)
        theta = np.empty_like(t)
        r = np.zeros_like(t)
        r_dot = np.zeros_like(t)
        for k, seg in enumerate(self.segments):
            mask = index == k
            if not mask.any():
                continue
            tau = t[mask] - seg.start_s
            dx, dy = self._advance(seg, tau)
            x[mask] = seg.x0 + dx
            y[mask] = seg.y0 + dy
            if seg.turn == 0.0:
                theta[mask] = seg.theta0
            else:
                value, first, second = smoothstep7(tau / seg.duration_s)
                theta[mask] = seg.theta0 + seg.turn * value
                r[mask] = seg.turn * first / seg.duration_s
                r_dot[mask] = seg.turn * second / seg.duration_s**2
        zero = np.zeros_like(t)
        return _constant_turn(x, y, theta, zero + self.speed, zero, r, r_dot)


def _extrapolate_back(t: FloatArray, x0: float, y0: float, theta0: float, speed: float,
                      ahead: TrajectorySample) -> TrajectorySample:
    zero = np.zeros_like(t)
    before = _constant_turn(x0 + speed * t * math.cos(theta0), y0 + speed * t * math.sin(theta0),
                            zero + theta0, zero + speed, zero, zero, zero)
    return _select(t < 0.0, before, ahead)


class ZigZag:
    """Heading swings between heading +- amplitude at constant speed: hold `leg_s` on each side,
    turn in `turn_s` with a 7th-order polynomial. Starts half-way through a hold at +amplitude."""

    kind = "zigzag"

    def __init__(self, x0: float, y0: float, heading: float, speed: float, amplitude: float,
                 leg_s: float, turn_s: float) -> None:
        if turn_s <= 0.0 or leg_s < 0.0:
            raise InputError("a zig-zag needs turn_s > 0 and leg_s >= 0")
        self.x0, self.y0, self.heading, self.speed = x0, y0, heading, speed
        self.amplitude, self.leg_s, self.turn_s = amplitude, leg_s, turn_s
        pieces = [(0.5 * leg_s, 0.0), (turn_s, -2.0 * amplitude), (leg_s, 0.0),
                  (turn_s, 2.0 * amplitude), (0.5 * leg_s, 0.0)]
        pieces = [p for p in pieces if p[0] > 0.0]
        self._period = _SegmentPath(0.0, 0.0, speed, pieces, heading + amplitude)
        self.period_s, self._dx, self._dy, _ = self._period.end

    def sample(self, t: ArrayLike) -> TrajectorySample:
        t = np.asarray(t, dtype=float)
        flat = np.atleast_1d(t)
        cycles = np.floor(np.maximum(flat, 0.0) / self.period_s)
        local = self._period.sample(np.maximum(flat, 0.0) - cycles * self.period_s)
        ahead = TrajectorySample(
            self.x0 + cycles * self._dx + local.x, self.y0 + cycles * self._dy + local.y,
            local.x_dot, local.y_dot, local.x_ddot, local.y_ddot, local.theta, local.r, local.r_dot,
        )
        out = _extrapolate_back(flat, self.x0, self.y0, self.heading + self.amplitude, self.speed,
                                ahead)
        return TrajectorySample(*(getattr(out, f).reshape(t.shape) for f in TrajectorySample.__slots__))


class Waypoints:
    """Straight legs through `points` [(x, y) m] at constant `speed`, joined by 7th-order turns whose
    peak yaw rate is `max_yaw_rate` [rad/s]; straight on past the last point."""

    kind = "waypoints"

    def __init__(self, points: list[tuple[float, float]], speed: float, max_yaw_rate: float) -> None:
        if len(points) < 2:
            raise InputError("a waypoint trajectory needs at least two points")
        if speed <= 0.0 or max_yaw_rate <= 0.0:
            raise InputError("a waypoint trajectory needs speed > 0 and max_yaw_rate > 0")
        self.points, self.speed, self.max_yaw_rate = points, speed, max_yaw_rate
        legs = [(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(points)]
        lengths = [math.hypot(*leg) for leg in legs]
        if min(lengths) <= 0.0:
            raise InputError("two consecutive waypoints coincide")
        headings = [math.atan2(leg[1], leg[0]) for leg in legs]
        turns = [math.remainder(b - a, math.tau) for a, b in itertools.pairwise(headings)]
        for k, turn in enumerate(turns, start=1):
            if abs(turn) > math.radians(150.0):
                raise InputError(
                    f"the turn at waypoint {k} is {math.degrees(turn):.0f} deg; at most 150 deg is possible"
                )
        # Each turn takes T = S7'max |turn| / max_yaw_rate and starts and ends a distance e from its
        # corner (the heading profile is antisymmetric about its middle, so the path is symmetric).
        durations = [SMOOTHSTEP_PEAK_RATE * abs(turn) / max_yaw_rate for turn in turns]
        setbacks = []
        for turn, duration in zip(turns, durations, strict=True):
            if turn == 0.0:
                setbacks.append(0.0)
                continue
            probe = _SegmentPath(0.0, 0.0, speed, [(duration, turn)], 0.0)
            _, dx, dy, _ = probe.end
            setbacks.append(math.hypot(dx, dy) / (2.0 * math.cos(0.5 * turn)))
        pieces: list[tuple[float, float]] = []
        for k, length in enumerate(lengths):
            before = setbacks[k - 1] if k > 0 else 0.0
            after = setbacks[k] if k < len(turns) else 0.0
            straight = length - before - after
            if straight < -1e-9:
                raise InputError(
                    f"waypoints {k} and {k + 1} are {length:.2f} m apart but the turns at their ends "
                    f"need {before + after:.2f} m; move them apart or allow a faster yaw rate"
                )
            if straight > 0.0:
                pieces.append((straight / speed, 0.0))
            if k < len(turns) and turns[k] != 0.0:
                pieces.append((durations[k], turns[k]))
        pieces.append((math.inf, 0.0))
        self._path = _SegmentPath(points[0][0], points[0][1], speed, pieces, headings[0])
        self.heading0 = headings[0]

    def sample(self, t: ArrayLike) -> TrajectorySample:
        t = np.asarray(t, dtype=float)
        flat = np.atleast_1d(t)
        ahead = self._path.sample(np.maximum(flat, 0.0))
        out = _extrapolate_back(flat, self.points[0][0], self.points[0][1], self.heading0,
                                self.speed, ahead)
        return TrajectorySample(*(getattr(out, f).reshape(t.shape) for f in TrajectorySample.__slots__))
