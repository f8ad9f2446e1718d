"""Assembly of a sampled loop's step: the plant's model with inputs ``[tau, v_pa]``, the
stacked discrete system of one sample (:class:`~smartbeam.loop.StepLayout`) and the
current estimate's coefficients -- the numbers every other job of a loop (simulation,
linearisation, interconnection, export) reads."""

from __future__ import annotations

import math

import numpy as np

from .._pickle import StateSpaceData
from .discretize import zoh
from .layout import SCALARS, SIGNALS, StepLayout

__all__ = ["assemble_layout", "current_correction", "delayed_zoh", "plant_data",
           "plant_system"]


def delayed_zoh(a, b, dt, delay):
    """Exact discretisation of ``x' = A x + B u`` over ``dt`` when each command acts
    ``delay`` after its sample: ``x[k+1] = Phi x[k] + Gamma_0 u[k] + Gamma_1 u[k-1]``.

    Over ``(t_k, t_k + delay)`` the previous command ``u[k-1]`` still acts, over
    ``(t_k + delay, t_{k+1})`` the new one (the augmented zero-order hold of a
    fractional input delay, Franklin, Powell and Workman, *Digital Control of Dynamic
    Systems*, section 4.3.4).

    Parameters
    ----------
    a : array_like, shape (n, n)
    b : array_like, shape (n, m)
    dt : float
        Sample time [s].
    delay : float
        The delay [s], ``0 <= delay <= dt``.

    Returns
    -------
    Phi : ndarray, shape (n, n)
        ``expm(A dt)``.
    Gamma_0 : ndarray, shape (n, m)
        ``int_0^(dt - delay) expm(A s) ds B``.
    Gamma_1 : ndarray, shape (n, m)
        ``expm(A (dt - delay)) int_0^delay expm(A s) ds B``.

    See Also
    --------
    smartbeam.loop.discretize.zoh : the same without a delay (``Gamma_1 = 0``).

    Examples
    --------
    >>> phi, g0, g1 = delayed_zoh([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], 0.1, 0.04)
    >>> (g0 + g1).round(12).ravel().tolist(), g1.round(12).ravel().tolist()
    ([0.005, 0.1], [0.0032, 0.04])
    """
    if not 0.0 <= delay <= dt:
        raise ValueError(f"delay must be in [0, dt = {dt:g}] s, got {delay!r}")
    phi = zoh(a, b, dt)[0]
    phi_0, gamma_0 = zoh(a, b, dt - delay)
    gamma_1 = phi_0 @ zoh(a, b, delay)[1]
    return phi, gamma_0, gamma_1


def plant_data(plant):
    """The validation plant's linear model with inputs ``[tau, v_pa]`` (a zero
    ``v_pa`` column for a plant without actuator), as matrices and names
    (``smartbeam._pickle.StateSpaceData``; its ``.system()`` is the
    ``control.StateSpace``)."""
    sys = plant.linear_data()
    if sys.ninputs == 2:
        return sys
    b = np.column_stack([sys.B, np.zeros(sys.nstates)])
    d = np.column_stack([sys.D, np.zeros(sys.noutputs)])
    return StateSpaceData.from_parts(sys.A, b, sys.C, d, inputs=["tau", "v_pa"],
                                     outputs=sys.output_labels, states=sys.state_labels,
                                     name=sys.name)


def plant_system(plant):
    """The validation plant's linear model with inputs ``[tau, v_pa]`` as a
    ``control.StateSpace``: :func:`plant_data`'s system."""
    return plant_data(plant).system()


