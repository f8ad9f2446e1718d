"""The slow sliding-mode loop with a linear output-feedback compensator on the PZT."""

from __future__ import annotations

import math

import control
import numpy as np

from ..exceptions import SimulationDivergedError
from ..trajectory import QuinticTrajectory
from .base import _run_setup, _zoh
from .laws import SlidingModeController
from .observers import SlidingModeObserver

__all__ = ["CompensatorLoop"]


# ----------------------------------------------------------------------- the loop
class CompensatorLoop:
    """The slow sliding-mode loop plus a linear output-feedback compensator v_ps -> v_pa.

    Same plant discretisation (exact ZOH), slow law, slow observer, measurement
    model (quantised encoder, noisy sensor) and saturations as
    :class:`~smartbeam.loop.composite.CompositeLoop`; the fast observer and the PD law
    are replaced by the compensator, discretised with a zero-order hold on the
    measured sensor voltage (``x_c[k+1] = A_d x_c[k] + B_d v_ps_m[k]``,
    ``v_pa[k] = sat(C_d x_c[k] + D_d v_ps_m[k])``).

    Parameters
    ----------
    plant : FlexibleArm
    model : TwoTimeScaleModel
        Design model (the slow observer's and the slow law's model).
    slow : SlidingModeController
    slow_observer : SlidingModeObserver
    compensator : control.StateSpace
        SISO, input ``v_ps``, output ``v_pa``; continuous time (discretised here)
        or discrete with ``dt = 1 / sample_rate``.
    voltage_limit : float, optional
        Saturation of ``v_pa`` [V] (default the plant's ``voltage_limit``).
    sample_rate : float, optional
        Loop rate [Hz] (default 10 kHz).

    Examples
    --------
    >>> from smartbeam import QuinticTrajectory, paper_loop
    >>> from smartbeam.design import ppf_compensator
    >>> base = paper_loop(plant_modes=4, sample_rate=2000.0)
    >>> loop = CompensatorLoop(base.plant, base.model, base.controller.slow,
    ...                        base.slow_observer, ppf_compensator(41.9, 0.3, 20.0),
    ...                        sample_rate=2000.0)
    >>> resp = loop.simulate(QuinticTrajectory.paper(), 2.5)
    >>> round(float(resp.outputs[resp.output_labels.index("theta")][-1]), 3)
    1.047
    """

    def __init__(self, plant, model, slow: SlidingModeController,
                 slow_observer: SlidingModeObserver, compensator, *, voltage_limit=None,
                 sample_rate=10_000.0):
        if not (isinstance(sample_rate, (int, float)) and math.isfinite(sample_rate)
                and sample_rate > 0):
            raise ValueError(f"sample_rate must be a finite number > 0 [Hz], got "
                             f"{sample_rate!r}")
        if not isinstance(compensator, control.StateSpace) or compensator.ninputs != 1 \
                or compensator.noutputs != 1:
            raise ValueError("compensator must be a SISO control.StateSpace (v_ps -> v_pa)")
        if not plant.has_actuator or not plant.has_sensor:
            raise ValueError("the plant needs an actuator and a sensor patch")
        self.plant = plant
        self.model = model
        self.slow = slow
        self.slow_observer = slow_observer
        self.compensator = compensator
        self.sample_rate = float(sample_rate)
        self.dt = 1.0 / self.sample_rate
        self.voltage_limit = plant.params.voltage_limit if voltage_limit is None \
            else float(voltage_limit)
        if not self.voltage_limit > 0:
            raise ValueError(f"voltage_limit must be > 0 [V], got {voltage_limit!r}")
        if compensator.isdtime(strict=True):
            if not math.isclose(compensator.dt, self.dt, rel_tol=1e-12):
                raise ValueError(f"a discrete compensator must have dt = 1 / sample_rate = "
                                 f"{self.dt:g} s, got {compensator.dt!r}")
            self._comp_d = tuple(np.asarray(m, dtype=float) for m in
                                 (compensator.A, compensator.B, compensator.C, compensator.D))
        else:
            ad, bd = _zoh(np.asarray(compensator.A, float), np.asarray(compensator.B, float),
                          self.dt)
            self._comp_d = (ad, bd, np.asarray(compensator.C, float),
                            np.asarray(compensator.D, float))
        self._check_rate()
        self._build()

    def discrete_compensator(self):
        """The compensator as run by the loop (``control.StateSpace``, ``dt`` = sample time)."""
        ad, bd, cd, dd = self._comp_d
        return control.ss(ad, bd, cd, dd, self.dt, inputs=["v_ps_m"], outputs=["v_pa"],
                          name="compensator")

    def _check_rate(self):
        f_plant = float(self.plant.natural_frequencies()[-1])
        comp = self.compensator
        poles = [self.slow_observer.error_poles, self.slow_observer.inner_error_poles]
        if not comp.isdtime(strict=True) and comp.nstates:
            poles.append(np.linalg.eigvals(np.asarray(comp.A, float)))
        f_loop = float(np.max(np.abs(np.concatenate(poles)))) / (2 * math.pi)
        needed = max(2.0 * f_plant, 10.0 * f_loop)
        if self.sample_rate < needed:
            raise ValueError(f"sample_rate {self.sample_rate:g} Hz is too slow: it must be >= "
                             f"{needed:.4g} Hz (twice the plant's highest mode and ten times "
                             "the fastest observer or compensator pole)")

    def _build(self):
        sys = self.plant.linear_system()
        n_p = sys.nstates
        phi_p, gamma_p = _zoh(sys.A, sys.B, self.dt)
        phi_s, gamma_s = self.slow_observer.discretize(self.dt)  # [tau, theta_m, sw_s]
        ad, bd, cd, dd = self._comp_d
        n_c = ad.shape[0]
        n_x = n_p + 2 + n_c
        # X = [x_p, x_s, x_c]; n = [tau, d, v, theta_m, vps_m, sw_s]
        a = np.zeros((n_x, n_x))
        bn = np.zeros((n_x, 6))
        a[:n_p, :n_p] = phi_p
        bn[:n_p, 0] = bn[:n_p, 1] = gamma_p[:, 0]
        bn[:n_p, 2] = gamma_p[:, 1]
        s = slice(n_p, n_p + 2)
        a[s, s] = phi_s
        bn[s, 0], bn[s, 3], bn[s, 5] = gamma_s[:, 0], gamma_s[:, 1], gamma_s[:, 2]
        c = slice(n_p + 2, n_x)
        a[c, c] = ad
        bn[c, 4] = bd[:, 0]
        # signals: theta, v_ps, theta_hat, theta_dot_hat, C_d x_c, tip
        c_sig = np.zeros((6, n_x))
        c_sig[0, :n_p] = sys.C[sys.output_labels.index("theta")]
        c_sig[1, :n_p] = sys.C[sys.output_labels.index("v_ps")]
        c_sig[2, n_p] = c_sig[3, n_p + 1] = 1.0
        c_sig[4, c] = cd[0]
        c_sig[5, :n_p] = sys.C[sys.output_labels.index("tip")]
        self._a, self._bn, self._c_sig = a, bn, c_sig
        self._dd = float(dd[0, 0])
        self._step = np.vstack([np.hstack([a, bn]), np.hstack([c_sig @ a, c_sig @ bn])])
        self._n_x, self._n_p, self._n_c = n_x, n_p, n_c
        self._plant_sys = sys

    @property
    def output_labels(self):
        """Names of the simulation outputs."""
        return ["theta", "theta_d", "theta_dot", "theta_dot_d", "theta_hat", "theta_dot_hat",
                "theta_m", "tip", "v_ps", "v_ps_m", "tau", "v_pa", "sigma", "disturbance"]

    def simulate(self, trajectory: QuinticTrajectory, t_end=None, *, disturbances=None,
                 initial_state=None, divergence_angle=100.0):
        """Simulate the maneuver (same conventions as :meth:`CompositeLoop.simulate`).

        Returns
        -------
        control.TimeResponseData
            Outputs :attr:`output_labels`, plant states.

        Raises
        ------
        SimulationDivergedError
            If |theta| exceeds ``divergence_angle``, |tip| the beam length, or a value
            is not finite.
        """
        run = _run_setup(self, trajectory, t_end, disturbances, initial_state, n_scalars=6)
        t, dist, n_steps, hist = run.t, run.disturbances, run.n_steps, run.history
        theta_d, theta_d_dot, theta_d_ddot = run.reference
        noise, torque_dist = run.noise, run.torque
        n_x, n_p = self._n_x, self._n_p
        x0 = hist[0, :n_x]
        sigma_hist = np.empty(n_steps + 1)
        slow = self.slow
        lam, k_sw, alpha, m_hat = slow.slope, slow.switching_gain, slow.boundary_layer, \
            slow.inertia
        tau_max = min(slow.torque_limit, self.plant.params.torque_limit)
        v_max = self.voltage_limit
        delta_s = self.slow_observer.boundary
        res = dist.encoder_resolution
        dd = self._dd
        top, bottom = self._step[:n_x], self._step[n_x:]
        td, tdd, tddd = theta_d.tolist(), theta_d_dot.tolist(), theta_d_ddot.tolist()
        noise_l, dist_l = noise.tolist(), torque_dist.tolist()
        th, vps, th_hat, om_hat, cx, tip = (self._c_sig @ x0).tolist()
        tip_limit = self.plant.params.beam.length
        # Inlined like CompositeLoop.simulate's step (a call per step would cost more
        # than the step): a change to the slow law or the observer must go in both.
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
            v = cx + dd * vps_m
            v = v_max if v > v_max else (-v_max if v < -v_max else v)
            sw_s = (theta_m - th_hat) / delta_s
            sw_s = 1.0 if sw_s > 1.0 else (-1.0 if sw_s < -1.0 else sw_s)
            row = hist[k]
            row[n_x:] = (tau, dist_l[k], v, theta_m, vps_m, sw_s)
            sigma_hist[k] = sigma
            if k == n_steps:
                break
            np.dot(top, row, out=hist[k + 1, :n_x])
            th, vps, th_hat, om_hat, cx, tip = (bottom @ row).tolist()
            if not (-divergence_angle < th < divergence_angle and -tip_limit < tip < tip_limit):
                raise SimulationDivergedError(
                    f"simulation diverged at t = {t[k + 1]:.6g} s (hub angle {th:.4g} rad, "
                    f"tip {tip:.4g} m): the compensator destabilises this plant; lower its "
                    "gain or retune it", time=float(t[k + 1]), state=hist[k + 1, :n_p].copy())
        x_p = hist[:, :n_p]
        sys = self._plant_sys
        y = sys.C @ x_p.T
        tau_h, d_h, v_h = hist[:, n_x], hist[:, n_x + 1], hist[:, n_x + 2]
        n_q = self.plant.n_modes
        outputs = np.vstack([
            y[sys.output_labels.index("theta")], theta_d, x_p[:, 1 + n_q], theta_d_dot,
            hist[:, n_p], hist[:, n_p + 1], hist[:, n_x + 3], y[sys.output_labels.index("tip")],
            y[sys.output_labels.index("v_ps")], hist[:, n_x + 4], tau_h, v_h, sigma_hist, d_h,
        ])
        return control.TimeResponseData(
            t, outputs, x_p.T, np.vstack([tau_h + d_h, v_h]), output_labels=self.output_labels,
            state_labels=sys.state_labels, input_labels=["tau_plant", "v_pa"],
            sysname="compensator_loop", plot_inputs=False, title="compensator loop")

    # ------------------------------------------------------------- linearisation
    def linearized_system(self, *, name="compensator_loop_lin"):
        """The sampled loop linearised inside the boundary layers (no saturation active).

        Returns
        -------
        control.StateSpace
            Discrete time; inputs ``theta_d, theta_d_dot, theta_d_ddot, d, n_v``;
            outputs ``theta, tip, v_ps, tau, v_pa``.
        """
        n_x = self._n_x
        theta, v_ps, theta_hat, theta_dot_hat, cx, tip = self._c_sig
        slow = self.slow
        lam, m_hat = slow.slope, slow.inertia
        gain = slow.switching_gain / slow.boundary_layer
        n = np.zeros((6, n_x))
        r = np.zeros((6, 5))
        n[0] = -m_hat * lam * theta_dot_hat - gain * (lam * theta + theta_dot_hat)
        r[0] = [gain * lam, m_hat * lam + gain, m_hat, 0.0, 0.0]
        r[1, 3] = 1.0
        n[2] = cx + self._dd * v_ps
        r[2, 4] = self._dd
        n[3] = theta
        n[4] = v_ps
        r[4, 4] = 1.0
        n[5] = (theta - theta_hat) / self.slow_observer.boundary
        c = np.vstack([theta, tip, v_ps, n[0], n[2]])
        d = np.vstack([np.zeros((3, 5)), r[0], r[2]])
        return control.ss(self._a + self._bn @ n, self._bn @ r, c, d, self.dt, name=name,
                          inputs=["theta_d", "theta_d_dot", "theta_d_ddot", "d", "n_v"],
                          outputs=["theta", "tip", "v_ps", "tau", "v_pa"])

    def linearized_poles(self):
        """Continuous-time equivalents ``log(z) / dt`` of the linearised poles [1/s]."""
        z = np.linalg.eigvals(self.linearized_system().A).astype(complex)
        poles = np.log(z) / self.dt
        return poles[np.argsort(np.abs(poles))]

    # --------------------------------------------------------- python-control form
    def interconnect(self, *, name="compensator_loop"):
        """The same sampled loop as a python-control interconnection.

        External inputs ``theta_d, theta_d_dot, theta_d_ddot, d, n_v``; outputs
        ``theta, tip, v_ps, tau, v_pa, sigma``. For :func:`control.input_output_response`.
        """
        dt = self.dt
        sys = self._plant_sys
        phi, gamma = _zoh(sys.A, sys.B, dt)
        plant = control.ss(phi, gamma, sys.C, np.zeros((sys.noutputs, 2)), dt,
                           inputs=["tau_plant", "v_pa"], outputs=sys.output_labels,
                           states=sys.state_labels, name="plant")
        meas = control.ss([], [], [], [[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]], dt,
                          inputs=["theta", "v_ps", "n_v"], outputs=["theta_m", "v_ps_m"],
                          name="measurement")
        slow = self.slow
        tau_max = min(slow.torque_limit, self.plant.params.torque_limit)

        def law(t, x, u, params):
            e = u[0] - u[2]
            e_dot = u[1] - u[3]
            tau = float(np.clip(slow.torque(e, e_dot, u[4]), -tau_max, tau_max))
            return np.array([tau, slow.sigma(e, e_dot)])

        ctrl = control.nlsys(None, law, inputs=["theta_m", "theta_dot_hat", "theta_d",
                                                "theta_d_dot", "theta_d_ddot"],
                             outputs=["tau", "sigma"], dt=dt, name="slow_law")
        v_max = self.voltage_limit
        sat = control.nlsys(None, lambda t, x, u, p: np.clip(u, -v_max, v_max),
                            inputs=["v_raw"], outputs=["v_pa"], dt=dt, name="saturation")
        comp = self.discrete_compensator()
        comp = control.ss(comp.A, comp.B, comp.C, comp.D, dt, inputs=["v_ps_m"],
                          outputs=["v_raw"], name="compensator")
        tau_sum = control.summing_junction(["tau", "d"], "tau_plant", dt=dt, name="tau_sum")
        blocks = [plant, meas, ctrl, sat, comp, tau_sum,
                  self.slow_observer.io_system(dt=dt, name="slow_observer")]
        inplist = ["theta_d", "theta_d_dot", "theta_d_ddot", "d", "n_v"]
        outlist = ["theta", "tip", "v_ps", "tau", "v_pa", "sigma"]
        return control.interconnect(blocks, name=name, inplist=inplist, outlist=outlist,
                                    inputs=inplist, outputs=outlist, check_unused=False)
