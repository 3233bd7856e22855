"""The steady formation at one instant, on plain floats: what a node computes every tick.

The same jets as `formation_config.jets` and the same construction as `formation_config.steady`
(a virtual leader's node from its trajectory, a vessel's from its leaders' nodes), but each jet is
a tuple of its `ORDER + 1` normalised Taylor coefficients at one instant. On one instant numpy's
per-operation overhead is most of the cost of a jet on one-sample arrays; on floats a node costs a
tenth of it. Operations follow the array version's recurrences term by term and in the same order,
so the two agree to rounding: +, -, *, / and square roots are the same IEEE operations, and only
sin, cos, atan2 and hypot come from `math` here and from numpy there (a test holds them within
1e-12 of each other, relative to the size of each coefficient).

Every node builds its reference with these functions (`formation_config.references`), and both
simulation engines build the references they publish for virtual leaders and check against with
them too, so that lockstep processes and the in-process engine compute the same to the bit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from formation_config.jets import ORDER
from formation_config.model import LL, Leader, LPsi, Vessel
from formation_config.trajectories import Circle, StraightLine, Trajectory
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.values import quick_init

Coeffs = tuple[float, ...]
"""A jet at one instant: c[j] = f^(j)(t) / j! for j = 0..len - 1."""


@dataclass(frozen=True, slots=True)
class Reference:
    """A node's CG and heading at one instant as jets (`ORDER + 1` coefficients each)."""

    cg_x: Coeffs
    cg_y: Coeffs
    heading: Coeffs


@dataclass(frozen=True, slots=True)
class Sample:
    """A trajectory at one instant (`Trajectory.sample` at [t], as floats; speed as numpy has it)."""

    x: float
    y: float
    x_dot: float
    y_dot: float
    x_ddot: float
    y_ddot: float
    theta: float
    r: float
    r_dot: float
    speed: float


def _turning(x: float, y: float, theta: float, speed: float, accel: float, r: float, r_dot: float) -> Sample:
    """`formation_config.trajectories._constant_turn` at one instant."""
    c, s = math.cos(theta), math.sin(theta)
    x_dot, y_dot = speed * c, speed * s
    return Sample(x, y, x_dot, y_dot, accel * c - speed * r * s, accel * s + speed * r * c, theta, r, r_dot,
                  math.hypot(x_dot, y_dot))


def _line_at(line: StraightLine, t: float) -> Sample:
    u0 = line.speed if line.initial_speed is None else line.initial_speed
    du = u0 - line.speed
    if line.ramp_s > 0.0 and du != 0.0:
        if t < 0.0:
            dist, speed, accel = u0 * t, u0, 0.0
        else:
            decay = math.exp(-max(t, 0.0) / line.ramp_s)
            dist = line.speed * t + du * line.ramp_s * (1.0 - decay)
            speed = line.speed + du * decay
            accel = -du / line.ramp_s * decay
    else:
        dist, speed, accel = line.speed * t, line.speed, 0.0
    c, s = math.cos(line.heading), math.sin(line.heading)
    return _turning(line.x0 + dist * c, line.y0 + dist * s, 0.0 + line.heading, speed, accel, 0.0, 0.0)


def _circle_at(circle: Circle, t: float) -> Sample:
    v_in = circle.speed if circle.lead_in_speed is None else circle.lead_in_speed
    c0, s0 = math.cos(circle.heading), math.sin(circle.heading)
    if t >= circle.lead_in_s:
        ex = circle.x0 + v_in * circle.lead_in_s * c0
        ey = circle.y0 + v_in * circle.lead_in_s * s0
        radius = circle.speed / circle.yaw_rate  # signed
        cx, cy = ex - radius * s0, ey + radius * c0
        theta = circle.heading + circle.yaw_rate * (t - circle.lead_in_s)
        return _turning(cx + radius * math.sin(theta), cy - radius * math.cos(theta), theta, 0.0 + circle.speed,
                        0.0, 0.0 + circle.yaw_rate, 0.0)
    dist = v_in * t
    return _turning(circle.x0 + dist * c0, circle.y0 + dist * s0, 0.0 + circle.heading, 0.0 + v_in, 0.0, 0.0, 0.0)


