"""The loops' zero-order hold against scipy's and a closed form."""

from __future__ import annotations

import numpy as np
import scipy.signal

from smartbeam.loop.discretize import zoh


def test_zoh_is_scipy_cont2discrete():
    """The same numbers as scipy.signal.cont2discrete(method='zoh'), to the bit."""
    rng = np.random.default_rng(7)
    for n, m in ((1, 1), (2, 3), (11, 5), (22, 2)):
        a = rng.standard_normal((n, n)) * 50.0
        b = rng.standard_normal((n, m))
        for dt in (1e-4, 5e-4, 0.01):
            phi, gamma = zoh(a, b, dt)
            ref = scipy.signal.cont2discrete((a, b, np.zeros((1, n)), np.zeros((1, m))), dt,
                                             method="zoh")
            np.testing.assert_array_equal(phi, ref[0])
            np.testing.assert_array_equal(gamma, ref[1])


def test_zoh_of_an_oscillator_is_its_closed_form():
    """x'' = -w^2 x + u: Phi is the rotation, Gamma the integral of the impulse response."""
    w, dt = 30.0, 2e-3
    phi, gamma = zoh([[0.0, 1.0], [-w * w, 0.0]], [[0.0], [1.0]], dt)
    c, s = np.cos(w * dt), np.sin(w * dt)
    np.testing.assert_allclose(phi, [[c, s / w], [-w * s, c]], rtol=0, atol=1e-13)
    np.testing.assert_allclose(gamma[:, 0], [(1.0 - c) / w**2, s / w], rtol=1e-12)
