"""Eq 50-53 and eq 48 against the paper's printed figures."""

from __future__ import annotations

import itertools
import math

import pytest

from vessel.analysis.disturbance import lateral_disturbance, singular_distance


@pytest.mark.parametrize(
    ("rpm", "deg", "v", "paper_n"),
    [(5400, 6, 0.2, 4.23), (5800, 8, 0.4, 8.95), (5250, 3, 0.05, 0.82)],
)
def test_paper_disturbance_figures(boat, rpm, deg, v, paper_n):
    est = lateral_disturbance(rpm, math.radians(deg), v, boat)
    assert est.w_v_n == pytest.approx(paper_n, abs=0.005)  # the paper prints two decimals
    assert est.fraction_of_max_thrust == pytest.approx(est.w_v_n / 22.06, rel=1e-3)


def test_singular_distance_and_band(boat):
    sing = singular_distance(boat)
    assert sing.nominal_m == pytest.approx(0.2268, abs=5e-5)
    # Independent answer: a dense grid over the whole m22 x m33 box, not just the corners.
    u = boat.uncertainty
    values = [
        boat.m33 * (1 + a * u.m33) / (boat.lever_arm_m * boat.m22 * (1 + b * u.m22))
        for a, b in itertools.product([k / 20 - 1 for k in range(41)], repeat=2)
    ]
    assert sing.band_m == pytest.approx((min(values), max(values)), rel=1e-12)
    assert sing.band_m[0] < 0.01 and 0.45 < sing.band_m[1] < 0.47  # ERRATA: about 0.01-0.45 m
