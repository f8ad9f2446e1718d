"""Sampled-data simulation of the composite control loop on the full-order arm.

The controller and both observers run at a fixed sample rate; the linear plant
(more modes than the design model, modal damping) is propagated exactly
between samples (zero-order hold, matrix exponential). Plant, observers and
the linear parts of the laws are stacked into one discrete linear system

    X[k+1] = A X[k] + B n[k],

where ``n[k]`` holds the few nonlinear scalars of the step: saturated torque
and voltage, the disturbance, the quantised and noisy measurements and the
observers' switching terms. The loop evaluates only those scalars in Python,
so the cost of a step does not grow with the sign functions.

The same closed loop is available as a python-control interconnection
(:meth:`CompositeLoop.interconnect`) for :func:`control.input_output_response`.
"""

from __future__ import annotations

import math

import control
import numpy as np

from ..exceptions import SimulationDivergedError
from ..trajectory import QuinticTrajectory
from .base import _run_setup, _zoh
from .laws import CompositeController
from .observers import SlidingModeObserver

__all__ = [
    "CompositeLoop",
]


class CompositeLoop:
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

    See Also
    --------
    smartbeam.paper_loop : builds this loop with designed gains.

    Examples
    --------
    >>> from smartbeam import QuinticTrajectory, paper_loop
    >>> loop = paper_loop(plant_modes=6)                   # a CompositeLoop
    >>> response = loop.simulate(QuinticTrajectory.paper(), t_end=2.5)
    >>> theta = response.outputs[response.output_labels.index("theta")]
    >>> round(float(theta[-1]), 3)                          # 60 degrees = 1.047 rad
    1.047
    >>> bool(max(loop.linearized_poles().real) < 0)         # stable on the 6-mode plant
    True
    """

    def __init__(self, plant, model, controller: CompositeController,
                 slow_observer: SlidingModeObserver,
                 fast_observer: SlidingModeObserver | None = None, *, sample_rate=10_000.0):
        if not (isinstance(sample_rate, (int, float)) and math.isfinite(sample_rate)
                and sample_rate > 0):
            raise ValueError(f"sample_rate must be a finite number > 0 [Hz], got {sample_rate!r}")
        if plant.normalization != model.arm.normalization:
            raise ValueError("plant and design model must use the same mode normalisation")
        if plant.n_modes < model.n_modes:
            raise ValueError(
                f"the plant needs at least the design model's {model.n_modes} modes, "
                f"got {plant.n_modes}"
            )
        if controller.fast is not None and fast_observer is None:
            raise ValueError("the fast PZT law needs a fast observer (fast_observer=None)")
        self.plant = plant
        self.model = model
        self.controller = controller
        self.slow_observer = slow_observer
        self.fast_observer = fast_observer
        self.sample_rate = float(sample_rate)
        self.dt = 1.0 / self.sample_rate
        self._check_rate()
        self._build()

    # --------------------------------------------------------------- checks
    def closed_loop_poles(self):
        """Poles the sampled loop must realise [1/s]: observer error dynamics outside and
        inside their boundary layers and, with the PZT loop on, the design model's fast
        closed loop ``A_f - B_f K``."""
        poles = [self.slow_observer.error_poles, self.slow_observer.inner_error_poles]
        if self.fast_observer is not None:
            poles += [self.fast_observer.error_poles, self.fast_observer.inner_error_poles]
        if self.controller.fast is not None:
            fast = self.model.fast
            b = fast.B[:, [fast.input_labels.index("v_pa")]]
            poles.append(np.linalg.eigvals(fast.A - b @ self.controller.fast.gain[None, :]))
        return np.concatenate(poles)

    def _linear_parts(self):
        """``n = N X + R r`` inside every boundary layer; r = [theta_d, theta_d_dot,
        theta_d_ddot, d, n_v]."""
        n_x = self._n_x
        theta, v_ps, theta_hat, theta_dot_hat, k_x, v_ps_hat, _ = self._c_sig
        slow = self.controller.slow
        lam, m_hat = slow.slope, slow.inertia
        gain = slow.switching_gain / slow.boundary_layer
        n = np.zeros((7, n_x))
        r = np.zeros((7, 5))
        # tau = M (theta_d'' - lam (w_hat - theta_d')) - gain (lam (theta - theta_d) + w_hat
        #       - theta_d')
        n[0] = -m_hat * lam * theta_dot_hat - gain * (lam * theta + theta_dot_hat)
        r[0] = [gain * lam, m_hat * lam + gain, m_hat, 0.0, 0.0]
        r[1, 3] = 1.0
        if self.controller.fast is not None:
            n[2] = self._kpg * n[0] - k_x
            r[2] = self._kpg * r[0]
        n[3] = theta
        n[4] = v_ps
        r[4, 4] = 1.0
        n[5] = (theta - theta_hat) / self.slow_observer.boundary
        if self.fast_observer is not None:
            n[6] = (v_ps - v_ps_hat) / self.fast_observer.boundary
            r[6, 4] = 1.0 / self.fast_observer.boundary
        return n, r

    def linearized_system(self, *, name="composite_loop_lin"):
        """The sampled closed loop linearised inside every boundary layer.

        With no saturation active (``|sigma| < alpha``, observer errors inside
        their boundary layers, torque and voltage below their limits, no
        encoder quantisation) the loop is exactly this discrete linear system.

        Parameters
        ----------
        name : str, optional

        Returns
        -------
        control.StateSpace
            Discrete time (``dt`` = the sample time); inputs ``theta_d``,
            ``theta_d_dot``, ``theta_d_ddot``, ``d``, ``n_v`` (as
            :meth:`interconnect`); outputs ``theta``, ``tip``, ``v_ps``,
            ``tau``, ``v_pa``.
        """
        n_x = self._n_x
        a = self._step_matrix[:n_x, :n_x]
        b = self._step_matrix[:n_x, n_x:]
        n, r = self._linear_parts()
        theta, v_ps, *_, tip = self._c_sig
        c = np.vstack([theta, tip, v_ps, n[0], n[2]])
        d = np.vstack([np.zeros((3, 5)), r[0], r[2]])
        return control.ss(a + b @ n, b @ r, c, d, self.dt, name=name,
                          inputs=["theta_d", "theta_d_dot", "theta_d_ddot", "d", "n_v"],
                          outputs=["theta", "tip", "v_ps", "tau", "v_pa"])

    def linearized_poles(self):
        """Continuous-time equivalents of the :meth:`linearized_system` poles [1/s].

        ``log(z) / dt``, sorted by magnitude: whether the design is stable on
        this plant, spillover of the modes the design model leaves out included.
        """
        z = np.linalg.eigvals(self.linearized_system().A).astype(complex)
        poles = np.log(z) / self.dt
        return poles[np.argsort(np.abs(poles))]

    def _check_rate(self):
        f_plant = float(self.plant.natural_frequencies()[-1])
        f_loop = float(np.max(np.abs(self.closed_loop_poles()))) / (2 * math.pi)
        needed = max(2.0 * f_plant, 10.0 * f_loop)
        if self.sample_rate < needed:
            raise ValueError(
                f"sample_rate {self.sample_rate:g} Hz is too slow: it must be >= {needed:.4g} Hz "
                f"(twice the plant's highest mode, {f_plant:.4g} Hz, so that no mode aliases, "
                f"and ten times the fastest observer or fast-loop pole, {f_loop:.4g} Hz); raise "
                "the rate, slow down the gains or use fewer plant modes"
            )

    # ---------------------------------------------------------------- build
    def _build(self):
        plant, model, dt = self.plant, self.model, self.dt
        n_design = model.n_modes
        sys = plant.linear_system()
        n_p = sys.nstates
        b = sys.B if sys.B.shape[1] == 2 else np.column_stack([sys.B, np.zeros(n_p)])
        phi_p, gamma_p = _zoh(sys.A, b, dt)
        self._plant_sys = sys

        so = self.slow_observer
        phi_s, gamma_s = so.discretize(dt)  # inputs [tau, theta_m, sw_s]
        fo = self.fast_observer
        n_f = 0 if fo is None else fo.n_states
        if fo is not None:
            phi_f, gamma_f = fo.discretize(dt)  # inputs [v_pa?, tau, v_ps_m, sw_f]
            has_v = fo.input_labels[0] == "v_pa"

        # X = [x_p, x_s, x_f]; n = [tau, d, v_pa, theta_m, v_ps_m, sw_s, sw_f]
        n_x = n_p + 2 + n_f
        self._n_x = n_x
        a = np.zeros((n_x, n_x))
        bn = np.zeros((n_x, 7))
        a[:n_p, :n_p] = phi_p
        bn[:n_p, 0] = gamma_p[:, 0]
        bn[:n_p, 1] = gamma_p[:, 0]
        bn[:n_p, 2] = gamma_p[:, 1]
        s = slice(n_p, n_p + 2)
        a[s, s] = phi_s
        bn[s, 0] = gamma_s[:, 0]
        bn[s, 3] = gamma_s[:, 1]
        bn[s, 5] = gamma_s[:, 2]
        if fo is not None:
            f = slice(n_p + 2, n_x)
            a[f, f] = phi_f
            col = 0
            if has_v:
                bn[f, 2] = gamma_f[:, 0]
                col = 1
            bn[f, 0] = gamma_f[:, col]
            bn[f, 4] = gamma_f[:, col + 1]
            bn[f, 6] = gamma_f[:, col + 2]

        # signals the step needs: theta, v_ps (true), theta_hat, theta_dot_hat,
        # K x_f_hat (fast law), v_ps_hat
        c_sig = np.zeros((7, n_x))
        c_sig[6, :n_p] = sys.C[sys.output_labels.index("tip")]
        c_sig[0, :n_p] = sys.C[0]
        if plant.has_sensor:
            c_sig[1, :n_p] = sys.C[sys.output_labels.index("v_ps")]
        c_sig[2, n_p] = 1.0
        c_sig[3, n_p + 1] = 1.0
        fast_law = self.controller.fast
        if fast_law is not None:
            c_sig[4, n_p + 2:] = fast_law.gain
            self._kpg = float(fast_law.K_p @ fast_law.quasi_steady_gain)
        else:
            self._kpg = 0.0
        if fo is not None:
            c_sig[5, n_p + 2:] = fo.C
        self._step_matrix = np.vstack([np.hstack([a, bn]), np.hstack([c_sig @ a, c_sig @ bn])])
        self._c_sig = c_sig
        self._n_p = n_p
        self._n_design = n_design

    # ----------------------------------------------------------- simulation
    def simulate(self, trajectory: QuinticTrajectory, t_end=None, *, disturbances=None,
                 initial_state=None, divergence_angle=100.0):
        """Simulate the maneuver.

        Parameters
        ----------
        trajectory : QuinticTrajectory
            Reference hub angle.
        t_end : float, optional
            Final time [s] (default ``trajectory.t_f + 3``).
        disturbances : Disturbances, optional
            Noise, quantisation and disturbance torque (default none).
        initial_state : array_like, optional
            Plant state at t = 0 (default: at rest at ``theta_0``).
        divergence_angle : float, optional
            |theta| [rad] beyond which the run counts as diverged.

        Returns
        -------
        control.TimeResponseData
            Outputs (see :attr:`output_labels`) and the plant states, on the
            sample grid.

        Raises
        ------
        SimulationDivergedError
            If the state becomes non-finite, |theta| exceeds ``divergence_angle`` or
            the tip deflection exceeds the beam length (far outside the linear model).
        """
        run = _run_setup(self, trajectory, t_end, disturbances, initial_state, n_scalars=7)
        t, dist, n_steps, hist = run.t, run.disturbances, run.n_steps, run.history
        theta_d, theta_d_dot, theta_d_ddot = run.reference
        noise, torque_dist = run.noise, run.torque
        n_x, n_p = self._n_x, self._n_p
        x0 = hist[0, :n_x]
        signals = self._c_sig @ x0
        sigma_hist = np.empty(n_steps + 1)

        slow = self.controller.slow
        lam, k_sw, alpha, m_hat = slow.slope, slow.switching_gain, slow.boundary_layer, slow.inertia
        tau_max = min(slow.torque_limit, self.plant.params.torque_limit)
        fast_on = self.controller.fast is not None
        v_max = self.plant.params.voltage_limit if fast_on else 0.0
        if fast_on:
            v_max = min(v_max, self.controller.fast.voltage_limit)
        kpg = self._kpg
        delta_s = self.slow_observer.boundary
        delta_f = self.fast_observer.boundary if self.fast_observer is not None else 1.0
        res = dist.encoder_resolution
        step_matrix = self._step_matrix
        top, bottom = step_matrix[:n_x], step_matrix[n_x:]
        td, tdd, tddd = theta_d.tolist(), theta_d_dot.tolist(), theta_d_ddot.tolist()
        noise_l, dist_l = noise.tolist(), torque_dist.tolist()
        th, vps, th_hat, om_hat, kx, vps_hat, tip = signals.tolist()
        limit = divergence_angle
        tip_limit = self.plant.params.beam.length
        # The step is inlined scalar code: a function call per step would cost more than
        # the step. CompensatorLoop.simulate (alternatives.py) repeats the slow law and
        # the slow observer's switching; a change to them must go in both.
        for k in range(n_steps + 1):
            theta_m = round(th / res) * res if res else th
            vps_m = vps + noise_l[k]
            e = theta_m - td[k]
            e_dot = om_hat - tdd[k]
            sigma = lam * e + e_dot
            s = sigma / alpha
            s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
            tau = m_hat * (tddd[k] - lam * e_dot) - k_sw * s
            tau = tau_max if tau > tau_max else (-tau_max if tau < -tau_max else tau)
            if fast_on:
                v = kpg * tau - kx
                v = v_max if v > v_max else (-v_max if v < -v_max else v)
            else:
                v = 0.0
            sw_s = (theta_m - th_hat) / delta_s
            sw_s = 1.0 if sw_s > 1.0 else (-1.0 if sw_s < -1.0 else sw_s)
            sw_f = (vps_m - vps_hat) / delta_f
            sw_f = 1.0 if sw_f > 1.0 else (-1.0 if sw_f < -1.0 else sw_f)
            row = hist[k]
            row[n_x:] = (tau, dist_l[k], v, theta_m, vps_m, sw_s, sw_f)
            sigma_hist[k] = sigma
            if k == n_steps:
                break
            np.dot(top, row, out=hist[k + 1, :n_x])
            th, vps, th_hat, om_hat, kx, vps_hat, tip = (bottom @ row).tolist()
            if not (-limit < th < limit and -tip_limit < tip < tip_limit):  # catches NaN too
                self._diverged(t[k + 1], hist[k + 1, :n_p], th, tip, limit)
        if not np.all(np.isfinite(hist)):
            bad = int(np.argmax(~np.all(np.isfinite(hist), axis=1)))
            self._diverged(t[bad], hist[bad, :n_p], math.nan, math.nan, limit)
        return self._response(t, hist, sigma_hist, theta_d, theta_d_dot, dist)

    def _diverged(self, time, state, theta, tip, limit):
        raise SimulationDivergedError(
            f"simulation diverged at t = {time:.6g} s (hub angle {theta:.4g} rad, limit "
            f"+/-{limit:g} rad; tip deflection {tip:.4g} m, limit +/- the beam length): the "
            "closed loop is unstable on this plant; reduce the gains, raise the sample rate "
            "or check the design against the plant's modes",
            time=float(time), state=np.array(state),
        )

    @property
    def output_labels(self):
        """Names of the simulation outputs."""
        n = self._n_design
        return (["theta", "theta_d", "theta_dot", "theta_dot_d", "theta_hat", "theta_dot_hat",
                 "theta_m", "tip", "v_ps", "v_ps_m", "tau", "v_pa", "sigma", "disturbance"]
                + [f"z_f{j + 1}" for j in range(n)] + [f"z_f_hat{j + 1}" for j in range(n)]
                + [f"eps_dz_f{j + 1}" for j in range(n)]
                + [f"eps_dz_f_hat{j + 1}" for j in range(n)])

    def _response(self, t, hist, sigma, theta_d, theta_d_dot, dist):
        n_x, n_p, n = self._n_x, self._n_p, self._n_design
        plant = self.plant
        n_q = plant.n_modes
        x_p = hist[:, :n_p]
        q = x_p[:, 1:1 + n_q]
        q_dot = x_p[:, 2 + n_q:2 + 2 * n_q]
        tau, dist_torque, v = hist[:, n_x], hist[:, n_x + 1], hist[:, n_x + 2]
        theta_m, vps_m = hist[:, n_x + 3], hist[:, n_x + 4]
        model = self.model
        k_design = model.arm.K_qq
        g = model.quasi_steady_gain
        # the design modes are the plant's first modes (same shape basis), so the
        # true fast state is the projection of the plant deflection on them
        z = q[:, :n] @ k_design.T
        z_f = z - np.outer(tau, g)
        eps_dz_f = model.epsilon * q_dot[:, :n] @ k_design.T
        if self.fast_observer is not None:
            x_f = hist[:, n_p + 2:n_x]
            z_f_hat = x_f[:, :n] - np.outer(tau, g)
            eps_dz_f_hat = x_f[:, n:]
        else:
            z_f_hat = np.full_like(z_f, np.nan)
            eps_dz_f_hat = np.full_like(z_f, np.nan)
        v_ps = q @ plant.C_ps[0] if plant.has_sensor else np.zeros(t.size)
        outputs = np.column_stack([
            x_p[:, 0], theta_d, x_p[:, 1 + n_q], theta_d_dot, hist[:, n_p], hist[:, n_p + 1],
            theta_m, q @ plant.tip_vector, v_ps, vps_m, tau, v, sigma, dist_torque,
            z_f, z_f_hat, eps_dz_f, eps_dz_f_hat,
        ]).T
        return control.TimeResponseData(
            t, outputs, x_p.T, np.vstack([tau + dist_torque, v]),
            output_labels=self.output_labels, state_labels=self._plant_sys.state_labels,
            input_labels=["tau_plant", "v_pa"], sysname="composite_loop", plot_inputs=False,
            title="composite loop",
        )

    # ---------------------------------------------------- python-control form
    def interconnect(self, *, encoder_resolution=0.0, name="composite_loop"):
        """The same sampled closed loop as a python-control interconnection.

        Discrete-time blocks at the loop's sample time: the plant (ZOH), a
        measurement block (encoder quantisation, additive sensor noise), both
        observers (their :meth:`~SlidingModeObserver.io_system` in discrete
        form) and the controller. External inputs ``theta_d``,
        ``theta_d_dot``, ``theta_d_ddot``, ``d`` (disturbance torque) and
        ``n_v`` (sensor noise); outputs ``theta``, ``tip``, ``v_ps``, ``tau``,
        ``v_pa``, ``sigma``, ``theta_dot_hat``.

        Parameters
        ----------
        encoder_resolution : float, optional
            Quantisation step of the encoder [rad] (0: ideal), as in
            :class:`Disturbances`.
        name : str, optional

        Returns
        -------
        control.InterconnectedSystem
        """
        dt = self.dt
        sys = self._plant_sys
        tau_max = min(self.controller.slow.torque_limit, self.plant.params.torque_limit)
        v_max = self.plant.params.voltage_limit
        if self.controller.fast is not None:
            v_max = min(v_max, self.controller.fast.voltage_limit)
        b = sys.B if sys.B.shape[1] == 2 else np.column_stack([sys.B, np.zeros(sys.nstates)])
        phi, gamma = _zoh(sys.A, b, dt)
        plant = control.ss(phi, gamma, sys.C, np.zeros((sys.noutputs, 2)), dt,
                           inputs=["tau_plant", "v_pa"], outputs=sys.output_labels,
                           states=sys.state_labels, name="plant")
        has_sensor = "v_ps" in sys.output_labels
        res = float(encoder_resolution)

        def measure(t, x, u, params):
            theta = u[0]
            return np.array([round(theta / res) * res if res else theta, u[1] + u[2]])

        measurement = control.nlsys(
            None, measure, inputs=["theta", "v_ps" if has_sensor else "zero", "n_v"],
            outputs=["theta_m", "v_ps_m"], dt=dt, name="measurement")
        n = self.model.n_modes
        controller = self.controller

        def law(t, x, u, params):
            z, w = u[2:2 + n], u[2 + n:2 + 2 * n]
            e = u[0] - u[2 + 2 * n]
            e_dot = u[1] - u[3 + 2 * n]
            slow = controller.slow
            tau = float(np.clip(slow.torque(e, e_dot, u[4 + 2 * n]), -tau_max, tau_max))
            v = 0.0
            if controller.fast is not None:
                v = float(np.clip(controller.fast.voltage(z, w, tau), -v_max, v_max))
            return np.array([tau, v, slow.sigma(e, e_dot)])

        ctrl = control.nlsys(None, law, inputs=controller.input_labels(n),
                             outputs=["tau", "v_pa", "sigma"], dt=dt,
                             name="controller")
        tau_sum = control.summing_junction(["tau", "d"], "tau_plant", dt=dt, name="tau_sum")
        blocks = [plant, measurement, ctrl, tau_sum,
                  self.slow_observer.io_system(dt=dt, name="slow_observer")]
        if self.fast_observer is not None:
            blocks.append(self.fast_observer.io_system(dt=dt, name="fast_observer"))
        else:
            zeros = control.nlsys(None, lambda t, x, u, p: np.zeros(2 * n), inputs=0,
                                  outputs=[f"z{j + 1}_hat" for j in range(n)]
                                  + [f"eps_dz{j + 1}_hat" for j in range(n)],
                                  dt=dt, name="no_fast_observer")
            blocks.append(zeros)
        if not has_sensor:
            blocks.append(control.nlsys(None, lambda t, x, u, p: np.zeros(1), inputs=0,
                                        outputs=["zero"], dt=dt, name="zero"))
        inplist = ["theta_d", "theta_d_dot", "theta_d_ddot", "d", "n_v"]
        outlist = ["theta", "tip"] + (["v_ps"] if has_sensor else []) \
            + ["tau", "v_pa", "sigma", "theta_dot_hat"]
        return control.interconnect(
            blocks, name=name, inplist=inplist, outlist=outlist, inputs=inplist,
            outputs=outlist, check_unused=False,
        )
