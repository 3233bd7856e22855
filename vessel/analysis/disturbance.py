"""Disturbance estimate (eq 50-53) and the singular control-point distance (eq 48).

Eq 50: in a steady run under course keeping (v' = 0, r = 0) the sway equation of eq 3 gives the
lateral disturbance as w_v = d22 v - Y = d22 v - 2 rho D^4 K_t n|n| sin(alpha), n in rev/s.

Eq 48: det b of the l-l model vanishes where m33 - d L m22 = 0, i.e. at d = m33 / (L m22), and at
collinear leaders. With m33 known only to +-96 % (Table 2) that d can lie anywhere in a band; the
band is the range of m33 / (L m22) over the corners of the Table 2 box of m22 and m33 (the ratio is
monotone in each, so the corners bound it).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from vessel.model.params import VesselParams


@dataclass(frozen=True, slots=True)
class DisturbanceEstimate:
    """Eq 50: lateral disturbance w_v [N] and its share of the maximum thrust."""

    w_v_n: float
    fraction_of_max_thrust: float
    sway_thrust_n: float
    max_thrust_n: float


def lateral_disturbance(
    rpm: float, rudder_rad: float, sway_mps: float, params: VesselParams
) -> DisturbanceEstimate:
    """Eq 50 (as printed, with n converted from rpm to rev/s: ERRATA)."""
    n_rps = rpm / 60.0
    sway_thrust = params.thrust_gain * n_rps * abs(n_rps) * math.sin(rudder_rad)
    w_v = params.d22 * sway_mps - sway_thrust
    return DisturbanceEstimate(w_v, w_v / params.max_thrust_n, sway_thrust, params.max_thrust_n)


@dataclass(frozen=True, slots=True)
class SingularDistance:
    """Eq 48: the control-point distance where det b = 0, nominal and under Table 2 [m]."""

    nominal_m: float
    band_m: tuple[float, float]


def singular_distance(params: VesselParams) -> SingularDistance:
    """d = m33 / (L m22), nominal and its band over the corners of the m22-m33 uncertainty box."""
    p = params
    corners = [
        p.m33 * (1.0 + s33 * p.uncertainty.m33) / (p.lever_arm_m * p.m22 * (1.0 + s22 * p.uncertainty.m22))
        for s22, s33 in itertools.product((-1.0, 1.0), repeat=2)
    ]
    return SingularDistance(p.m33 / (p.lever_arm_m * p.m22), (min(corners), max(corners)))
