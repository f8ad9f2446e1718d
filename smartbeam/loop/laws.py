"""Composite controller: sliding-mode hub torque (slow) + PD on the PZT (fast).

Slow part (paper eqs. 11-13, corrected as in the theory page)::

    e = theta - theta_d,   sigma = lambda e + e_dot,
    tau = M_tt (theta_d'' - lambda e_dot) - k sat(sigma / alpha)

so that on the rigid slow model ``sigma sigma' = -(k / M_tt) sigma sat(sigma/alpha) < 0``
for ``sigma != 0``. ``sat`` is the continuous boundary layer (unit slope
inside ``|sigma| < alpha``).

Fast part (paper section 3.2): a PD law on the fast state,
``v_pa = -(K_p z_f + K_d eps dz_f/dt)``, with ``z_f = z - z_s`` and the
quasi-steady ``z_s`` computed from the slow torque. The derivative term uses
``eps dz/dt`` (the fast observer's state): ``eps dz_f/dt`` differs from it by
``eps g dtau_s/dt``, which the singular-perturbation approximation neglects
(it is O(eps) against the slow torque's rate).

These objects are the one definition of each law. Every consumer calls them: the
``NonlinearIOSystem`` blocks, the linearisation of the sampled loops (which reads the
affine coefficients of :meth:`SlidingModeController.linear_coefficients` and
:meth:`FastFeedback.affine_coefficients`, evaluated from the laws themselves) and the
exported controller's reference step. The single-run step loop and the batched kernel
inline the same arithmetic for speed; tests check them equal to these methods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from ..model.parameters import _check_positive

__all__ = [
    "CompositeController",
    "FastFeedback",
    "SlidingModeController",
    "affine_coefficients",
    "sat",
]


def sat(x):
    """Unit saturation, the continuous boundary layer of eq. (13)."""
    return np.clip(x, -1.0, 1.0)


def affine_coefficients(function, n_args, *, step):
    """Coefficients ``c`` and offset ``c0`` of a function that is affine near the origin.

    ``function(*x) = c0 + c @ x`` for ``|x_i| <= step``; evaluated at the origin and
    at ``step`` along each axis. For a law that is affine inside its boundary layer
    this is its exact linearisation there (to round-off), taken from the law itself.

    Parameters
    ----------
    function : callable
        Scalar function of ``n_args`` scalars.
    n_args : int
    step : float
        Probe size, small enough for every probe to stay in the affine region.

    Returns
    -------
    c : ndarray, shape (n_args,)
    c0 : float

    Examples
    --------
    >>> c, c0 = affine_coefficients(lambda a, b: 1.0 + 2.0 * a - 3.0 * b, 2, step=1e-3)
    >>> c.round(12).tolist(), c0
    ([2.0, -3.0], 1.0)
    """
    origin = float(function(*np.zeros(n_args)))
    coeffs = np.empty(n_args)
    for i in range(n_args):
        x = np.zeros(n_args)
        x[i] = step
        coeffs[i] = (float(function(*x)) - origin) / step
    return coeffs, origin


@dataclass(frozen=True)
class SlidingModeController:
    """Sliding-mode tracking law of the slow (rigid) subsystem.

    Parameters
    ----------
    slope : float
        Sliding-surface slope lambda [1/s]; on the surface e decays as exp(-lambda t).
    switching_gain : float
        k [N m], the torque of the switching term.
    boundary_layer : float
        alpha [rad/s], width of the boundary layer in sigma.
    inertia : float
        Model inertia M_tt used by the equivalent control [kg m^2].
    torque_limit : float, optional
        Saturation of the hub torque [N m] (``inf``: none).

    Examples
    --------
    >>> smc = SlidingModeController(slope=5.0, switching_gain=1.0,
    ...                             boundary_layer=0.5, inertia=0.29)
    >>> float(smc.torque(e=0.0, e_dot=0.0, accel_d=1.0))   # pure feedforward
    0.29
    """

    slope: float
    switching_gain: float
    boundary_layer: float
    inertia: float
    torque_limit: float = math.inf

    def __post_init__(self):
        _check_positive("SlidingModeController", "slope", self.slope)
        _check_positive("SlidingModeController", "switching_gain", self.switching_gain,
                        allow_zero=True)
        _check_positive("SlidingModeController", "boundary_layer", self.boundary_layer)
        _check_positive("SlidingModeController", "inertia", self.inertia)
        if not self.torque_limit > 0:
            raise ValueError(
                f"SlidingModeController.torque_limit must be > 0, got {self.torque_limit!r}"
            )

    def sigma(self, e, e_dot):
        """Sliding variable sigma = lambda e + e_dot [rad/s]."""
        return self.slope * e + e_dot

    def torque(self, e, e_dot, accel_d):
        """Hub torque [N m] (saturated at ``torque_limit``)."""
        sigma = self.sigma(e, e_dot)
        tau = self.inertia * (accel_d - self.slope * e_dot) \
            - self.switching_gain * sat(sigma / self.boundary_layer)
        return np.clip(tau, -self.torque_limit, self.torque_limit)

    def linear_coefficients(self):
        """``(c_e, c_e_dot, c_accel)``: the torque inside the boundary layer and below the
        torque limit is ``c_e e + c_e_dot e_dot + c_accel theta_d''`` [N m per unit].

        Evaluated from :meth:`torque` itself (see :func:`affine_coefficients`).
        """
        step = 1e-6 * self.boundary_layer / max(self.slope, 1.0)
        step = min(step, 1e-6 * self.torque_limit / max(self.inertia, 1.0)
                   if math.isfinite(self.torque_limit) else step)
        c, _ = affine_coefficients(self.torque, 3, step=step)
        return tuple(float(x) for x in c)


@dataclass(frozen=True)
class FastFeedback:
    """PD law of the fast subsystem on the PZT: v_pa = -(K_p z_f + K_d eps dz_f/dt).

    Parameters
    ----------
    gain : array_like, shape (2n,)
        ``[K_p, K_d]`` acting on the fast state ``[z_f, eps dz_f/dt]`` [V per unit].
    quasi_steady_gain : array_like, shape (n,)
        ``z_s`` per unit slow torque (``TwoTimeScaleModel.quasi_steady_gain``).
    voltage_limit : float, optional
        Saturation of the actuator voltage [V].
    """

    gain: np.ndarray
    quasi_steady_gain: np.ndarray
    voltage_limit: float = math.inf

    def __post_init__(self):
        gain = np.asarray(self.gain, dtype=float).ravel()
        qsg = np.asarray(self.quasi_steady_gain, dtype=float).ravel()
        if gain.size != 2 * qsg.size or not np.all(np.isfinite(gain)):
            raise ValueError(
                f"FastFeedback.gain must hold 2n = {2 * qsg.size} finite numbers, "
                f"got shape {np.shape(self.gain)}"
            )
        if not self.voltage_limit > 0:
            raise ValueError(f"FastFeedback.voltage_limit must be > 0, got {self.voltage_limit!r}")
        object.__setattr__(self, "gain", gain)
        object.__setattr__(self, "quasi_steady_gain", qsg)

    @property
    def n_modes(self) -> int:
        """Number of fast modes the law acts on."""
        return self.quasi_steady_gain.size

    @property
    def K_p(self):
        """Proportional gain on z_f."""
        return self.gain[: self.n_modes]

    @property
    def K_d(self):
        """Derivative gain on eps dz_f/dt."""
        return self.gain[self.n_modes:]

    def raw_voltage(self, z, eps_dz, tau_s):
        """The PD law before the voltage limit [V]: ``-(K_p z_f + K_d eps dz/dt)`` with
        ``z_f = z - z_s(tau_s)``."""
        z_f = np.asarray(z) - np.multiply.outer(np.asarray(tau_s), self.quasi_steady_gain)
        return -(z_f @ self.K_p + np.asarray(eps_dz) @ self.K_d)

    def voltage(self, z, eps_dz, tau_s):
        """Actuator voltage [V] from the full z (estimate), eps dz/dt and the slow torque."""
        return np.clip(self.raw_voltage(z, eps_dz, tau_s), -self.voltage_limit,
                       self.voltage_limit)

    def affine_coefficients(self):
        """``(state_gain, tau_gain)``: ``raw_voltage = state_gain @ [z, eps_dz] + tau_gain
        tau_s`` (the law is linear; evaluated from :meth:`raw_voltage` itself).

        Returns
        -------
        state_gain : ndarray, shape (2n,)
            Equals ``-gain``.
        tau_gain : float
            Equals ``K_p @ quasi_steady_gain``: the quasi-steady deflection's share.
        """
        n = self.n_modes

        def law(*x):
            x = np.asarray(x)
            return self.raw_voltage(x[:n], x[n:2 * n], x[2 * n])

        c, _ = affine_coefficients(law, 2 * n + 1, step=1.0)
        return c[:2 * n], float(c[2 * n])


@dataclass(frozen=True)
class CompositeController:
    """Slow sliding-mode torque plus (optionally) the fast PZT feedback.

    Parameters
    ----------
    slow : SlidingModeController
    fast : FastFeedback or None
        None for the motor-only case (PZT off, ``v_pa = 0``).
    """

    slow: SlidingModeController
    fast: FastFeedback | None = None

    def __call__(self, theta, theta_dot, z, eps_dz, theta_d, theta_d_dot, theta_d_ddot):
        """(tau, v_pa, sigma) from measured/estimated states and the reference."""
        e = theta - theta_d
        e_dot = theta_dot - theta_d_dot
        tau = self.slow.torque(e, e_dot, theta_d_ddot)
        v = 0.0 if self.fast is None else self.fast.voltage(z, eps_dz, tau)
        return tau, v, self.slow.sigma(e, e_dot)

    def input_labels(self, n_modes):
        """Input names of :meth:`io_system`."""
        return (["theta_m", "theta_dot_hat"] + [f"z{j + 1}_hat" for j in range(n_modes)]
                + [f"eps_dz{j + 1}_hat" for j in range(n_modes)]
                + ["theta_d", "theta_d_dot", "theta_d_ddot"])

    def io_system(self, n_modes, *, dt=0, name="controller"):
        """The law as a static ``control.NonlinearIOSystem``.

        Inputs ``theta_m``, ``theta_dot_hat``, ``z1_hat..zn_hat``,
        ``eps_dz1_hat..eps_dzn_hat`` (the fast observer's outputs),
        ``theta_d``, ``theta_d_dot``, ``theta_d_ddot``; outputs ``tau``,
        ``v_pa``, ``sigma``.

        Parameters
        ----------
        n_modes : int
            Number of fast modes (of the fast observer feeding it).
        dt : float, optional
            Sample time (0 for continuous time, True or a number for discrete).
        name : str, optional
        """
        if self.fast is not None and self.fast.n_modes != n_modes:
            raise ValueError(f"n_modes must be {self.fast.n_modes} (the fast law's), got {n_modes}")

        def output(t, x, u, params):
            z = u[2: 2 + n_modes]
            w = u[2 + n_modes: 2 + 2 * n_modes]
            tau, v, sigma = self(u[0], u[1], z, w, *u[2 + 2 * n_modes:])
            return np.array([tau, v, sigma], dtype=float)

        return control.nlsys(
            None, output, inputs=self.input_labels(n_modes), outputs=["tau", "v_pa", "sigma"],
            dt=dt, name=name,
        )