def sample_at(trajectory: Trajectory, t: float) -> Sample:
    """The trajectory at t (one evaluation serves a leader's state and its reference): lines and
    circles on floats (their `sample`'s operations, `math` for numpy's functions), any other
    trajectory through its `sample` at [t]."""
    if isinstance(trajectory, StraightLine):
        return _line_at(trajectory, t)
    if isinstance(trajectory, Circle):
        return _circle_at(trajectory, t)
    s = trajectory.sample(np.array([t]))
    return Sample(float(s.x[0]), float(s.y[0]), float(s.x_dot[0]), float(s.y_dot[0]), float(s.x_ddot[0]),
                  float(s.y_ddot[0]), float(s.theta[0]), float(s.r[0]), float(s.r_dot[0]), float(s.speed[0]))


def body_state_of(s: Sample) -> tuple[HullState, BodyAcceleration]:
    """A leader's state and body accelerations from its sample (`body_state`)."""
    along = (s.x_dot * s.x_ddot + s.y_dot * s.y_ddot) / s.speed if s.speed > 0.0 else 0.0
    return HullState(s.x, s.y, s.theta, s.speed, 0.0, s.r), BodyAcceleration(along, 0.0, s.r_dot)


def body_state(trajectory: Trajectory, t: float) -> tuple[HullState, BodyAcceleration]:
    """A leader's state at t as a hull would report it: its state and body accelerations.

    Motion is tangent to the path, so v = 0, u is the speed, u' the acceleration along the path,
    v' = 0 and r' the yaw acceleration. The leader processes and both engines use this, so that
    followers see the same numbers either way.
    """
    return body_state_of(sample_at(trajectory, t))


# --- jets on tuples (the recurrences of formation_config.jets.Jet) -------------------------------

# Jets of five coefficients (every reference's order) are written out: the same operation on each
# coefficient as the general `map`, a - b being a + (-b) to the bit.

def add(a: Coeffs, b: Coeffs) -> Coeffs:
    if len(a) == 5 and len(b) == 5:
        a0, a1, a2, a3, a4 = a
        b0, b1, b2, b3, b4 = b
        return (a0 + b0, a1 + b1, a2 + b2, a3 + b3, a4 + b4)
    return tuple(map(float.__add__, a, b))


def sub(a: Coeffs, b: Coeffs) -> Coeffs:
    if len(a) == 5 and len(b) == 5:
        a0, a1, a2, a3, a4 = a
        b0, b1, b2, b3, b4 = b
        return (a0 - b0, a1 - b1, a2 - b2, a3 - b3, a4 - b4)
    return tuple(map(float.__add__, a, map(float.__neg__, b)))  # a + (-b), as the array version


def scale(a: Coeffs, k: float) -> Coeffs:
    k = float(k)
    if len(a) == 5:
        a0, a1, a2, a3, a4 = a
        return (a0 * k, a1 * k, a2 * k, a3 * k, a4 * k)
    return tuple(map(k.__rmul__, a))


def shift(a: Coeffs, k: float) -> Coeffs:
    """a + k (a constant)."""
    return (a[0] + k, *a[1:])


