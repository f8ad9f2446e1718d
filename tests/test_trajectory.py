"""Quintic profile (eq. 16): boundary conditions and derivatives, checked independently."""

import math

import numpy as np
import pytest

from smartbeam.trajectory import QuinticTrajectory


@pytest.fixture
def traj():
    return QuinticTrajectory.from_degrees(10.0, 70.0, 2.0)


def test_boundary_conditions(traj):
    assert traj.position(0.0) == pytest.approx(math.radians(10.0))
    assert traj.position(2.0) == pytest.approx(math.radians(70.0))
    for f in (traj.velocity, traj.acceleration):
        assert f(0.0) == pytest.approx(0.0, abs=1e-15)
        assert f(2.0) == pytest.approx(0.0, abs=1e-15)
    assert traj.position(5.0) == pytest.approx(math.radians(70.0))  # holds after t_f


def test_derivatives_against_numpy_polynomial(traj):
    """Differentiate the eq. (16) polynomial with numpy.polynomial, independently."""
    span = traj.theta_f - traj.theta_0
    poly = np.polynomial.Polynomial([0, 0, 0, 10, -15, 6]) * span
    t = np.linspace(0.0, 2.0, 41)
    s = t / 2.0
    assert traj.position(t) == pytest.approx(traj.theta_0 + poly(s), abs=1e-14)
    assert traj.velocity(t) == pytest.approx(poly.deriv(1)(s) / 2.0, abs=1e-13)
    assert traj.acceleration(t) == pytest.approx(poly.deriv(2)(s) / 4.0, abs=1e-13)
    assert traj.jerk(t) == pytest.approx(poly.deriv(3)(s) / 8.0, abs=1e-12)


def test_peak_acceleration(traj):
    t = np.linspace(0, 2, 200001)
    assert traj.peak_acceleration == pytest.approx(np.max(np.abs(traj.acceleration(t))), rel=1e-8)


def test_paper_case():
    paper = QuinticTrajectory.paper()
    assert (paper.theta_0, paper.theta_f, paper.t_f) == (0.0, pytest.approx(math.pi / 3), 2.0)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"theta_0": 0.0, "theta_f": 1.0, "t_f": 0.0}, "t_f must be > 0"),
    ({"theta_0": 0.0, "theta_f": math.nan, "t_f": 1.0}, "theta_f must be a finite"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        QuinticTrajectory(**kwargs)
