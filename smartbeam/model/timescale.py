"""Two-time-scale (singular perturbation) split of the arm, paper eqs. (8)-(10).

With ``H = M^-1`` and the fast variable ``z = K_qq q = k_m Kbar q`` (eq. 8,
``eps^2 = 1/k_m``), letting eps -> 0 leaves

* the **slow** subsystem (eq. 9, corrected): a rigid body
  ``theta_s'' = tau_s / M_tt`` (``(H_tt - H_tq H_qq^-1 H_qt)^-1 = M_tt``), with
  the quasi-steady deflection ``z_s = H_qq^-1 H_qt tau_s = -(M_qt / M_tt) tau_s``;
* the **fast** subsystem (eq. 10) in ``z_f = z - z_s``:
  ``eps^2 z_f'' = Kbar (-H_qq z_f - H_qq D K^-1 z_f' + H_qt tau_f - H_qq B_pa v_pa)``
  (D is the modal damping, zero in the paper).

The fast model is returned in real time with states ``z_f`` and
``eps dz_f/dt``, or in the fast time scale ``T = t / eps``.

Truncation correction: the arm's feedthrough ``FlexibleArm.D_residual`` (the
static response of the modes left out) enters the fast output equation,
``v_ps = C_f x_f + D_f [v_pa, tau_f]`` (``model.fast.D``), and the quasi-steady
map, ``tip_s = (tip_vector K^-1 z_s) + D_tip,tau tau_s`` (likewise ``v_ps``).
The state equations do not change.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .. import _validate
from .._lazy import control
from .._pickle import PicklesSystems, StateSpaceData
from ..exceptions import InputTypeError, SeparationWarning, SplitError
from ..trajectory import QuinticTrajectory

__all__ = [
    "SEPARATION_THRESHOLDS",
    "SeparationReport",
    "TwoTimeScaleModel",
    "split",
]

#: Thresholds of the separation verdict. ``ratio``: slow bandwidth over the
#: slowest fast frequency (rad/s over rad/s); ``error``: relative error of the
#: two-time-scale approximation. 'holds' needs both below the first value,
#: 'marginal' both below the second; anything else 'fails'.
SEPARATION_THRESHOLDS = {"ratio": (0.2, 0.5), "error": (0.1, 0.3)}


def verdict_phrase(verdict):
    """The verdict as the predicate of "the split ...": 'holds', 'is marginal', 'fails'."""
    return {"marginal": "is marginal"}.get(verdict, verdict)


@dataclass(frozen=True)
class SeparationReport:
    """Time-scale separation check of a two-time-scale model.

    Attributes
    ----------
    epsilon : float
        Perturbation parameter [s].
    slowest_fast_frequency : float
        Smallest natural frequency of the fast subsystem [rad/s].
    bandwidth : float
        Slow closed-loop bandwidth the check was made for [rad/s].
    ratio : float
        ``bandwidth / slowest_fast_frequency``.
    time_errors : dict
        Relative errors (``max|full - composite| / max|full|``) of theta and tip
        for the quintic maneuver and for a torque step.
    frequency_errors : dict
        Largest relative error, over ``[bandwidth / 100, bandwidth]``, of the
        slow model's tau -> theta and quasi-steady tau -> tip against the full
        model.
    fast_damping : float
        Smallest damping ratio of the fast subsystem (0: undamped boundary layer).
    verdict : {'holds', 'marginal', 'fails'}
        See :data:`SEPARATION_THRESHOLDS`. Judged on the ratio, the theta time
        errors and the band errors; the tip time errors (the residual vibration
        that the quasi-steady model leaves to the fast loop) are reported only.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> report = split(FlexibleArm(ArmParameters.paper(), 3)).separation_report(3.0)
    >>> report.verdict, round(report.ratio, 3)
    ('holds', 0.072)
    """

    epsilon: float
    slowest_fast_frequency: float
    bandwidth: float
    ratio: float
    time_errors: dict
    frequency_errors: dict
    fast_damping: float
    verdict: str

    @property
    def worst_error(self) -> float:
        """Largest of the errors the verdict judges (theta in time, both channels in band)."""
        judged = [v for k, v in self.time_errors.items() if k.endswith("theta")]
        return max(*judged, *self.frequency_errors.values())

    def to_dict(self) -> dict:
        """Plain-data form (JSON serialisable)."""
        return {
            "epsilon": self.epsilon, "slowest_fast_frequency": self.slowest_fast_frequency,
            "bandwidth": self.bandwidth, "ratio": self.ratio,
            "time_errors": dict(self.time_errors),
            "frequency_errors": dict(self.frequency_errors),
            "fast_damping": self.fast_damping, "verdict": self.verdict,
        }

    def __str__(self):
        hz = 1 / (2 * math.pi)
        ratio_ok, ratio_marginal = SEPARATION_THRESHOLDS["ratio"]
        err_ok, err_marginal = SEPARATION_THRESHOLDS["error"]
        lines = [
            "Time-scale separation report",
            f"  epsilon                      {self.epsilon:10.5f} s",
            f"  slowest fast frequency       {self.slowest_fast_frequency:10.3f} rad/s "
            f"({self.slowest_fast_frequency * hz:.3f} Hz)",
            f"  slow bandwidth               {self.bandwidth:10.3f} rad/s "
            f"({self.bandwidth * hz:.3f} Hz)",
            f"  bandwidth / fast frequency   {self.ratio:10.4f}   "
            f"(holds < {ratio_ok}, marginal < {ratio_marginal})",
            f"  fast subsystem damping       {self.fast_damping:10.4f}",
            "  composite vs full model, relative error "
            f"(holds < {err_ok}, marginal < {err_marginal}):",
        ]
        for key, value in {**self.time_errors, **self.frequency_errors}.items():
            note = "   (residual vibration, for the fast loop)" if key.endswith(" tip") \
                and key in self.time_errors else ""
            lines.append(f"    {key:<26s} {value:10.2e}{note}")
        lines.append(f"  verdict: the split {verdict_phrase(self.verdict)}")
        if self.fast_damping == 0:
            lines.append("  note: the boundary layer is undamped; the approximation holds on "
                         "finite horizons only")
        return "\n".join(lines)


class TwoTimeScaleModel(PicklesSystems):
    """Slow (rigid) and fast (flexible) subsystems of a :class:`FlexibleArm`.

    Build it with :func:`split`.

    Attributes
    ----------
    arm : FlexibleArm
        The full model the split was made from.
    epsilon : float
        Perturbation parameter ``1/sqrt(k_m)``. With the default mass-normalised
        modes ``k_m`` is the square of the first hub-locked circular frequency,
        so eps is in seconds (``1/omega_c1``).
    k_m : float
        Smallest diagonal entry of ``K_qq`` (eq. 8).
    slow, fast : control.StateSpace
        The slow (eq. 9) and the fast (eq. 10) subsystem, each built at its first read
        (the properties of the same names).
    slow_inertia : float
        ``M_tt`` [kg m^2], the slow subsystem's inertia.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> model = split(FlexibleArm(ArmParameters.paper(), 3))
    >>> round(model.slow_inertia, 4), model.fast.nstates
    (0.2909, 6)
    >>> round(float(model.quasi_steady(0.44)["tip"]) * 1e3, 2)   # mm at the peak torque
    -2.65
    >>> model.fast.D.round(5)                    # v_ps per V of v_pa and per N m of tau_f
    array([[ 0.00277, -0.00123]])
    """

    def __init__(self, arm):
        self.arm = arm
        self.n_modes = n = arm.n_modes
        mass = np.asarray(arm.M, dtype=float)
        k_qq = np.asarray(arm.K, dtype=float)[1:, 1:]
        d_qq = np.asarray(arm.D, dtype=float)[1:, 1:]
        try:
            scipy.linalg.cholesky(mass)
        except np.linalg.LinAlgError:
            raise SplitError(
                "the mass matrix is not positive definite: the model is not physical"
            ) from None
        try:
            scipy.linalg.cholesky(k_qq)
        except np.linalg.LinAlgError:
            raise SplitError(
                "K_qq is not positive definite: some flexible coordinate has no elastic "
                "restoring force, so no quasi-steady deflection z_s exists and the fast "
                "subsystem is not stable; check the stiffness model"
            ) from None
        self.k_m = float(np.min(np.diag(k_qq)))
        self.epsilon = 1.0 / math.sqrt(self.k_m)
        self.slow_inertia = float(mass[0, 0])

        h = np.linalg.inv(mass)
        self._h_qq = h[1:, 1:]
        self._h_qt = h[1:, 0]
        self._k_qq = k_qq
        self._k_inv = np.linalg.inv(k_qq)
        # Quasi-steady z_s per unit slow torque, H_qq^-1 H_qt (= -M_qt / M_tt).
        self.quasi_steady_gain = np.linalg.solve(self._h_qq, self._h_qt)

        eps = self.epsilon
        k_h = k_qq @ self._h_qq
        a = np.block([
            [np.zeros((n, n)), np.eye(n) / eps],
            [-eps * k_h, -k_h @ d_qq @ self._k_inv],
        ])
        columns, in_names = [], []
        if arm.has_actuator:
            columns.append(np.r_[np.zeros(n), -eps * k_h @ arm.B_pa[:, 0]])
            in_names.append("v_pa")
        columns.append(np.r_[np.zeros(n), eps * k_qq @ self._h_qt])
        in_names.append("tau_f")
        self._fast_a = a
        self._fast_b = np.column_stack(columns)
        self._fast_inputs = in_names
        self._fast_states = [f"z_f{j + 1}" for j in range(n)] + \
                            [f"eps_dz_f{j + 1}" for j in range(n)]

        poles = np.linalg.eigvals(a)
        scale = np.max(np.abs(poles))
        if np.max(poles.real) > 1e-9 * scale:
            raise SplitError(
                "the fast subsystem is unstable (eigenvalue with real part "
                f"{np.max(poles.real):.3g} 1/s), so the quasi-steady assumption z_f -> 0 "
                "does not hold; stabilise the flexible modes (damping or fast feedback) "
                "before splitting"
            )
        self.fast_poles = poles
        wn = np.abs(poles)
        self.fast_frequencies = np.sort(wn[poles.imag >= 0])
        self.slowest_fast_frequency = float(np.min(wn))
        self.fast_damping = float(max(0.0, np.min(-poles.real / wn)))


    # the two systems are built at their first read: a study that only simulates the
    # split's loops on the batched engine reads their matrices (slow_data, fast_data),
    # not python-control's objects
    @functools.cached_property
    def slow(self):
        """Eq. (9) as a ``control.StateSpace``: states ``theta``, ``theta_dot``; input
        ``tau``; outputs ``theta``, ``theta_dot``."""
        return self.slow_data.system()

    @functools.cached_property
    def slow_data(self):
        """:attr:`slow`'s matrices and names without python-control (a
        ``smartbeam._pickle.StateSpaceData``: ``.A``, ``.B``, ``.C``, ``.D``, the labels,
        ``.system()``)."""
        return StateSpaceData.from_parts(
            [[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0 / self.slow_inertia]], np.eye(2),
            np.zeros((2, 1)), name="slow", inputs=["tau"], outputs=["theta", "theta_dot"],
            states=["theta", "theta_dot"],
        )

    @functools.cached_property
    def fast(self):
        """Eq. (10) in real time as a ``control.StateSpace`` (:meth:`fast_model`).

        States ``z_f1..z_fn``, ``eps_dz_f1..eps_dz_fn``; inputs ``v_pa`` (if the arm has
        an actuator) and ``tau_f``; output ``v_ps`` (if the arm has a sensor, else
        ``tip``). ``fast.D`` is the truncation correction of that output
        (:meth:`fast_feedthrough`): ``v_ps = fast.C @ x_f + fast.D @ [v_pa, tau_f]``,
        with ``fast.D = [[D_vps_vpa, D_vps_tau]]`` taken from ``arm.D_residual``; zero
        for an arm built with ``correction='none'``. The same D applies when the fast
        model is run in the unshifted coordinate ``z`` with the whole torque ``tau`` in
        place of ``tau_f`` (as an observer of z does): ``v_ps = C K^-1 z + D [v_pa,
        tau]``, because ``D_vps_tau tau_s`` is the feedthrough part of the quasi-steady
        sensor reading.
        """
        return self.fast_data.system()

    @functools.cached_property
    def fast_data(self):
        """:attr:`fast`'s matrices and names without python-control
        (:meth:`fast_model_data` with its defaults)."""
        return self.fast_model_data()

    # ----------------------------------------------------------------- models
    def fast_output_matrix(self, output):
        """Row C with ``output = C @ x_f`` (x_f = [z_f, eps dz_f/dt]).

        Parameters
        ----------
        output : {'v_ps', 'tip', 'q1', ...}
        """
        n = self.n_modes
        if output == "v_ps":
            if not self.arm.has_sensor:
                raise ValueError("output 'v_ps' needs a sensor patch (params.sensor is None)")
            row = self.arm.C_ps[0] @ self._k_inv
        elif output == "tip":
            row = self.arm.tip_vector @ self._k_inv
        elif output.startswith("q") and output[1:].isdigit() and 1 <= int(output[1:]) <= n:
            row = self._k_inv[int(output[1:]) - 1]
        else:
            raise ValueError(f"output must be 'v_ps', 'tip' or 'q1'..'q{n}', got {output!r}")
        return np.r_[row, np.zeros(n)]

    def fast_feedthrough(self, output):
        """Row D with ``output = C @ x_f + D @ u_f`` (u_f the fast inputs, in the order
        of ``fast.input_labels``: ``[v_pa, tau_f]``, or ``[tau_f]`` without actuator).

        The truncation correction of the arm (``FlexibleArm.D_residual``):
        the static response of the modes left out. Zero for the modal
        coordinates ``'q1'``... and for an arm with ``correction='none'``.

        Parameters
        ----------
        output : {'v_ps', 'tip', 'q1', ...}
        """
        self.fast_output_matrix(output)  # validates the name
        names = {"v_pa": "v_pa", "tau_f": "tau"}
        if output not in ("v_ps", "tip"):
            return np.zeros(len(self._fast_inputs))
        return np.array([self.arm.feedthrough(output, names[i]) for i in self._fast_inputs])

    def fast_model(self, time_scale="real", outputs=None, *, name=None):
        """The fast subsystem (eq. 10) as a state-space model.

        Parameters
        ----------
        time_scale : {'real', 'fast'}, optional
            ``'real'``: derivatives in t [s]; ``'fast'``: in T = t / eps (A and B
            multiplied by eps; eigenvalues are then dimensionless).
        outputs : sequence of str, optional
            Output signals among ``'v_ps'``, ``'tip'``, ``'q1'``...; default
            ``['v_ps']`` (``['tip']`` without a sensor).
        name : str, optional
            System name (default ``'fast'`` or ``'fast_T'``).

        Returns
        -------
        control.StateSpace
            States ``z_f1..n``, ``eps_dz_f1..n``; inputs ``v_pa``, ``tau_f``.
            ``D`` from :meth:`fast_feedthrough` (the same in both time scales:
            the output equation is algebraic).
        """
        return self.fast_model_data(time_scale, outputs, name=name).system()

    def fast_model_data(self, time_scale="real", outputs=None, *, name=None):
        """:meth:`fast_model`'s matrices and names without python-control (a
        ``smartbeam._pickle.StateSpaceData``; its ``.system()`` is the
        ``control.StateSpace``). Same parameters as :meth:`fast_model`."""
        if time_scale not in ("real", "fast"):
            raise ValueError(f"time_scale must be 'real' or 'fast', got {time_scale!r}")
        if outputs is None:
            outputs = ["v_ps"] if self.arm.has_sensor else ["tip"]
        outputs = list(outputs)
        c = np.vstack([self.fast_output_matrix(o) for o in outputs])
        d = np.vstack([self.fast_feedthrough(o) for o in outputs])
        factor = 1.0 if time_scale == "real" else self.epsilon
        return StateSpaceData.from_parts(
            factor * self._fast_a, factor * self._fast_b, c, d,
            name=name or ("fast" if time_scale == "real" else "fast_T"),
            inputs=self._fast_inputs, outputs=outputs, states=self._fast_states,
        )

    # --------------------------------------------------------- reconstruction
    def quasi_steady(self, tau_s):
        """Quasi-steady flexible response to a slow torque (eq. 9).

        Parameters
        ----------
        tau_s : float or array_like
            Slow torque [N m].

        Returns
        -------
        dict
            ``z_s`` (shape (..., n)), ``q_s``, ``tip`` [m] (tip deflection in
            the hub frame) and, with a sensor, ``v_ps`` [V]. ``tip`` and
            ``v_ps`` include the truncation correction ``D_residual * tau_s``
            (with the default static correction they are the exact quasi-static
            deflection and sensor reading of the beam under the rigid-body
            inertial load); ``z_s`` and ``q_s`` are the retained modes' part.
        """
        tau_s = np.asarray(tau_s, dtype=float)
        z_s = tau_s[..., None] * self.quasi_steady_gain
        q_s = z_s @ self._k_inv.T
        out = {"z_s": z_s, "q_s": q_s,
               "tip": q_s @ self.arm.tip_vector + self.arm.feedthrough("tip", "tau") * tau_s}
        if self.arm.has_sensor:
            out["v_ps"] = q_s @ self.arm.C_ps[0] + self.arm.feedthrough("v_ps", "tau") * tau_s
        return out

    def fast_initial_state(self, q0=None, q0_dot=None, tau_s0=0.0):
        """Fast state ``[z_f, eps dz_f/dt]`` at t = 0 from the full initial state."""
        n = self.n_modes
        q0 = np.zeros(n) if q0 is None else np.asarray(q0, dtype=float)
        q0_dot = np.zeros(n) if q0_dot is None else np.asarray(q0_dot, dtype=float)
        z_f = self._k_qq @ q0 - tau_s0 * self.quasi_steady_gain
        return np.r_[z_f, self.epsilon * self._k_qq @ q0_dot]

    def composite(self, theta_s, tau_s, fast_state, *, v_pa=None, tau_f=None):
        """Reconstruct the full model's signals from slow and fast responses.

        Parameters
        ----------
        theta_s : array_like, shape (nt,)
            Slow hub angle [rad].
        tau_s : array_like, shape (nt,)
            Slow torque [N m] (sets the quasi-steady deflection).
        fast_state : array_like, shape (2n, nt)
            Fast states ``[z_f; eps dz_f/dt]``.
        v_pa, tau_f : array_like, shape (nt,), optional
            Actuator voltage [V] and fast torque [N m], for the feedthrough of
            the truncation correction (default 0).

        Returns
        -------
        dict
            ``theta``, ``q`` (n, nt), ``tip`` and, with a sensor, ``v_ps``;
            ``tip`` and ``v_ps`` include the feedthrough ``D_residual`` times
            ``[tau_s + tau_f, v_pa]``.
        """
        n = self.n_modes
        tau_s = np.asarray(tau_s, dtype=float)
        z = self.quasi_steady(tau_s)["z_s"].T + np.asarray(fast_state)[:n]
        q = self._k_inv @ z
        tau = tau_s if tau_f is None else tau_s + np.asarray(tau_f, dtype=float)
        volts = 0.0 if v_pa is None else np.asarray(v_pa, dtype=float)
        arm = self.arm
        out = {"theta": np.asarray(theta_s, dtype=float), "q": q,
               "tip": arm.tip_vector @ q + arm.feedthrough("tip", "tau") * tau
               + arm.feedthrough("tip", "v_pa") * volts}
        if arm.has_sensor:
            out["v_ps"] = arm.C_ps[0] @ q + arm.feedthrough("v_ps", "tau") * tau \
                + arm.feedthrough("v_ps", "v_pa") * volts
        return out

    def composite_response(self, t, tau):
        """Open-loop composite (slow + fast) response to a hub torque from rest.

        The whole torque is slow (``tau_s = tau``, ``tau_f = 0``); the fast
        subsystem starts from ``z_f(0) = -z_s(tau(0))``, which captures a torque
        jump at t = 0. Jumps later than t = 0 are not resolved.

        Parameters
        ----------
        t : array_like
            Increasing time grid [s].
        tau : array_like
            Torque samples [N m] on ``t``.

        Returns
        -------
        dict
            As :meth:`composite`, plus ``t``.
        """
        t = np.asarray(t, dtype=float)
        tau = np.asarray(tau, dtype=float)
        slow = control.forced_response(self.slow, t, tau)
        fast_sys = self.fast_model()
        x0 = self.fast_initial_state(tau_s0=tau[0])
        fast = control.forced_response(fast_sys, t, np.zeros((fast_sys.ninputs, t.size)),
                                       X0=x0, return_x=True)
        out = self.composite(slow.outputs[0], tau, fast.states)
        out["t"] = t
        return out

    # ---------------------------------------------------------------- checks
    def separation_report(self, bandwidth, *, theta_f=math.pi / 3, t_f=2.0, n_points=4001):
        """Check the time-scale separation for a slow loop of the given bandwidth.

        Parameters
        ----------
        bandwidth : float
            Slow closed-loop bandwidth [rad/s], ``0 < bandwidth`` below the
            slowest fast frequency.
        theta_f : float, optional
            Maneuver angle of the quintic test [rad] (default 60 degrees).
        t_f : float, optional
            Maneuver time [s] (default 2).
        n_points : int, optional
            Samples of the time-domain checks.

        Returns
        -------
        SeparationReport

        Raises
        ------
        SplitError
            If ``bandwidth`` is at or above the slowest fast frequency.
        """
        bandwidth = _validate.real("bandwidth", bandwidth, low=0, low_open=True,
                                   unit="[rad/s]")
        t_f = _validate.real("t_f", t_f, low=0, low_open=True, unit="[s]")
        # kept per question (the report is frozen; a design search asks it again for every
        # candidate of one model and bandwidth)
        cache = self.__dict__.setdefault("_separation_reports", {})
        key = (float(bandwidth), float(theta_f), float(t_f), int(n_points))
        if key not in cache:
            cache[key] = self._separation_report(*key)
        return cache[key]

    def _separation_report(self, bandwidth, theta_f, t_f, n_points):
        w_fast = self.slowest_fast_frequency
        if bandwidth >= w_fast:
            raise SplitError(
                f"bandwidth {bandwidth:.4g} rad/s is at or above the slowest fast frequency "
                f"{w_fast:.4g} rad/s: the slow and fast time scales overlap and the split "
                f"does not hold; lower the bandwidth well below it (ratio < "
                f"{SEPARATION_THRESHOLDS['ratio'][0]})"
            )
        full = self.arm.linear_system()
        out_names = full.output_labels
        i_theta, i_tip = out_names.index("theta"), out_names.index("tip")
        t_end = 1.5 * t_f  # include the residual vibration after the maneuver
        t = np.linspace(0.0, t_end, n_points)
        errors = {}
        torque_step = self.slow_inertia * theta_f / t_f**2  # same scale as the maneuver
        maneuver = QuinticTrajectory(0.0, theta_f, t_f)
        for label, tau in (("maneuver", self.slow_inertia * maneuver.acceleration(t)),
                           ("step", np.full_like(t, torque_step))):
            u = np.zeros((full.ninputs, t.size))
            u[0] = tau
            ref = control.forced_response(full, t, u).outputs
            comp = self.composite_response(t, tau)
            for name, idx in (("theta", i_theta), ("tip", i_tip)):
                scale = np.max(np.abs(ref[idx]))
                errors[f"{label} {name}"] = float(np.max(np.abs(ref[idx] - comp[name])) / scale)

        omega = np.geomspace(bandwidth / 100.0, bandwidth, 200)
        resp = full.frequency_response(omega)
        g_theta = resp.complex[i_theta, 0]
        g_tip = resp.complex[i_tip, 0]
        s = 1j * omega
        slow_theta = 1.0 / (self.slow_inertia * s**2)
        slow_tip = self.quasi_steady(1.0)["tip"] * np.ones_like(omega)
        freq_errors = {
            "band tau->theta": float(np.max(np.abs(g_theta - slow_theta) / np.abs(g_theta))),
            "band tau->tip": float(np.max(np.abs(g_tip - slow_tip) / np.abs(g_tip))),
        }
        ratio = bandwidth / w_fast
        # The verdict judges what the slow design relies on: theta in time and both
        # channels in the band. The tip's time error is the residual vibration the
        # quasi-steady model leaves to the fast loop; it is reported, not judged.
        judged = [v for k, v in errors.items() if k.endswith("theta")]
        worst = max(*judged, *freq_errors.values())
        ratios, errs = SEPARATION_THRESHOLDS["ratio"], SEPARATION_THRESHOLDS["error"]
        if ratio < ratios[0] and worst < errs[0]:
            verdict = "holds"
        elif ratio < ratios[1] and worst < errs[1]:
            verdict = "marginal"
        else:
            verdict = "fails"
        return SeparationReport(
            epsilon=self.epsilon, slowest_fast_frequency=w_fast, bandwidth=float(bandwidth),
            ratio=ratio, time_errors=errors, frequency_errors=freq_errors,
            fast_damping=self.fast_damping, verdict=verdict,
        )

    def check_bandwidth(self, bandwidth, *, stacklevel=2):
        """Warn (:class:`SeparationWarning`) or raise if a slow design of this bandwidth
        relies on a split that does not clearly hold.

        Returns the :class:`SeparationReport`.
        """
        report = self.separation_report(bandwidth)
        if report.verdict != "holds":
            warnings.warn(
                f"the two-time-scale split {verdict_phrase(report.verdict)} for a slow "
                f"bandwidth of {bandwidth:.3g} rad/s (ratio to the slowest fast mode "
                f"{report.ratio:.2f}, worst composite error {report.worst_error:.2g}); lower "
                "the bandwidth or validate the design on the full model",
                SeparationWarning, stacklevel=stacklevel + 1,
            )
        return report

    def __repr__(self):
        return (f"TwoTimeScaleModel(n_modes={self.n_modes}, epsilon={self.epsilon:.5f} s, "
                f"slowest fast mode={self.slowest_fast_frequency:.3f} rad/s)")


def split(arm) -> TwoTimeScaleModel:
    """Split a flexible-arm model into slow (rigid) and fast (flexible) subsystems.

    Parameters
    ----------
    arm : FlexibleArm
        The full assumed-modes model.

    Returns
    -------
    TwoTimeScaleModel

    Raises
    ------
    SplitError
        If the fast subsystem is unstable or K_qq is not positive definite, so
        that the quasi-steady assumption cannot hold.

    See Also
    --------
    TwoTimeScaleModel.separation_report : is the split valid for a given bandwidth?

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> model = split(FlexibleArm(ArmParameters.paper(), n_modes=3))
    >>> round(model.epsilon, 4)                      # 1 / omega of the first clamped mode
    0.0387
    >>> model.fast.input_labels, model.fast.output_labels
    (['v_pa', 'tau_f'], ['v_ps'])
    >>> model.slow.poles()
    array([0.+0.j, 0.+0.j])
    """
    missing = [name for name in ("M", "K", "D", "n_modes") if not hasattr(arm, name)]
    if missing:  # the model's matrices are what the split reads (duck-typed)
        raise InputTypeError(f"arm must be a FlexibleArm (smartbeam.FlexibleArm(params, "
                             f"n_modes)), got {type(arm).__name__} (no {missing[0]!r})")
    return TwoTimeScaleModel(arm)