def mul(a: Coeffs, b: Coeffs) -> Coeffs:
    """The Cauchy product, each sum from 0 as the array version's (written out for the orders used)."""
    if len(a) == 5:
        a0, a1, a2, a3, a4 = a
        b0, b1, b2, b3, b4 = b
        return (0.0 + a0 * b0, 0.0 + a0 * b1 + a1 * b0, 0.0 + a0 * b2 + a1 * b1 + a2 * b0,
                0.0 + a0 * b3 + a1 * b2 + a2 * b1 + a3 * b0,
                0.0 + a0 * b4 + a1 * b3 + a2 * b2 + a3 * b1 + a4 * b0)
    if len(a) == 4:
        a0, a1, a2, a3 = a
        b0, b1, b2, b3 = b
        return (0.0 + a0 * b0, 0.0 + a0 * b1 + a1 * b0, 0.0 + a0 * b2 + a1 * b1 + a2 * b0,
                0.0 + a0 * b3 + a1 * b2 + a2 * b1 + a3 * b0)
    out = []
    for n in range(len(a)):
        s = 0.0 + a[0] * b[n]
        for j in range(1, n + 1):
            s += a[j] * b[n - j]
        out.append(s)
    return tuple(out)


def div(a: Coeffs, b: Coeffs) -> Coeffs:
    if len(a) == 5 and len(b) >= 5:  # the loop below written out, each sum from 0 in its order
        a0, a1, a2, a3, a4 = a
        b0, b1, b2, b3, b4 = b[:5]
        q0 = (a0 - 0.0) / b0
        q1 = (a1 - (0.0 + b1 * q0)) / b0
        q2 = (a2 - (0.0 + b1 * q1 + b2 * q0)) / b0
        q3 = (a3 - (0.0 + b1 * q2 + b2 * q1 + b3 * q0)) / b0
        return q0, q1, q2, q3, (a4 - (0.0 + b1 * q3 + b2 * q2 + b3 * q1 + b4 * q0)) / b0
    q: list[float] = []
    b0 = b[0]
    for n in range(len(a)):
        s = 0.0
        for j in range(1, n + 1):
            s += b[j] * q[n - j]
        q.append((a[n] - s) / b0)
    return tuple(q)


def sqrt(a: Coeffs) -> Coeffs:
    if len(a) == 5:  # the loop below written out, each sum from 0 in its order
        a0, a1, a2, a3, a4 = a
        s0 = math.sqrt(a0)
        s1 = (a1 - 0.0) / (2.0 * s0)
        s2 = (a2 - (0.0 + s1 * s1)) / (2.0 * s0)
        s3 = (a3 - (0.0 + s1 * s2 + s2 * s1)) / (2.0 * s0)
        return s0, s1, s2, s3, (a4 - (0.0 + s1 * s3 + s2 * s2 + s3 * s1)) / (2.0 * s0)
    s0 = math.sqrt(a[0])
    s = [s0]
    for n in range(1, len(a)):
        acc = 0.0
        for j in range(1, n):
            acc += s[j] * s[n - j]
        s.append((a[n] - acc) / (2.0 * s0))
    return tuple(s)


def sin_cos(u: Coeffs) -> tuple[Coeffs, Coeffs]:
    """sin u and cos u from (sin u)' = u' cos u, (cos u)' = -u' sin u, each sum from 0 (as the array's)."""
    s0, c0 = math.sin(u[0]), math.cos(u[0])
    if len(u) in (4, 5):
        w1, w2, w3 = u[1], 2 * u[2], 3 * u[3]
        s1, c1 = (0.0 + w1 * c0) / 1, -(0.0 + w1 * s0) / 1
        s2, c2 = (0.0 + w1 * c1 + w2 * c0) / 2, -(0.0 + w1 * s1 + w2 * s0) / 2
        s3, c3 = (0.0 + w1 * c2 + w2 * c1 + w3 * c0) / 3, -(0.0 + w1 * s2 + w2 * s1 + w3 * s0) / 3
        if len(u) == 4:
            return (s0, s1, s2, s3), (c0, c1, c2, c3)
        w4 = 4 * u[4]
        s4 = (0.0 + w1 * c3 + w2 * c2 + w3 * c1 + w4 * c0) / 4
        c4 = -(0.0 + w1 * s3 + w2 * s2 + w3 * s1 + w4 * s0) / 4
        return (s0, s1, s2, s3, s4), (c0, c1, c2, c3, c4)
    s, c = [s0], [c0]
    for n in range(1, len(u)):
        ss = cc = 0.0
        for j in range(1, n + 1):
            ss += j * u[j] * c[n - j]
            cc += j * u[j] * s[n - j]
        s.append(ss / n)
        c.append(-cc / n)
    return tuple(s), tuple(c)


