"""Linearisation of a sampled loop inside every boundary layer: the loop's nonlinear
scalars replaced by their linear form, read from the law and observer objects
(:meth:`SampledLoop.linearized_system <smartbeam.loop.SampledLoop.linearized_system>`,
:meth:`~smartbeam.loop.SampledLoop.linearized_poles`)."""

from __future__ import annotations

import math

import numpy as np

from .._lazy import control
from ..gains import affine_coefficients
from .layout import EXTERNAL_INPUTS, SCALARS

__all__ = ["linear_scalars", "linearized_poles", "linearized_system"]


def linear_scalars(loop):
    """The nonlinear scalars of a loop's sample, linearised: ``n = N X + R r`` inside every
    boundary layer, ``r`` = :data:`EXTERNAL_INPUTS`;
    every coefficient is read from the law and observer objects."""
    if loop.slow_observer_kind != "linear":
        raise ValueError(
            "the linearisation (linearized_system, linearized_poles, certify_loop) does "
            "not support the super-twisting slow observer (slow_observer="
            "SuperTwistingObserver): its injection sign(e) has an infinite gain at e = 0, "
            "so in its sliding regime a linearisation is not meaningful; linearise the "
            "loop with the linear SlidingModeObserver, or simulate it")
    lay = loop.step_layout
    theta, v_ps, theta_hat, theta_dot_hat, u_f, v_ps_hat, _ = lay.C
    c_e, c_edot, c_acc = loop.slow_law.linear_coefficients()
    fc = loop.fast_channel
    n = np.zeros((len(SCALARS), lay.n_states))
    r = np.zeros((len(SCALARS), len(EXTERNAL_INPUTS)))
    so = loop.slow_observer
    slope_s = affine_coefficients(so.switching_value, 1, step=1e-6 * so.boundary)[0][0]
    e_s = theta - theta_hat
    n[5] = slope_s * e_s
    e_f, r_e_f = v_ps - v_ps_hat, np.zeros(len(EXTERNAL_INPUTS))
    r_e_f[4] = 1.0  # the sensor noise n_v is in the measured v_ps
    slope_f = 1.0 / fc.boundary if math.isfinite(fc.boundary) else 0.0
    n[6], r[6] = slope_f * e_f, slope_f * r_e_f
    # the estimates the laws use (predictor: the observers' states; current: plus the
    # measurement update of current_correction)
    corr_s, corr_f = loop.current_correction()
    rate_used = theta_dot_hat + (corr_s[1, 0] + corr_s[1, 1] * slope_s) * e_s
    u_f_used = u_f + (corr_f[0] + corr_f[1] * slope_f) * e_f \
        + (corr_f[2] + corr_f[3] * slope_s) * e_s
    r_u_f = (corr_f[0] + corr_f[1] * slope_f) * r_e_f
    # tau = c_e (theta - theta_d) + c_edot (theta_dot_hat - theta_d_dot) + c_acc theta_d''
    n[0] = c_e * theta + c_edot * rate_used
    r[0] = [-c_e, -c_edot, c_acc, 0.0, 0.0]
    r[1, 3] = 1.0
    if loop.pzt_on:
        n[2] = u_f_used + fc.tau_gain * n[0] + fc.measurement_gain * v_ps
        r[2] = fc.tau_gain * r[0] + r_u_f
        r[2, 4] += fc.measurement_gain
    n[3] = theta
    n[4] = v_ps
    r[4, 4] = 1.0
    return n, r


def linearized_system(loop, *, name=None):
    """The sampled closed loop linearised inside every boundary layer.

    With no saturation active (``|sigma| < alpha``, observer errors inside their
    boundary layers, torque and voltage below their limits, no encoder
    quantisation) the loop is exactly this discrete linear system.

    Parameters
    ----------
    name : str, optional
        Default ``kind + '_lin'``.

    Returns
    -------
    control.StateSpace
        Discrete time (``dt`` = the sample time); inputs ``theta_d``,
        ``theta_d_dot``, ``theta_d_ddot``, ``d``, ``n_v`` (as :meth:`interconnect`);
        outputs ``theta``, ``tip``, ``v_ps``, ``tau``, ``v_pa``.
    """
    lay = loop.step_layout
    n, r = linear_scalars(loop)
    theta, v_ps, *_, tip = lay.C
    c = np.vstack([theta, tip, v_ps, n[0], n[2]])
    d = np.vstack([np.zeros((3, len(EXTERNAL_INPUTS))), r[0], r[2]])
    return control.ss(_closed_loop_a(lay, n), lay.B @ r, c, d, loop.dt,
                      name=name or f"{loop.kind}_lin", inputs=list(EXTERNAL_INPUTS),
                      outputs=["theta", "tip", "v_ps", "tau", "v_pa"])


def _closed_loop_a(lay, n):
    """The linearised loop's state matrix: the step's A with the scalars' linear laws."""
    return lay.A + lay.B @ n


def linearized_poles(loop):
    """Continuous-time equivalents of the :meth:`linearized_system` poles [1/s].

    ``log(z) / dt``, sorted by magnitude: whether the design is stable on this
    plant, spillover of the modes the design model leaves out included.
    """
    # the state matrix of linearized_system, without building the system
    z = np.linalg.eigvals(_closed_loop_a(loop.step_layout, linear_scalars(loop)[0]))
    z = z.astype(complex)
    # the held inputs are pure one-sample delays (z = 0, no continuous equivalent)
    z = z[np.abs(z) > 1e-12]
    poles = np.log(z) / loop.dt
    return poles[np.argsort(np.abs(poles))]
