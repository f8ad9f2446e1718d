"""A sampled loop as a python-control interconnection of discrete blocks: the plant
(zero-order hold), the measurements, the slow law, the slow observer and the fast channel
(:meth:`SampledLoop.interconnect <smartbeam.loop.SampledLoop.interconnect>`), each block
from the same objects the step runs."""

from __future__ import annotations

import numpy as np

from .._lazy import control
from .discretize import zoh
from .disturbances import Disturbances
from .layout import EXTERNAL_INPUTS

__all__ = ["fast_channel_block", "interconnect"]


def fast_channel_block(loop, dt):
    """The fast channel as a discrete ``control.NonlinearIOSystem`` (inputs ``tau``,
    ``v_ps_m``, ``theta_m``, ``theta_hat``; output ``v_pa``; states ``x_f`` and the
    previous commands), from the same :class:`FastChannel` the step runs."""
    fc, so = loop.fast_channel, loop.slow_observer
    n_f = fc.n_states

    def parts(x, u):
        x_f, prev = x[:n_f], x[n_f:]
        e_s = u[2] - u[3]
        slow = np.array([e_s, float(so.switching_value(e_s))])
        v = float(fc.voltage(fc.C @ x_f, u[0], u[1]))
        return x_f, prev, slow, v

    def update(t, x, u, params):
        x_f, prev, slow, v = parts(x, u)
        sw_f = float(fc.switching_value(u[1] - fc.predicted_sensor(x_f, prev)))
        new = (fc.A @ x_f + fc.B @ np.array([u[0], v, u[1], sw_f])
               + fc.held_gain @ prev + fc.slow_coupling @ slow)
        return np.r_[new, u[0], v]

    def output(t, x, u, params):
        return np.array([parts(x, u)[3], float(fc.rate_row @ x[:n_f])])

    return control.nlsys(update, output, inputs=["tau", "v_ps_m", "theta_m", "theta_hat"],
                         outputs=["v_pa", "theta_dot_share"],
                         states=[*fc.state_labels, "tau_prev", "v_pa_prev"], dt=dt,
                         name="fast_channel")


def interconnect(loop, *, encoder_resolution=0.0, name=None):
    """The same sampled closed loop as a python-control interconnection.

    Discrete-time blocks at the loop's sample time: the plant (ZOH), a measurement
    block (encoder quantisation, additive sensor noise), the slow law, the slow
    observer and the loop's fast-channel blocks. External inputs ``theta_d``,
    ``theta_d_dot``, ``theta_d_ddot``, ``d`` (disturbance torque) and ``n_v``
    (sensor noise); outputs ``theta``, ``tip``, ``v_ps``, ``tau``, ``v_pa``,
    ``sigma``, ``theta_dot_hat``.

    Parameters
    ----------
    encoder_resolution : float, optional
        Quantisation step of the encoder [rad] (0: ideal), as in :class:`Disturbances`.
    name : str, optional
        Default :attr:`kind`.

    Returns
    -------
    control.InterconnectedSystem
    """
    loop.require_default_options("interconnect")
    dt = loop.dt
    sys = loop.plant_system()
    phi, gamma = zoh(sys.A, sys.B, dt)
    n = sys.nstates
    # a sample at t_k sees the inputs held over the previous sample: the plant block
    # keeps them as two states, so its feedthrough needs no algebraic loop
    a = np.block([[phi, np.zeros((n, 2))], [np.zeros((2, n + 2))]])
    b = np.vstack([gamma, np.eye(2)])
    c = np.hstack([sys.C, sys.D])
    plant = control.ss(a, b, c, np.zeros((sys.noutputs, 2)), dt,
                       inputs=["tau_plant", "v_pa"], outputs=sys.output_labels,
                       states=[*sys.state_labels, "tau_plant_held", "v_pa_held"],
                       name="plant")
    has_sensor = "v_ps" in sys.output_labels
    encoder = Disturbances(encoder_resolution=float(encoder_resolution))

    def measure(t, x, u, params):
        return np.array([float(encoder.quantise(u[0])), u[1] + u[2]])

    measurement = control.nlsys(
        None, measure, inputs=["theta", "v_ps" if has_sensor else "zero", "n_v"],
        outputs=["theta_m", "v_ps_m"], dt=dt, name="measurement")
    law, tau_max = loop.slow_law, loop.torque_limit

    def slow(t, x, u, params):
        e, e_dot = u[0] - u[2], u[1] - u[3]
        tau = float(np.clip(law.torque(e, e_dot, u[4]), -tau_max, tau_max))
        return np.array([tau, law.sigma(e, e_dot)])

    slow_law = control.nlsys(None, slow, inputs=["theta_m", "theta_dot_law", "theta_d",
                                                 "theta_d_dot", "theta_d_ddot"],
                             outputs=["tau", "sigma"], dt=dt, name="slow_law")
    tau_sum = control.summing_junction(["tau", "d"], "tau_plant", dt=dt, name="tau_sum")
    # the rate the slow law reads: the observer's plus the fast channel's share
    # (FastChannel.rate_row: a hub-load estimate)
    rate_sum = control.summing_junction(["theta_dot_hat", "theta_dot_share"],
                                        "theta_dot_law", dt=dt, name="rate_sum")
    blocks = [plant, measurement, slow_law, tau_sum, rate_sum,
              loop.slow_observer.io_system(dt=dt, name="slow_observer"),
              fast_channel_block(loop, dt)]
    if not has_sensor:
        blocks.append(control.nlsys(None, lambda t, x, u, p: np.zeros(1), inputs=0,
                                    outputs=["zero"], dt=dt, name="zero"))
    inplist = list(EXTERNAL_INPUTS)
    outlist = ["theta", "tip"] + (["v_ps"] if has_sensor else []) \
        + ["tau", "v_pa", "sigma", "theta_dot_hat"]
    return control.interconnect(blocks, name=name or loop.kind, inplist=inplist,
                                outlist=outlist, inputs=inplist, outputs=outlist,
                                check_unused=False)