def derivative(a: Coeffs) -> Coeffs:
    if len(a) == 5:
        _, a1, a2, a3, a4 = a
        return (a1 * 1.0, a2 * 2.0, a3 * 3.0, a4 * 4.0)
    return tuple(map(float.__mul__, a[1:], _COUNT[: len(a) - 1]))


def integral(a: Coeffs, start: float) -> Coeffs:
    return (start, *map(float.__truediv__, a, _COUNT[: len(a)]))


_COUNT = tuple(float(j) for j in range(1, 2 * ORDER + 2))


def padded(a: Coeffs, order: int) -> Coeffs:
    return a[: order + 1] if len(a) > order else a + (0.0,) * (order + 1 - len(a))


def atan2(y: Coeffs, x: Coeffs) -> Coeffs:
    """theta = atan2(y, x) as a jet of the same order (`formation_config.jets.atan2`)."""
    if len(x) == 4 and len(y) == 4:
        return _atan2_order_3(y, x)
    k = len(x) - 2
    xs, ys = padded(x, k), padded(y, k)
    rate = div(sub(mul(xs, derivative(y)), mul(ys, derivative(x))), add(mul(xs, xs), mul(ys, ys)))
    return integral(rate, math.atan2(y[0], x[0]))


def _atan2_order_3(y: Coeffs, x: Coeffs) -> Coeffs:
    """`atan2` of two jets of four coefficients (a control point's velocity: every vessel's
    reference heading, each tick), each step written out with the operations of the general path
    in its order (`mul`, `sub` as a - b, `add`, `div`, `integral`): the same bits."""
    x0, x1, x2, x3 = x
    y0, y1, y2, y3 = y
    dx0, dx1, dx2 = x1 * 1.0, x2 * 2.0, x3 * 3.0  # derivative
    dy0, dy1, dy2 = y1 * 1.0, y2 * 2.0, y3 * 3.0
    # numerator mul(xs, y') - mul(ys, x'), denominator mul(xs, xs) + mul(ys, ys), xs and ys to order 2
    n0 = (0.0 + x0 * dy0) - (0.0 + y0 * dx0)
    n1 = (0.0 + x0 * dy1 + x1 * dy0) - (0.0 + y0 * dx1 + y1 * dx0)
    n2 = (0.0 + x0 * dy2 + x1 * dy1 + x2 * dy0) - (0.0 + y0 * dx2 + y1 * dx1 + y2 * dx0)
    m0 = (0.0 + x0 * x0) + (0.0 + y0 * y0)
    m1 = (0.0 + x0 * x1 + x1 * x0) + (0.0 + y0 * y1 + y1 * y0)
    m2 = (0.0 + x0 * x2 + x1 * x1 + x2 * x0) + (0.0 + y0 * y2 + y1 * y1 + y2 * y0)
    q0 = (n0 - 0.0) / m0  # div
    q1 = (n1 - (0.0 + m1 * q0)) / m0
    q2 = (n2 - (0.0 + m1 * q1 + m2 * q0)) / m0
    return (math.atan2(y0, x0), q0 / 1.0, q1 / 2.0, q2 / 3.0)  # integral


def from_derivatives(*derivatives: float, order: int = ORDER) -> Coeffs:
    if order < len(_FACTORIALS):
        c = [d / f for d, f in zip(derivatives[: order + 1], _FACTORIALS, strict=False)]
    else:
        c = [d / math.factorial(j) for j, d in enumerate(derivatives[: order + 1])]
    return tuple(c) + (0.0,) * (order + 1 - len(c))


_FACTORIALS = tuple(math.factorial(j) for j in range(2 * ORDER + 2))  # j! as the ints math gives


# --- the steady formation's nodes at one instant ------------------------------------------------

