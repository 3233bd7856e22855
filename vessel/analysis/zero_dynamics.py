"""Zero dynamics of the control-point scheme (Sect. 4, eq 16-23, corrected: see ERRATA).

While the controller holds the control point p on its path (speed u_p, curvature 1/rho), the heading
is the unactuated degree of freedom. With delta = theta - (direction of p's velocity), the linearised
internal dynamics are

    a delta'' + b delta' + c delta = forcing      (eq 19-20)

This module offers three sources for (a, b, c):

- ``model``: derived from the model of `vessel.model.dynamics` (ERRATA)
      a = m33 - m22 L d
      b = (m11 - m22)(L + d) u - d22 L d + d33
      c = -d22 L u + (m11 - m22) u^2 - L m22 u'
- ``paper``: the paper's printed polynomials (values after eq 21, divided by m11), kept to
  reproduce Figs. 5-6. They do not follow from the model (ERRATA) and hold for the paper's boat only.
- ``numeric``: a numeric linearisation of the internal dynamics built from the hull's right-hand
  side alone: for a heading offset and yaw rate, the inputs (X, Y) that give p its prescribed
  acceleration are solved for, the resulting r' is read off the hull model, and the Jacobian is
  taken by central differences. Its characteristic polynomial is monic.

`sweep` classifies the roots over a range of kappa = d / L or of speed and finds the boundaries
between classes by bisection.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from scipy.optimize import brentq

from vessel.errors import GeometryError, InputError
from vessel.model.dynamics import BodyForces, HullState, body_acceleration
from vessel.model.params import VesselParams

Source = Literal["model", "paper", "numeric"]
SOURCES: tuple[Source, ...] = ("model", "paper", "numeric")
Classification = Literal["unstable", "underdamped", "critical", "overdamped", "singular"]

SOURCE_LABELS: dict[str, str] = {
    "model": "derived from the model (corrected, docs/model.md)",
    "paper": "paper's printed coefficients (eq 20 values; paper's boat only)",
    "numeric": "numeric linearisation of the internal dynamics",
}


@dataclass(frozen=True, slots=True)
class Characteristic:
    """The characteristic polynomial a p^2 + b p + c of the zero dynamics.

    `singular_indicator` changes sign where the control point is singular (a = 0 for the closed
    forms; the determinant of the input map for the numeric linearisation).
    """

    a: float
    b: float
    c: float
    source: str
    singular_indicator: float

    def roots(self) -> tuple[complex, complex]:
        """Eq 21: p = -(b +- sqrt(b^2 - 4ac)) / (2a); a = 0 gives (-c/b, inf)."""
        if self.a == 0.0:
            single = complex(-self.c / self.b) if self.b != 0.0 else complex(math.nan)
            return single, complex(math.inf)
        root = cmath.sqrt(self.b * self.b - 4.0 * self.a * self.c)
        return (-(self.b + root) / (2.0 * self.a), -(self.b - root) / (2.0 * self.a))

    def classify(self) -> Classification:
        """unstable (a root with positive real part), else under-, critically or overdamped."""
        scale = abs(self.b) + math.sqrt(abs(self.a * self.c)) + 1e-300
        if abs(self.a) <= 1e-12 * scale:
            return "singular"
        # Normalise so that the leading coefficient is 1: stable iff both others are >= 0.
        b = self.b / self.a
        c = self.c / self.a
        if b < 0.0 or c < 0.0:
            return "unstable"
        disc = b * b - 4.0 * c
        if abs(disc) <= 1e-12 * (b * b + 4.0 * abs(c)):
            return "critical"
        return "underdamped" if disc < 0.0 else "overdamped"


def model_characteristic(
    params: VesselParams, d: float, u: float, u_dot: float = 0.0
) -> Characteristic:
    """Coefficients derived from the model (ERRATA, replacing the paper's eq 20 values)."""
    p = params
    lever = p.lever_arm_m
    a = p.m33 - p.m22 * lever * d
    b = (p.m11 - p.m22) * (lever + d) * u - p.d22 * lever * d + p.d33
    c = -p.d22 * lever * u + (p.m11 - p.m22) * u * u - lever * p.m22 * u_dot
    return Characteristic(a, b, c, "model", a)


def paper_characteristic(kappa: float, u: float) -> Characteristic:
    """The paper's printed polynomials (after eq 21, in m^2 units, divided by m11)."""
    a = 0.05 - 4.8e-2 * kappa
    b = (0.21 + 1.7e-2 * kappa) * u - 0.15 * kappa + 0.30
    c = -0.71 * u + 0.08 * u * u
    return Characteristic(a, b, c, "paper", a)


@dataclass(frozen=True, slots=True)
class InternalRates:
    """Rates of the internal state (delta, r) and the input map's determinant."""

    delta_dot: float
    r_dot: float
    input_det: float


def internal_dynamics(
    params: VesselParams, d: float, u_p: float, curvature: float, delta: float, r: float
) -> InternalRates:
    """The nonlinear internal dynamics, evaluated from the hull model alone.

    The control point moves at speed `u_p` [m/s] on a path of `curvature` [1/m] (positive for a
    starboard turn). With heading offset `delta` [rad] and yaw rate `r` [rad/s], p's velocity fixes
    the body rates (u = u_p cos delta, v = -u_p sin delta - d r); the inputs (X, Y, N = -L Y) are
    those that give p its path acceleration u_p^2 curvature along the path normal.
    """
    u = u_p * math.cos(delta)
    v = -u_p * math.sin(delta) - d * r
    hull = HullState(0.0, 0.0, 0.0, u, v, r)
    lever = params.lever_arm_m

    def point_acceleration(surge: float, sway: float) -> tuple[float, float, float]:
        acc = body_acceleration(hull, BodyForces(surge, sway, -lever * sway), params)
        return (acc.u_dot - v * r - d * r * r, acc.v_dot + u * r + d * acc.r_dot, acc.r_dot)

    base = point_acceleration(0.0, 0.0)
    unit_x = point_acceleration(1.0, 0.0)
    unit_y = point_acceleration(0.0, 1.0)
    m11, m21 = unit_x[0] - base[0], unit_x[1] - base[1]
    m12, m22 = unit_y[0] - base[0], unit_y[1] - base[1]
    det = m11 * m22 - m12 * m21
    if abs(det) < 1e-14:
        raise GeometryError(f"the control point at d = {d:g} m is singular: no input moves it")
    along = u_p * u_p * curvature
    target = (along * math.sin(delta) - base[0], along * math.cos(delta) - base[1])
    surge = (m22 * target[0] - m12 * target[1]) / det
    sway = (-m21 * target[0] + m11 * target[1]) / det
    r_dot = point_acceleration(surge, sway)[2]
    return InternalRates(r - u_p * curvature, r_dot, det)


def _equilibrium_heading(params: VesselParams, d: float, u_p: float, curvature: float) -> float:
    """delta where r' = 0 with r = u_p * curvature (the steady turn)."""
    r_e = u_p * curvature
    if curvature == 0.0:
        return 0.0

    def r_dot(delta: float) -> float:
        return internal_dynamics(params, d, u_p, curvature, delta, r_e).r_dot

    grid = [-1.5 + 3.0 * k / 600 for k in range(601)]
    values = [r_dot(x) for x in grid]
    crossings = [
        (grid[k], grid[k + 1]) for k in range(600) if (values[k] <= 0.0) != (values[k + 1] <= 0.0)
    ]
    if not crossings:
        raise GeometryError(
            f"no steady heading offset within +-86 deg for u = {u_p:g} m/s, curvature {curvature:g} 1/m"
        )
    lo, hi = min(crossings, key=lambda pair: abs(pair[0] + pair[1]))
    return float(brentq(r_dot, lo, hi, xtol=1e-13))


def numeric_characteristic(
    params: VesselParams, d: float, u: float, curvature: float = 0.0, step: float = 1e-6
) -> Characteristic:
    """Monic characteristic polynomial of the numerically linearised internal dynamics.

    The Jacobian of (delta', r') in (delta, r) is [[0, 1], [J21, J22]], so the polynomial is
    p^2 - J22 p - J21. Central differences with `step` give about 1e-9 relative accuracy.
    """
    delta_e = _equilibrium_heading(params, d, u, curvature)
    r_e = u * curvature

    def r_dot(delta: float, r: float) -> float:
        return internal_dynamics(params, d, u, curvature, delta, r).r_dot

    j21 = (r_dot(delta_e + step, r_e) - r_dot(delta_e - step, r_e)) / (2.0 * step)
    j22 = (r_dot(delta_e, r_e + step) - r_dot(delta_e, r_e - step)) / (2.0 * step)
    det = internal_dynamics(params, d, u, curvature, delta_e, r_e).input_det
    return Characteristic(1.0, -j22, -j21, "numeric", det)


def characteristic(
    source: Source, params: VesselParams, kappa: float, u: float
) -> Characteristic:
    """(a, b, c) from the named source at kappa = d / L and speed u [m/s], straight path."""
    d = kappa * params.lever_arm_m
    if source == "model":
        return model_characteristic(params, d, u)
    if source == "paper":
        return paper_characteristic(kappa, u)
    if source == "numeric":
        try:
            return numeric_characteristic(params, d, u)
        except GeometryError:
            return Characteristic(0.0, 1.0, 0.0, "numeric", 0.0)
    raise InputError(f"unknown coefficient source {source!r}; choose one of {', '.join(SOURCES)}")


# --- equilibrium heading on circles (eq 22-23) ------------------------------------------------


def heading_offset_model(params: VesselParams, d: float, u: float, radius_m: float) -> float:
    """Equilibrium heading offset [rad] on a circle of `radius_m` (> 0 starboard turn), ERRATA:

    delta_e = [(d33 - L d d22) + ((L + d) m11 - d m22) u] / [rho (L d22 + (m22 - m11) u)]
    """
    p = params
    lever = p.lever_arm_m
    numerator = (p.d33 - lever * d * p.d22) + ((lever + d) * p.m11 - d * p.m22) * u
    return numerator / (radius_m * (lever * p.d22 + (p.m22 - p.m11) * u))


def heading_offset_paper(kappa: float, u: float, radius_m: float) -> float:
    """Eq 23 as printed [rad] (does not follow from the model; kept for comparison)."""
    return (0.3 - 0.15 * kappa - 0.44 * (1.0 + kappa) * u) / ((0.08 * u - 0.71) * radius_m)


def heading_offset_numeric(params: VesselParams, d: float, u: float, radius_m: float) -> float:
    """Equilibrium heading offset [rad] found on the nonlinear internal dynamics (no linearising)."""
    return _equilibrium_heading(params, d, u, 1.0 / radius_m)


# --- sweeps and boundaries -----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SweepPoint:
    """The roots and their class at one value of the swept variable."""

    at: float
    roots: tuple[complex, complex]
    classification: Classification
    coefficients: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Boundary:
    """A change of class at `at`; kind is "stability" or "damping" (critically damped point)."""

    at: float
    from_class: Classification
    to_class: Classification

    @property
    def kind(self) -> str:
        return "stability" if "unstable" in (self.from_class, self.to_class) else "damping"


@dataclass(frozen=True, slots=True)
class Sweep:
    """A sweep over kappa (speed fixed) or over speed (kappa fixed)."""

    variable: Literal["kappa", "speed"]
    fixed_name: str
    fixed_value: float
    source: Source
    points: tuple[SweepPoint, ...]
    boundaries: tuple[Boundary, ...]
    singular_at: tuple[float, ...]


def _bisect(
    predicate: Callable[[float], bool], lo: float, hi: float, tolerance: float
) -> float:
    """The switch point of `predicate` (true at lo, false at hi), to `tolerance`."""
    for _ in range(200):
        if hi - lo <= tolerance:
            break
        mid = 0.5 * (lo + hi)
        if predicate(mid):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def sweep(
    source: Source,
    params: VesselParams,
    variable: Literal["kappa", "speed"],
    lo: float,
    hi: float,
    fixed: float,
    points: int = 401,
    tolerance: float = 1e-7,
) -> Sweep:
    """Classify the zero dynamics over [lo, hi] of kappa (speed = fixed) or speed (kappa = fixed).

    Boundaries are located by bisection between grid points of different class; two changes closer
    than one grid step are not resolved (raise `points`).
    """
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InputError(f"the {variable} range {lo:g}:{hi:g} must have LO < HI, both finite")
    if variable == "speed" and lo < 0.0:
        raise InputError(f"the speed range {lo:g}:{hi:g} must not be negative")
    if points < 2:
        raise InputError(f"a sweep needs at least 2 points, not {points}")

    def at(value: float) -> Characteristic:
        if variable == "kappa":
            return characteristic(source, params, value, fixed)
        return characteristic(source, params, fixed, value)

    grid = [lo + (hi - lo) * k / (points - 1) for k in range(points)]
    chars = [at(x) for x in grid]
    swept = tuple(
        SweepPoint(x, ch.roots(), ch.classify(), (ch.a, ch.b, ch.c))
        for x, ch in zip(grid, chars, strict=True)
    )
    boundaries: list[Boundary] = []
    singular: list[float] = []
    for k in range(points - 1):
        left, right = swept[k], swept[k + 1]
        ind_left = chars[k].singular_indicator
        ind_right = chars[k + 1].singular_indicator
        if (ind_left > 0.0) != (ind_right > 0.0):
            positive = ind_left > 0.0

            def same_sign(x: float, positive: bool = positive) -> bool:
                return (at(x).singular_indicator > 0.0) == positive

            singular.append(_bisect(same_sign, left.at, right.at, tolerance))
        if left.classification != right.classification and "singular" not in (
            left.classification, right.classification
        ):

            def same_class(x: float, start: Classification = left.classification) -> bool:
                return at(x).classify() == start

            where = _bisect(same_class, left.at, right.at, tolerance)
            boundaries.append(Boundary(where, left.classification, right.classification))
    fixed_name = "speed_mps" if variable == "kappa" else "kappa"
    return Sweep(variable, fixed_name, fixed, source, swept, tuple(boundaries), tuple(singular))
