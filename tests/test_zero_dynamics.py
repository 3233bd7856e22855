"""Zero dynamics (eq 19-23): the paper's printed figures, the model, and a numeric linearisation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vessel.analysis import zero_dynamics as zd

BOUNDARY_TOL = 0.02  # the acceptance tolerance of the issue, in kappa or m/s


def boundaries(result: zd.Sweep) -> list[tuple[float, str, str]]:
    return [(b.at, b.from_class, b.to_class) for b in result.boundaries]


def test_paper_coefficients_reproduce_figs_5_and_6(boat):
    fig5 = boundaries(zd.sweep("paper", boat, "kappa", 0.0, 20.0, 0.5))
    assert [(f, t) for _, f, t in fig5] == [("unstable", "underdamped"), ("underdamped", "overdamped")]
    assert fig5[0][0] == pytest.approx(2.86, abs=BOUNDARY_TOL)
    assert fig5[1][0] == pytest.approx(7.37, abs=BOUNDARY_TOL)
    fig6 = boundaries(zd.sweep("paper", boat, "speed", 0.0, 20.0, 9.5))
    assert [(f, t) for _, f, t in fig6] == [("overdamped", "underdamped"), ("underdamped", "unstable")]
    assert fig6[0][0] == pytest.approx(0.70, abs=BOUNDARY_TOL)
    assert fig6[1][0] == pytest.approx(3.03, abs=BOUNDARY_TOL)


def test_model_boundaries_match_errata_and_numeric_linearisation(boat):
    model_k = boundaries(zd.sweep("model", boat, "kappa", 0.0, 20.0, 0.5))
    numeric_k = boundaries(zd.sweep("numeric", boat, "kappa", 0.0, 20.0, 0.5))
    assert [b[0] for b in model_k] == pytest.approx([1.74, 5.15], abs=BOUNDARY_TOL)
    assert [b[1:] for b in model_k] == [b[1:] for b in numeric_k]
    assert [b[0] for b in model_k] == pytest.approx([b[0] for b in numeric_k], abs=BOUNDARY_TOL)

    model_u = zd.sweep("model", boat, "speed", 0.0, 20.0, 9.5)
    numeric_u = zd.sweep("numeric", boat, "speed", 0.0, 20.0, 9.5)
    assert boundaries(model_u)[0][0] == pytest.approx(1.46, abs=BOUNDARY_TOL)
    assert [b[1:] for b in boundaries(model_u)] == [("overdamped", "underdamped")]
    assert [b[1:] for b in boundaries(model_u)] == [b[1:] for b in boundaries(numeric_u)]
    assert boundaries(model_u)[0][0] == pytest.approx(boundaries(numeric_u)[0][0], abs=BOUNDARY_TOL)
    # ERRATA: stable at every speed up to 20 m/s.
    assert all(p.classification != "unstable" for p in model_u.points)


def test_model_roots_equal_numeric_jacobian_eigenvalues(boat):
    """ERRATA check value, then a grid: the closed form and the numeric Jacobian agree."""
    roots = sorted(z.real for z in zd.model_characteristic(boat, 9.5 * 0.21, 0.5).roots())
    assert roots == pytest.approx([-2.72, -0.346], abs=2e-3)
    for kappa in (0.5, 2.0, 4.0, 9.5, 15.0):
        for u in (0.1, 0.5, 1.0, 3.0):
            d = kappa * boat.lever_arm_m
            model = np.sort_complex(np.array(zd.model_characteristic(boat, d, u).roots()))
            numeric = np.sort_complex(np.array(zd.numeric_characteristic(boat, d, u).roots()))
            np.testing.assert_allclose(model, numeric, rtol=1e-6, atol=1e-6)


def test_singular_kappa_is_found(boat):
    result = zd.sweep("model", boat, "kappa", 0.0, 20.0, 0.5)
    assert result.singular_at == pytest.approx((0.2268 / 0.21,), abs=1e-3)
    assert zd.model_characteristic(boat, boat.m33 / (0.21 * boat.m22), 0.5).classify() == "singular"


def test_classification_of_known_polynomials():
    def cls(a, b, c):
        return zd.Characteristic(a, b, c, "model", a).classify()

    assert cls(1, 2, 1) == "critical"
    assert cls(1, 3, 1) == "overdamped"
    assert cls(1, 1, 1) == "underdamped"
    assert cls(1, -1, 1) == "unstable"
    assert cls(1, 1, -1) == "unstable"
    assert cls(-1, -3, -1) == "overdamped"  # the sign of the whole polynomial does not matter
    assert cls(0, 1, 1) == "singular"


def test_heading_offset_on_circles(boat):
    d = 9.5 * boat.lever_arm_m
    model = math.degrees(zd.heading_offset_model(boat, d, 0.5, 6.75))
    numeric = math.degrees(zd.heading_offset_numeric(boat, d, 0.5, 6.75))
    assert model == pytest.approx(-12.6, abs=0.05)  # ERRATA
    assert numeric == pytest.approx(-12.7, abs=0.05)  # ERRATA: simulation -12.7 deg
    assert math.degrees(zd.heading_offset_paper(9.5, 0.5, 6.75)) == pytest.approx(43.5, abs=0.05)
    # The linearised offset converges to the nonlinear one as the offset shrinks (radius grows).
    for radius in (50.0, 500.0):
        lin = zd.heading_offset_model(boat, d, 0.5, radius)
        non = zd.heading_offset_numeric(boat, d, 0.5, radius)
        assert lin == pytest.approx(non, rel=20.0 / radius)
    # A port turn mirrors a starboard turn.
    assert zd.heading_offset_numeric(boat, d, 0.5, -6.75) == pytest.approx(
        -zd.heading_offset_numeric(boat, d, 0.5, 6.75), abs=1e-9)


def test_numeric_linearisation_on_a_circle_agrees_with_model_near_straight(boat):
    d = 9.5 * boat.lever_arm_m
    straight = np.sort_complex(np.array(zd.numeric_characteristic(boat, d, 0.5).roots()))
    gentle = np.sort_complex(np.array(zd.numeric_characteristic(boat, d, 0.5, 1e-4).roots()))
    np.testing.assert_allclose(straight, gentle, atol=1e-4)


def test_bad_sweep_ranges(boat):
    with pytest.raises(zd.InputError, match="LO < HI"):
        zd.sweep("model", boat, "kappa", 3.0, 1.0, 0.5)
    with pytest.raises(zd.InputError, match="negative"):
        zd.sweep("model", boat, "speed", -1.0, 1.0, 9.5)
    with pytest.raises(zd.InputError, match="unknown coefficient source"):
        zd.characteristic("guess", boat, 1.0, 0.5)  # type: ignore[arg-type]