def leader_instant(leader: Leader, s: Sample) -> Reference:
    """A virtual leader's node from its trajectory's sample (`formation_config.steady.leader_node`)."""
    along = (s.x_dot * s.x_ddot + s.y_dot * s.y_ddot) / (s.speed if s.speed > 0.0 else 1.0)
    sin, cos = sin_cos(from_derivatives(s.theta, s.r, s.r_dot, order=ORDER - 1))
    u = from_derivatives(s.speed, along, order=ORDER - 1)
    x = integral(mul(u, cos), s.x)
    y = integral(mul(u, sin), s.y)
    x = (*x[:2], 0.5 * s.x_ddot, *x[3:])  # exact, whatever the truncation above
    y = (*y[:2], 0.5 * s.y_ddot, *y[3:])
    return Reference(x, y, from_derivatives(s.theta, s.r, s.r_dot))


def _point(vessel: Vessel, nodes: Mapping[str, Reference]) -> tuple[Coeffs, Coeffs, bool]:
    follow = vessel.follow
    if isinstance(follow, LPsi):
        lead = nodes[follow.leader]
        sin, cos = sin_cos(shift(lead.heading, follow.psi_rad))
        return add(lead.cg_x, scale(cos, follow.l_m)), add(lead.cg_y, scale(sin, follow.l_m)), True
    assert isinstance(follow, LL)
    first, second = nodes[follow.leaders[0]], nodes[follow.leaders[1]]
    l13, l23 = follow.l_m[0], follow.l_m[1]
    ex = sub(second.cg_x, first.cg_x)
    ey = sub(second.cg_y, first.cg_y)
    dist = sqrt(add(mul(ex, ex), mul(ey, ey)))
    degenerate = dist[0] < 1e-12
    if degenerate:
        dist = (1.0, *dist[1:])
    ux, uy = div(ex, dist), div(ey, dist)
    along = div(shift(mul(dist, dist), l13 * l13 - l23 * l23), scale(dist, 2.0))
    h2 = scale(shift(mul(along, along), -(l13 * l13)), -1.0)
    realisable = h2[0] > 1e-12 and not degenerate
    zero = (0.0,) * len(h2)
    h = sqrt(h2) if realisable else zero
    sign = 1.0 if follow.side == "right" else -1.0
    # Right of the direction (ux, uy) in NED is (-uy, ux).
    px = sub(add(first.cg_x, mul(along, ux)), scale(mul(h, uy), sign))
    py = add(add(first.cg_y, mul(along, uy)), scale(mul(h, ux), sign))
    return px, py, realisable


def follower_instant(vessel: Vessel, nodes: Mapping[str, Reference]) -> tuple[Reference, Coeffs, Coeffs, bool]:
    """A vessel's node from its leaders' nodes (`formation_config.steady.follower_node`): its
    reference, its control point's jets (x, y) and whether its relation is realisable."""
    px, py, realisable = _point(vessel, nodes)
    vx, vy = derivative(px), derivative(py)
    if math.hypot(vx[0], vy[0]) > 1e-9:
        heading = padded(atan2(vy, vx), ORDER)
    else:  # a point at rest has no direction
        heading = nodes[vessel.follow.leaders[0]].heading
    sin, cos = sin_cos(heading)
    d = vessel.settings.d_m
    return Reference(sub(px, scale(cos, d)), sub(py, scale(sin, d)), heading), px, py, realisable


def numbers(ref: Reference) -> tuple[float, ...]:
    return (*ref.cg_x, *ref.cg_y, *ref.heading)


def from_numbers(values: Sequence[float]) -> Reference:
    k = ORDER + 1
    v = tuple(float(x) for x in values)
    if len(v) != 3 * k:
        raise ValueError(f"a reference has {3 * k} numbers, not {len(v)}")
    return Reference(v[:k], v[k:2 * k], v[2 * k:])


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (Reference, Sample):
    quick_init(_value_type)
