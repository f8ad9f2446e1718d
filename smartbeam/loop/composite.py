"""The paper's composite loop: sliding-mode torque and PD on the PZT through the fast
sliding-mode observer, around the full-order arm (a :class:`~smartbeam.loop.base.SampledLoop`).
"""

from __future__ import annotations

import control
import numpy as np

from .base import FastChannel, SampledLoop
from .laws import CompositeController
from .observers import SlidingModeObserver

__all__ = ["CompositeLoop"]


class CompositeLoop(SampledLoop):
    """The composite controller and both observers around the full-order arm.

    Parameters
    ----------
    plant : FlexibleArm
        Validation plant (typically more modes than the design model).
    model : TwoTimeScaleModel
        Design model (``split`` of the design arm) the laws and observers use.
    controller : CompositeController
        Slow sliding-mode law and (optionally) the fast PZT feedback.
    slow_observer : SlidingModeObserver
        Estimates theta_dot from the encoder and the torque.
    fast_observer : SlidingModeObserver or None
        Estimates z and eps dz/dt from v_ps (None: no estimate, only possible
        with the PZT loop off).
    sample_rate : float, optional
        Control and observer rate [Hz] (default 10 kHz).

    Notes
    -----
    A :class:`~smartbeam.loop.base.SampledLoop`: its fast channel is the fast
    observer (state ``[z_hat, eps_dz_hat]``) with the PD law
    ``v_pa = -K x_f + (K_p g) tau`` read from :meth:`FastFeedback.affine_coefficients`;
    with ``controller.fast`` None the observer still runs and ``v_pa = 0``.

    See Also
    --------
    smartbeam.paper_loop : builds this loop with designed gains.

    Examples
    --------
    >>> from smartbeam import QuinticTrajectory, paper_loop
    >>> loop = paper_loop(plant_modes=6)                   # a CompositeLoop
    >>> response = loop.simulate(QuinticTrajectory.paper(), t_end=2.5)
    >>> round(float(response.outputs["theta"][-1]), 3)     # 60 degrees = 1.047 rad
    1.047
    >>> bool(max(loop.linearized_poles().real) < 0)         # stable on the 6-mode plant
    True
    """

    kind = "composite_loop"

    def __init__(self, plant, model, controller: CompositeController,
                 slow_observer: SlidingModeObserver,
                 fast_observer: SlidingModeObserver | None = None, *, sample_rate=10_000.0):
        if not isinstance(controller, CompositeController):
            raise ValueError(f"controller must be a CompositeController, got "
                             f"{type(controller).__name__}")
        if controller.fast is not None and fast_observer is None:
            raise ValueError("the fast PZT law needs a fast observer (fast_observer=None)")
        if controller.fast is not None and controller.fast.n_modes != fast_observer.n_states // 2:
            raise ValueError(f"the fast law acts on {controller.fast.n_modes} modes, the fast "
                             f"observer estimates {fast_observer.n_states // 2}")
        self.controller = controller
        self.fast_observer = fast_observer
        super().__init__(plant, model, controller.slow, slow_observer, sample_rate=sample_rate)

    def _init_args(self):
        return {"plant": self.plant, "model": self.model, "controller": self.controller,
                "slow_observer": self.slow_observer, "fast_observer": self.fast_observer,
                "sample_rate": self.sample_rate}

    def with_slow_law(self, law):
        """The same loop with another slow sliding-mode law."""
        return self.replace(controller=CompositeController(law, self.controller.fast))

    def _fast_channel(self):
        fo = self.fast_observer
        if fo is None:
            return FastChannel.empty()
        phi, gamma = fo.discretize(self.dt)  # inputs [v_pa?, tau, v_ps_m, sw_f]
        n_f = fo.n_states
        b = np.zeros((n_f, 4))  # [tau, v_pa, v_ps_m, sw_f]
        col = 0
        if fo.input_labels[0] == "v_pa":
            b[:, 1] = gamma[:, 0]
            col = 1
        b[:, 0], b[:, 2], b[:, 3] = gamma[:, col], gamma[:, col + 1], gamma[:, col + 2]
        poles = [fo.error_poles, fo.inner_error_poles]
        law = self.controller.fast
        if law is None:
            c, tau_gain, v_max = np.zeros(n_f), 0.0, 0.0
        else:
            c, tau_gain = law.affine_coefficients()
            v_max = min(law.voltage_limit, self.plant.params.voltage_limit)
            fast = self.model.fast
            b_v = fast.B[:, [fast.find_input("v_pa")]]
            poles.append(np.linalg.eigvals(fast.A - b_v @ law.gain))
        # the sensor's feedthrough of the previous commands is taken out of the measurement
        d = dict(zip(fo.input_labels, fo.D, strict=True))
        held_output = np.array([d.get("tau", 0.0), d.get("v_pa", 0.0)])
        held_gain = -np.outer(gamma[:, col + 1], held_output)
        return FastChannel(A=phi, B=b, C=c, tau_gain=tau_gain, voltage_limit=v_max,
                           output_row=fo.C, boundary=fo.boundary, poles=np.concatenate(poles),
                           state_labels=tuple(fo.state_labels), estimates_fast_state=True,
                           held_gain=held_gain, held_output=held_output)

    def _extra_outputs(self, hist, tau):
        n = self.model.n_modes
        labels = ([f"z_f{j + 1}" for j in range(n)] + [f"z_f_hat{j + 1}" for j in range(n)]
                  + [f"eps_dz_f{j + 1}" for j in range(n)]
                  + [f"eps_dz_f_hat{j + 1}" for j in range(n)])
        lay = self.step_layout
        n_q = self.plant.n_modes
        x_p = hist[:, :lay.n_plant]
        q = x_p[:, 1:1 + n_q]
        q_dot = x_p[:, 2 + n_q:2 + 2 * n_q]
        model = self.model
        k_design = model.arm.K_qq
        g = model.quasi_steady_gain
        # the design modes are the plant's first modes (same shape basis), so the
        # true fast state is the projection of the plant deflection on them
        z_f = q[:, :n] @ k_design.T - np.outer(tau, g)
        eps_dz_f = model.epsilon * q_dot[:, :n] @ k_design.T
        if self.fast_observer is not None:
            x_f = hist[:, lay.fast]
            z_f_hat = x_f[:, :n] - np.outer(tau, g)
            eps_dz_f_hat = x_f[:, n:]
        else:
            z_f_hat = np.full_like(z_f, np.nan)
            eps_dz_f_hat = np.full_like(z_f, np.nan)
        return labels, [z_f.T, z_f_hat.T, eps_dz_f.T, eps_dz_f_hat.T]

    def _fast_blocks(self, dt, v_max):
        n = self.model.n_modes
        estimates = [f"z{j + 1}_hat" for j in range(n)] + [f"eps_dz{j + 1}_hat"
                                                         for j in range(n)]
        if self.fast_observer is not None:
            observer = self.fast_observer.io_system(dt=dt, name="fast_observer")
        else:
            observer = control.nlsys(None, lambda t, x, u, p: np.zeros(2 * n), inputs=0,
                                     outputs=estimates, dt=dt, name="no_fast_observer")
        law = self.controller.fast

        def fast(t, x, u, params):
            if law is None:
                return np.zeros(1)
            return np.array([float(np.clip(law.voltage(u[:n], u[n:2 * n], u[2 * n]),
                                           -v_max, v_max))])

        fast_law = control.nlsys(None, fast, inputs=[*estimates, "tau"], outputs=["v_pa"],
                                 dt=dt, name="fast_law")
        return [observer, fast_law]