def assemble_layout(sys, slow_observer, fast_channel, dt, delay_samples, *,
                    plant_step=True):
    """The step layout of a loop: plant (exact zero-order hold), slow observer, fast
    channel, delay and held-input states stacked into one discrete linear system in the
    nonlinear scalars (:class:`~smartbeam.loop.StepLayout`).

    Parameters
    ----------
    sys : StateSpaceData or control.StateSpace
        The plant with inputs ``[tau, v_pa]`` (:func:`plant_data`).
    slow_observer : SlidingModeObserver or SuperTwistingObserver
    fast_channel : FastChannel
    dt : float
        Sample time [s].
    delay_samples : float
        Samples from a measurement to its command acting, from 0 to 1 (a fraction of the
        sample: ``delayed_zoh`` for the plant).
    plant_step : bool, optional
        False: leave the plant's propagation (its zero-order hold, the costly part) out,
        its block of ``A`` and ``B`` zero -- the layout of the controller's side, for an
        engine that propagates the plant itself (the batched kernel's modal plant).

    Returns
    -------
    StepLayout
    """
    n_p = sys.nstates
    if plant_step:
        # kept on the plant's system, per sample time (its matrices' values in the key,
        # as the observers' discretisation): loops on one plant share its zero-order hold
        cache = sys.__dict__.setdefault("_zoh_by_dt", {})
        key = (float(dt), np.asarray(sys.A).tobytes(), np.asarray(sys.B).tobytes())
        if key not in cache:
            cache[key] = zoh(sys.A, sys.B, dt)
        phi_p, gamma_p = (x.copy() for x in cache[key])
    else:
        phi_p, gamma_p = np.zeros((n_p, n_p)), np.zeros((n_p, 2))
    # [tau, theta_m, sw_s] (+ sw_s2 for the super-twisting observer)
    phi_s, gamma_s = slow_observer.discretize(dt)
    fc = fast_channel
    d_plant = np.asarray(sys.D, dtype=float)
    n_h = 3 if (np.any(d_plant != 0) or np.any(fc.held_gain != 0)
                or np.any(fc.held_output != 0)) else 0
    n_d = 2 if delay_samples else 0
    n_f = fc.n_states
    n_x = n_p + 2 + n_f + n_d + n_h
    a = np.zeros((n_x, n_x))
    bn = np.zeros((n_x, len(SCALARS)))
    a[:n_p, :n_p] = phi_p
    bn[:n_p, 0] = bn[:n_p, 1] = gamma_p[:, 0]  # tau + d acts on the hub
    bn[:n_p, 2] = gamma_p[:, 1]
    s = slice(n_p, n_p + 2)
    a[s, s] = phi_s
    bn[s, 0], bn[s, 3], bn[s, 5] = gamma_s[:, 0], gamma_s[:, 1], gamma_s[:, 2]
    if gamma_s.shape[1] > 3:
        bn[s, 7] = gamma_s[:, 3]
    f = slice(n_p + 2, n_p + 2 + n_f)
    a[f, f] = fc.A
    bn[f, 0], bn[f, 2], bn[f, 4], bn[f, 6] = fc.B[:, 0], fc.B[:, 1], fc.B[:, 2], fc.B[:, 3]
    # e_s = theta_m - theta_hat and sw_s drive the fast channel too
    bn[f, 3] += fc.slow_coupling[:, 0]
    a[f, n_p] -= fc.slow_coupling[:, 0]
    bn[f, 5] += fc.slow_coupling[:, 1]
    c = np.zeros((len(SIGNALS), n_x))
    labels = list(sys.output_labels)
    plant_rows = {0: "theta", 1: "v_ps", 6: "tip"}
    for row, name in plant_rows.items():
        if name in labels:
            c[row, :n_p] = sys.C[labels.index(name)]
    c[2, n_p] = c[3, n_p + 1] = 1.0
    c[3, f] = fc.rate_row  # the rate the slow law reads: plus the fast channel's share
    c[4, f] = fc.C
    c[5, f] = fc.output_row
    if n_h:
        h = slice(n_x - 3, n_x)  # previous [tau, d, v_pa]
        bn[h, :3] = np.eye(3)
        for row, name in plant_rows.items():
            if name in labels:
                d_tau, d_v = d_plant[labels.index(name)]
                c[row, h] = [d_tau, d_tau, d_v]  # the plant feels tau + d
        tau_h, v_h = n_x - 3, n_x - 1
        a[f, tau_h], a[f, v_h] = fc.held_gain[:, 0], fc.held_gain[:, 1]
        c[5, tau_h], c[5, v_h] = fc.held_output  # the controller knows its commands only
    if n_d:
        # the commands computed at t_k act from t_k + f dt (f = delay_samples); two
        # states hold the pending [tau, v_pa] of the last sample. The plant: exactly
        # (delayed_zoh: Gamma_0 on the new commands, Gamma_1 on the pending ones). The
        # observers and the held inputs read the commands as applied: the fraction f of
        # the pending ones and 1 - f of the new ones (exact at f = 1; for f < 1 a
        # first-order split of their own zero-order hold, whose poles are at most a
        # tenth of the sample rate). The disturbance acts at once.
        f = float(delay_samples)
        dl = n_x - n_h - n_d
        if f < 1.0:
            h_rows = np.zeros(n_x, dtype=bool)
            h_rows[n_x - n_h:] = True  # the inputs held over (t_k, t_{k+1}) at its end:
            # the new commands, for f < 1
        for col, state in ((0, dl), (2, dl + 1)):
            if f < 1.0:
                share = np.where(h_rows, 0.0, f)
                a[:, state] += share * bn[:, col]
                bn[:, col] *= 1.0 - share
            else:
                a[:, state] += bn[:, col]
                bn[:, col] = 0.0
        if plant_step and f < 1.0:
            _, gamma_0, gamma_1 = delayed_zoh(sys.A, sys.B, dt, f * dt)
            bn[:n_p, 0], a[:n_p, dl] = gamma_0[:, 0], gamma_1[:, 0]
            bn[:n_p, 2], a[:n_p, dl + 1] = gamma_0[:, 1], gamma_1[:, 1]
        bn[dl, 0] = bn[dl + 1, 2] = 1.0
    return StepLayout(A=a, B=bn, C=c, n_plant=n_p, n_held=n_h, n_delay=n_d)


def current_correction(slow_observer, fast_channel, dt, observer_form):
    """Coefficients of the current estimate (``observer_form='current'``; zeros for
    ``'predictor'``).

    Returns
    -------
    slow : ndarray, shape (2, 3)
        ``x_bar_s - x_hat_s = slow @ [e_s, sw_s, sw_s2]``, ``e_s = theta_m - theta_hat``.
    fast : ndarray, shape (4,)
        ``C (x_bar_f - x_f) = fast @ [e_f, sw_f, e_s, sw_s]`` (the change of the fast
        channel's ``u_f``), ``e_f = v_ps_m - v_ps_hat``; zeros without a fast observer.
    """
    slow, fast = np.zeros((2, 3)), np.zeros(4)
    if observer_form == "predictor":
        return slow, fast
    so = slow_observer
    phi, gamma = so.discretize(dt)
    gamma = np.column_stack([gamma, np.zeros((2, 4 - gamma.shape[1]))])
    # x+ = phi x + g_u tau + g_y theta_m + ... = (phi + g_y C) x + g_u tau + g_y e_s + ...
    model_part = phi + np.outer(gamma[:, 1], so.C)
    slow = np.linalg.solve(model_part, gamma[:, 1:4])
    fc = fast_channel
    if fc.estimates_fast_state and math.isfinite(fc.boundary):
        model_part = fc.A + np.outer(fc.B[:, 2], fc.output_row)
        inject = np.column_stack([fc.B[:, 2], fc.B[:, 3], fc.slow_coupling])
        fast = fc.C @ np.linalg.solve(model_part, inject)
    return slow, fast
