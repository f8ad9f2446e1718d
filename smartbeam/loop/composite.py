"""The paper's composite loop: sliding-mode torque and PD on the PZT through the fast
sliding-mode observer, around the full-order arm (a :class:`~smartbeam.loop.base.SampledLoop`).
"""

from __future__ import annotations

import math

import numpy as np

from ..design.load_compensation import design_load_compensation
from ..exceptions import InputTypeError
from ..gains import CompositeController, LoadCompensationDesign
from .base import SampledLoop
from .layout import DEFAULT_SAMPLE_RATE, FastChannel
from .observers import SlidingModeObserver, SuperTwistingObserver

__all__ = ["QUASI_STEADY_TORQUES", "CompositeLoop"]

#: The torque the quasi-steady deflection z_s and the fast observer follow:
#: ``'estimated'`` (default) the commanded torque plus the slow observer's low-passed
#: estimate of the rest of the hub torque, with the fast observer's model and its sensor
#: prediction driven by that same torque: under a constant hub disturbance d the loop
#: settles at tau = -d with the beam undeformed, z_s -> 0 and v_pa -> 0 (below 1e-8 V in
#: the paper case); ``'commanded'`` (the paper's structure, without the hub-load
#: compensation) the commanded torque only: under a constant load the PZT then holds a
#: voltage (+28.7 V for d = -0.05 N m in the paper case) that bends the beam, and under a
#: ramp the voltage grows with it. On the paper maneuver 'estimated' raises the peak PZT
#: voltage by 11 % (25.2 -> 28.0 V): at the voltage peak the estimate carries the beam's
#: reaction torque, 8 % of the commanded torque (theory page, fast law).
QUASI_STEADY_TORQUES = ("estimated", "commanded")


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
    slow_observer : SlidingModeObserver or SuperTwistingObserver
        Estimates theta_dot from the encoder and the torque: the linear injection with a
        boundary-layer switching term (:func:`~smartbeam.loop.slow_observer`, the
        default of :func:`~smartbeam.build_loop`) or the super-twisting observer
        (:func:`~smartbeam.loop.super_twisting_observer`; single-run simulation only).
    fast_observer : SlidingModeObserver or None
        Estimates z and eps dz/dt from v_ps (None: no estimate, only possible
        with the PZT loop off).
    sample_rate : float, optional
        Control and observer rate [Hz] (default 10 kHz).
    quasi_steady_torque : {'estimated', 'commanded'}, optional
        The torque ``z_s`` and the fast observer follow (:data:`QUASI_STEADY_TORQUES`;
        'commanded' is the paper's structure). Default 'estimated', or 'commanded' with
        the super-twisting slow observer (which has no torque estimate).
    load_compensation : bool or LoadCompensationDesign, optional
        With ``quasi_steady_torque='estimated'``: feed the hub-load estimate to the slow
        law through the rate it reads (:meth:`load_rate_gain`), filtered as the
        :class:`~smartbeam.gains.LoadCompensationDesign` says, so that the hub settles on
        the target under a constant load and its error stays bounded under a ramp. True:
        the filter :func:`~smartbeam.design.design_load_compensation` chooses for the
        slow law on the design model (an error if it finds none); False: none. Default
        (None): that filter, if it finds one, with 'estimated' and a fast observer, else
        none.
    delay_samples : float, optional
        Samples from a measurement to the command computed from it acting on the plant,
        0 (default) to 1 (see :class:`~smartbeam.loop.SampledLoop`).
    observer_form : {'predictor', 'current'}, optional
        The laws use the observers' one-step prediction (default) or their current
        estimate (see :class:`~smartbeam.loop.SampledLoop`).
    computation_delay : float, optional
        Deprecated alias of ``delay_samples`` (it warns).

    Notes
    -----
    A :class:`~smartbeam.loop.base.SampledLoop`: its fast channel is the fast
    observer (state ``[z_hat, eps_dz_hat]``) with the PD law
    ``v_pa = -K x_f + (K_p g) tau`` read from :meth:`FastFeedbackDesign.affine_coefficients`;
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
                 fast_observer: SlidingModeObserver | None = None, *,
                 sample_rate=DEFAULT_SAMPLE_RATE,
                 quasi_steady_torque=None, delay_samples=0,
                 observer_form="predictor", load_compensation=None,
                 computation_delay=None):
        self._default_torque = quasi_steady_torque is None
        if quasi_steady_torque is None:
            quasi_steady_torque = ("commanded" if isinstance(slow_observer, SuperTwistingObserver)
                                   else "estimated")
        if quasi_steady_torque not in QUASI_STEADY_TORQUES:
            raise ValueError(f"quasi_steady_torque must be one of {QUASI_STEADY_TORQUES}, got "
                             f"{quasi_steady_torque!r}")
        if quasi_steady_torque == "estimated" and isinstance(slow_observer,
                                                             SuperTwistingObserver):
            raise ValueError("quasi_steady_torque='estimated' needs the linear slow observer "
                             "(a SlidingModeObserver: its innovation is the torque estimate); "
                             "with slow_observer=SuperTwistingObserver use 'commanded'")
        self.quasi_steady_torque = quasi_steady_torque
        can_compensate = quasi_steady_torque == "estimated" and fast_observer is not None
        explicit = load_compensation is not None
        if load_compensation is None:
            load_compensation = can_compensate
        if not isinstance(load_compensation, (bool, LoadCompensationDesign)):
            raise InputTypeError(f"load_compensation must be True, False or a "
                                 f"LoadCompensationDesign, got {load_compensation!r}")
        if load_compensation is not False and not can_compensate:
            raise ValueError("load_compensation needs quasi_steady_torque='estimated' and "
                             "a fast observer (the hub-load estimate lives in its channel); "
                             "pass load_compensation=False")
        if load_compensation is True:
            load_compensation = design_load_compensation(
                controller.slow, model.slowest_fast_frequency)
            if load_compensation is None and explicit:
                raise ValueError(
                    "load_compensation=True: design_load_compensation finds none for this "
                    "slow law (its inertia uncertainty is too wide for the compensation's "
                    "own root; see smartbeam.design.load_compensation); pass a "
                    "LoadCompensationDesign to force one")
        #: The compensation's filter (a LoadCompensationDesign), or None: none.
        self.load_compensation = load_compensation or None
        if not isinstance(controller, CompositeController):
            raise InputTypeError(f"controller must be a CompositeController, got "
                                 f"{type(controller).__name__}")
        if controller.fast is not None and fast_observer is None:
            raise ValueError("the fast PZT law needs a fast observer (fast_observer=None)")
        if controller.fast is not None and controller.fast.n_modes != fast_observer.n_states // 2:
            raise ValueError(f"the fast law acts on {controller.fast.n_modes} modes, the fast "
                             f"observer estimates {fast_observer.n_states // 2}")
        self.controller = controller
        self.fast_observer = fast_observer
        super().__init__(plant, model, controller.slow, slow_observer, sample_rate=sample_rate,
                         delay_samples=delay_samples, observer_form=observer_form,
                         computation_delay=computation_delay)

    def _init_args(self):
        return {"plant": self.plant, "model": self.model, "controller": self.controller,
                "slow_observer": self.slow_observer, "fast_observer": self.fast_observer,
                "sample_rate": self.sample_rate,
                "quasi_steady_torque": None if self._default_torque else self.quasi_steady_torque,
                "load_compensation": self.load_compensation or False,
                **self._timing_args()}

    def replace(self, **changes):
        """A loop of the same kind with some constructor arguments changed (see
        :meth:`SampledLoop.replace`). A change to a structure without a hub-load estimate
        (``quasi_steady_torque='commanded'``, a super-twisting slow observer, no fast
        observer) drops the load compensation unless ``load_compensation`` is given too:
        ``loop.replace(quasi_steady_torque='commanded')`` is the paper's own structure."""
        args = {**self._init_args(), **changes}
        if "load_compensation" not in changes and args["load_compensation"] is not False:
            torque = args["quasi_steady_torque"]
            if torque is None:
                torque = ("commanded" if isinstance(args["slow_observer"],
                                                    SuperTwistingObserver) else "estimated")
            if torque != "estimated" or args["fast_observer"] is None:
                changes = {**changes, "load_compensation": False}
        return super().replace(**changes)

    def with_slow_law(self, law):
        """The same loop with another slow sliding-mode law."""
        return self.replace(controller=CompositeController(law, self.controller.fast))

    def _channel_plant_values(self, plant):
        return plant.params.voltage_limit  # the only value of the plant read below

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
            fast = self.model.fast_data
            b_v = fast.B[:, [fast.find_input("v_pa")]]
            poles.append(np.linalg.eigvals(fast.A - b_v @ law.gain))
        # the sensor's feedthrough of the previous commands is taken out of the measurement
        d = dict(zip(fo.input_labels, fo.D, strict=True))
        held_output = np.array([d.get("tau", 0.0), d.get("v_pa", 0.0)])
        held_gain = -np.outer(gamma[:, col + 1], held_output)
        labels = tuple(fo.state_labels)
        slow_coupling = None
        if self.quasi_steady_torque == "estimated":
            # z_s and the fast observer follow the torque acting on the hub: the commanded
            # torque plus w, the slow observer's estimate of the rest (its innovation times
            # the inertia: the estimated acceleration less the commanded one), low-passed
            # at the slow loop's bandwidth so that the flexible modes' own reaction torque
            # (at their frequencies) stays out. Under a constant hub disturbance the loop
            # settles at tau = -d with the hub at rest: z_s -> 0 and v_pa -> 0.
            # The observer's model and its sensor prediction are driven alike: over
            # (t_k, t_k+1) the model feels tau[k] + w[k+1], and the prediction at t_k+1
            # holds the feedthrough of that same torque (held_output tau[k] plus
            # d_tau w[k+1] through output_row), so a constant load leaves no bias.
            innovation = self.load_estimate_weights()
            bandwidth = self.controller.slow.slope
            alpha = math.exp(-bandwidth * self.dt)
            b_tau = b[:, [0]]
            # its injection subtracts that prediction: -L d_tau w[k+1], as held_gain does
            # for the commands
            w_column = alpha * b_tau - b[:, [2]] * held_output[0]
            phi = np.block([[phi, w_column], [np.zeros((1, n_f)), np.array([[alpha]])]])
            b = np.vstack([b, np.zeros((1, 4))])
            slow_coupling = np.zeros((n_f + 1, 2))
            slow_coupling[:n_f] = (1.0 - alpha) * np.outer(b_tau[:, 0], innovation)
            slow_coupling[-1] = (1.0 - alpha) * innovation
            c = np.r_[c, tau_gain]
            held_gain = np.vstack([held_gain, np.zeros((1, 2))])
            poles.append(np.array([-bandwidth]))
            labels = (*labels, "tau_rest_hat")
        rate_row = None
        comp = self.load_compensation
        if comp is not None:
            # the law reads w_hat through order - 1 further first-order stages at the
            # compensation's stage corners (each driven by the previous stage's sample;
            # unit DC gain), which keep the first flexible mode's reaction torque out of it
            n_c = comp.order - 1
            stages = comp.stage_bandwidths()
            betas = np.exp(-stages * self.dt)
            i_w = n_f  # tau_rest_hat

            def grow(n_new):
                nonlocal phi, b, slow_coupling, c, held_gain
                n_0 = phi.shape[0]
                grown = np.zeros((n_0 + n_new, n_0 + n_new))
                grown[:n_0, :n_0] = phi
                phi = grown
                b = np.vstack([b, np.zeros((n_new, 4))])
                slow_coupling = np.vstack([slow_coupling, np.zeros((n_new, 2))])
                c = np.r_[c, np.zeros(n_new)]
                held_gain = np.vstack([held_gain, np.zeros((n_new, 2))])
                return n_0

            def chain(first, source, n_stages):
                for j in range(n_stages):
                    phi[first + j, first + j] = betas[j]
                    phi[first + j, source if j == 0 else first + j - 1] = 1.0 - betas[j]

            c_w = self.load_rate_gain()
            if self._bias_chain():
                # and the observer's rate bias, through the same filter: the share of its
                # injection (and of the torque's hold) in the angle estimate's increment
                # over a sample, b = (theta_hat[k+1] - theta_hat[k]) / dt - theta_dot_hat[k]
                # (zero on a motion the rigid model explains; -theta_dot_hat at rest, in
                # or outside the observer's boundary layer), added to the rate the law
                # reads: at rest the law then reads the rate estimate's change, unbiased.
                # The filter is linear: one chain carries c_w w + b, its first stage at the
                # slope as w_hat's (load_rate_hat1 = c_w w_hat + b_hat)
                so = self.slow_observer
                _, gamma_s = so.discretize(self.dt)
                m = so.B.shape[1]
                first = grow(comp.order)
                phi[first, first] = alpha
                b[first, 0] = (1.0 - alpha) * gamma_s[0, 0] / self.dt
                slow_coupling[first] = (1.0 - alpha) * (c_w * innovation
                                                        + gamma_s[0, m:m + 2] / self.dt)
                chain(first + 1, first, n_c)
                labels = (*labels, *(f"load_rate_hat{j + 1}" for j in range(comp.order)))
                poles.append(np.array([-bandwidth, *-stages]))
                rows = {first + comp.order - 1: 1.0}
            else:
                first = grow(n_c)
                chain(first, i_w, n_c)
                labels = (*labels, *(f"tau_rest_filtered{j + 1}" for j in range(n_c)))
                poles.append(-stages)
                rows = {first + n_c - 1 if n_c else i_w: c_w}
            rate_row = np.zeros(len(labels))
            for i, value in rows.items():
                rate_row[i] = value
        output_row = np.r_[fo.C, np.zeros(len(labels) - n_f)]
        if self.quasi_steady_torque == "estimated":
            output_row[n_f] = held_output[0]  # d_tau w[k+1], with the model's torque
        return FastChannel(A=phi, B=b, C=c, tau_gain=tau_gain, voltage_limit=v_max,
                           output_row=output_row, boundary=fo.boundary,
                           poles=np.concatenate(poles), state_labels=labels,
                           estimates_fast_state=True, held_gain=held_gain,
                           held_output=held_output, slow_coupling=slow_coupling,
                           rate_row=rate_row)

    def load_estimate_weights(self):
        """The weights ``[c_e, c_sw]`` [N m per rad, N m] of the slow observer's output
        error ``e_s`` and switching value ``sw_s`` in the hub-load estimate's input
        ``w = c_e e_s + c_sw sw_s`` (before its low-pass): the inertia times the hub
        acceleration the observer's injection adds. With ``hold='innovation'`` that is
        the rate increment the sampled injection adds over a sample, divided by ``dt``
        (``M [Gamma_L, Gamma_rho]_2 / dt``), so that a constant load ``d`` gives ``w = d``
        exactly and a hub turning at constant rate ``w = 0``; with ``hold='measurement'``
        the continuous injection ``M [l_2, rho_2]``.

        Returns
        -------
        ndarray, shape (2,)
        """
        so = self.slow_observer
        per_torque = float(so.B[1, 0])  # hub acceleration per unit torque, 1/M
        if getattr(so, "hold", "measurement") == "innovation":
            _, gamma = so.discretize(self.dt)
            m = so.B.shape[1]
            return np.array([gamma[1, m], gamma[1, m + 1]]) / (self.dt * per_torque)
        return np.array([so.gain[1], so.switching[1]]) / per_torque

    def _bias_chain(self):
        """True if the fast channel estimates the slow observer's rate bias (a slow
        observer holding its output error, whose angle increment over a sample is linear
        in that error)."""
        return getattr(self.slow_observer, "hold", "measurement") == "innovation"

    def load_rate_gain(self):
        """The gain ``c_w`` [rad/s per N m] of the hub-load estimate ``w`` on the rate the
        slow law reads (``theta_dot_hat + c_w w``, with ``quasi_steady_torque='estimated'``
        and the load compensation on).

        At rest under a constant load ``d`` the loop holds ``tau = -d``; the estimate
        settles at ``w = s d`` (``s = 1`` with the observer's consistent weights,
        :meth:`load_estimate_weights`) and the slow observer, whose model lacks the load,
        at a rate estimate ``b_v d`` (``b_v = -l1 / (M0 l2)`` in continuous time, ``l1,
        l2`` its gains inside its boundary layer). Inside its layer the law gives
        ``tau = -(M0 lambda + k / alpha) r - (k / alpha) lambda e`` for the rate ``r`` it
        reads, so zero error ``e`` needs ``r = d / (M0 lambda + k / alpha)``. With a slow
        observer holding its output error (the default) the fast channel also estimates
        ``-b_v d`` itself (the ``rate_bias_hat`` states: the injection's share of the
        angle estimate's increment, which at rest is ``-theta_dot_hat`` in or outside the
        observer's boundary layer), and ``c_w = 1 / ((M0 lambda + k / alpha) s)``;
        otherwise ``c_w = (1 / (M0 lambda + k / alpha) - b_v) / s`` with ``b_v`` from the
        observer's discrete steady state inside its boundary layer. Either way the hub
        settles on the target under a constant load, and under a ramp load its error
        stays bounded.

        Returns
        -------
        float
        """
        so, law = self.slow_observer, self.controller.slow
        phi, gamma = so.discretize(self.dt)
        m = so.B.shape[1]
        g_tau, g_sw = gamma[:, 0], gamma[:, m + 1]
        # x = phi x + g_tau tau + g_sw sw (theta_m = 0, tau = -1, sw = -C x / delta)
        x = np.linalg.solve(np.eye(2) - phi + np.outer(g_sw, so.C) / so.boundary, -g_tau)
        e = -float(so.C @ x)
        s = float(self.load_estimate_weights() @ [e, e / so.boundary])
        bias = 0.0 if self._bias_chain() else float(x[1])
        m0 = law.inertia
        return float((1.0 / (m0 * law.slope + law.switching_gain / law.boundary_layer)
                      - bias) / s)

    def extra_outputs(self, hist, tau):
        """The fast state, its estimates and the torque the fast channel follows (see
        :meth:`SampledLoop.extra_outputs`)."""
        n = self.model.n_modes
        labels = ([f"z_f{j + 1}" for j in range(n)] + [f"z_f_hat{j + 1}" for j in range(n)]
                  + [f"eps_dz_f{j + 1}" for j in range(n)]
                  + [f"eps_dz_f_hat{j + 1}" for j in range(n)] + ["tau_acting_hat"])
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
            eps_dz_f_hat = x_f[:, n:2 * n]
        else:
            z_f_hat = np.full_like(z_f, np.nan)
            eps_dz_f_hat = np.full_like(z_f, np.nan)
        # the torque the fast channel follows (see _fast_channel): the commanded one plus,
        # with quasi_steady_torque='estimated', the estimate of what else acts on the hub
        tau_acting = tau.copy()
        if self.fast_observer is not None and self.quasi_steady_torque == "estimated":
            tau_acting += hist[:, lay.fast][:, 2 * n]
        return labels, [z_f.T, z_f_hat.T, eps_dz_f.T, eps_dz_f_hat.T, tau_acting[None, :]]
