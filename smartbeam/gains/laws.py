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
affine coefficients of :meth:`SlidingModeDesign.linear_coefficients` and
:meth:`FastFeedbackDesign.affine_coefficients`, evaluated from the laws themselves) and the
exported controller's reference step. The single-run step loop and the batched kernel
inline the same arithmetic for speed; tests check them equal to these methods.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from .._compat import deprecated_alias
from .._lazy import control
from .._validate import check_positive as _check_positive
from .._validate import real
from ..exceptions import FileFormatError
from .documents import ResultFields, encode_result

__all__ = [
    "CompositeController",
    "FastFeedbackDesign",
    "LoadCompensationDesign",
    "SlidingModeDesign",
    "affine_coefficients",
    "sat",
    "super_twisting_injection",
]


def sat(x):
    """Unit saturation, the continuous boundary layer of eq. (13).

    Parameters
    ----------
    x : float or array_like
        Argument (``sigma / alpha`` for the sliding-mode law).
    """
    return np.clip(x, -1.0, 1.0)


def super_twisting_injection(error):
    """The two switching values of the super-twisting observer for an output error.

    ``(sqrt(|e|) sign(e), sign(e))`` with ``sign(0) = 0``: the first drives the estimate
    of the measured state (gain ``k1``), the second the estimate of its rate (gain
    ``k2``); see :class:`~smartbeam.loop.SuperTwistingObserver`. Vectorised.

    Parameters
    ----------
    error : float or array_like
        Output error ``y - C x_hat`` [output units].

    Returns
    -------
    root, sign : ndarray
        ``sqrt(|e|) sign(e)`` [sqrt(output units)] and ``sign(e)``.

    Examples
    --------
    >>> root, sign = super_twisting_injection([-4.0, 0.0, 0.25])
    >>> root.tolist(), sign.tolist()
    ([-2.0, 0.0, 0.5], [-1.0, 0.0, 1.0])
    """
    e = np.asarray(error, dtype=float)
    sign = np.sign(e)
    return np.sqrt(np.abs(e)) * sign, sign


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


_NAN = math.nan


@dataclass(frozen=True)
class SlidingModeDesign:
    """Sliding-mode tracking law of the slow (rigid) subsystem, with its design report.

    ``sigma = slope e + e_dot`` (e = theta - theta_d) and
    ``tau = inertia (theta_d'' - slope e_dot) - switching_gain sat(sigma / boundary_layer)``,
    saturated at ``torque_limit``. :func:`smartbeam.design_sliding_surface` returns this
    object with every field filled; built by hand, the design-report fields are NaN.
    (``SlidingModeController`` is a deprecated alias of this class.)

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
    reaching_rate : float, optional
        eta [rad/s^2]: ``sigma dsigma/dt <= -eta |sigma|`` outside the layer.
    disturbance_bound : float, optional
        D [N m] the switching gain covers.
    inertia_uncertainty : float, optional
        delta: the true inertia is in ``[(1 - delta), (1 + delta)] * inertia``.
    max_reference_acceleration : float, optional
        A = max |theta_d''| [rad/s^2] for which the gain holds.
    max_error_rate : float, optional
        E = max |e_dot| [rad/s] for which the gain holds.
    boundary_layer_pole : float, optional
        Largest pole of the linear loop inside the layer,
        ``k / ((1 - delta) inertia alpha)`` [rad/s].
    peak_torque_bound : float, optional
        ``inertia * (A + lambda E) + k`` [N m].
    separation_ratio, separation_threshold : float, optional
        slope / slowest fast frequency, and the ratio above which the split is doubtful.
    slowest_fast_frequency : float, optional
        [rad/s].
    separation_verdict : str, optional
        Verdict of the model's separation report for ``slope`` ('holds', 'marginal',
        'fails'; 'unknown' when built by hand).

    Examples
    --------
    >>> smc = SlidingModeDesign(slope=5.0, switching_gain=1.0,
    ...                             boundary_layer=0.5, inertia=0.29)
    >>> float(smc.torque(e=0.0, e_dot=0.0, accel_d=1.0))   # pure feedforward
    0.29
    >>> smc.tracking_error_bound                             # alpha / lambda [rad]
    0.1
    """

    slope: float
    switching_gain: float
    boundary_layer: float
    inertia: float
    torque_limit: float = math.inf
    reaching_rate: float = _NAN
    disturbance_bound: float = _NAN
    inertia_uncertainty: float = _NAN
    max_reference_acceleration: float = _NAN
    max_error_rate: float = _NAN
    boundary_layer_pole: float = _NAN
    peak_torque_bound: float = _NAN
    separation_ratio: float = _NAN
    separation_threshold: float = _NAN
    slowest_fast_frequency: float = _NAN
    separation_verdict: str = "unknown"

    def __post_init__(self):
        _check_positive("SlidingModeDesign", "slope", self.slope)
        _check_positive("SlidingModeDesign", "switching_gain", self.switching_gain,
                        allow_zero=True)
        _check_positive("SlidingModeDesign", "boundary_layer", self.boundary_layer)
        _check_positive("SlidingModeDesign", "inertia", self.inertia)
        real("SlidingModeDesign.torque_limit", self.torque_limit, low=0, low_open=True,
             allow_inf=True)

    @property
    def tracking_error_bound(self) -> float:
        """``boundary_layer / slope`` [rad]: ultimate bound of |e| inside the layer."""
        return self.boundary_layer / self.slope

    def sigma(self, e, e_dot):
        """Sliding variable sigma = lambda e + e_dot [rad/s] (vectorised: arrays in,
        arrays out; the signal ``sigma`` of the loops)."""
        return self.slope * e + e_dot

    def sliding_variable(self, e, e_dot):
        """Deprecated name of :meth:`sigma`."""
        warnings.warn("SlidingModeDesign.sliding_variable is deprecated, use "
                      "SlidingModeDesign.sigma", FutureWarning, stacklevel=2)
        return self.sigma(np.asarray(e), np.asarray(e_dot))

    def torque(self, e, e_dot, accel_d):
        """Hub torque [N m] (saturated at ``torque_limit``; vectorised)."""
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
        if math.isfinite(self.torque_limit):
            step = min(step, 1e-6 * self.torque_limit / max(self.inertia, 1.0))
        c, _ = affine_coefficients(self.torque, 3, step=step)
        return tuple(float(x) for x in c)

    def to_dict(self):
        """JSON-ready dict (``type`` 'SlidingModeDesign'; :mod:`smartbeam._json` conventions)."""
        return encode_result("SlidingModeDesign", dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data, *, source="data"):
        """Inverse of :meth:`to_dict` (also reads the version-1 layout).

        Raises
        ------
        smartbeam.FileFormatError
            If ``data`` is not a SlidingModeDesign dict or lacks a field (named);
            ``source`` names the data in the message.
        """
        f = ResultFields(data, "SlidingModeDesign", source)
        values = {}
        for field_ in dataclasses.fields(cls):
            if field_.name == "separation_verdict":
                values[field_.name] = str(f.value(field_.name, "holds"))
            elif field_.name == "torque_limit":  # version 1 did not record it
                values[field_.name] = f.number(field_.name, math.inf)
            else:
                values[field_.name] = f.number(field_.name)
        return cls(**values)


@dataclass(frozen=True, eq=False)
class FastFeedbackDesign:
    """PD law of the fast subsystem on the PZT, ``v_pa = -(K_p z_f + K_d eps dz_f/dt)``, with
    its design report.

    ``z_f = z - z_s`` with the quasi-steady deflection ``z_s = quasi_steady_gain tau``.
    :func:`smartbeam.design_fast_feedback` returns this object with its certificate; built
    by hand, the report fields are empty. (``FastFeedback`` is a deprecated alias of this
    class.)

    Parameters
    ----------
    gain : array_like, shape (1, 2n) or (2n,)
        ``[K_p, K_d]`` acting on the fast state ``[z_f, eps dz_f/dt]`` [V per unit];
        stored as shape (1, 2n), python-control's convention for a gain.
    quasi_steady_gain : array_like, shape (n,), optional
        ``z_s`` per unit slow torque (``TwoTimeScaleModel.quasi_steady_gain``); needed to
        run the law.
    voltage_limit : float, optional
        Saturation of the actuator voltage [V].
    closed_loop_poles : ndarray of complex, optional
        Eigenvalues of ``A - B gain`` of the design model (real time) [rad/s].
    achieved : dict, optional
        Computed with numpy from the closed loop: ``decay_rate`` [1/s], ``min_damping``,
        ``max_frequency`` [rad/s], ``gain_norm`` and, with an initial set,
        ``peak_voltage_bound`` [V] (the bound on |v_pa(t)| for the design model under
        this state feedback, unforced, from the initial set) and ``initial_voltage_max``.
    requirements : dict, optional
        The specification and the objective.
    X : ndarray, optional
        Certificate: the invariant ellipsoid ``{x : x' X^-1 x <= 1}`` contains the
        initial set, and ``A_K X + X A_K' + 2 decay_rate X < 0``.
    Y : ndarray, optional
        ``Y = -gain @ X``.
    solver_report : dict, optional
    state_labels : tuple of str, optional
    initial_set : ndarray or None, optional
        Vertices (columns) of the initial set used for the voltage limit.

    Examples
    --------
    >>> law = FastFeedbackDesign([1.0, 2.0], quasi_steady_gain=[0.5], voltage_limit=10.0)
    >>> law.gain.shape, float(law.voltage([3.0], [0.0], 2.0))   # z_f = 3 - 0.5 * 2 = 2
    ((1, 2), -2.0)
    """

    gain: np.ndarray
    quasi_steady_gain: np.ndarray | None = None
    voltage_limit: float = math.inf
    closed_loop_poles: np.ndarray | None = None
    achieved: dict = field(default_factory=dict)
    requirements: dict = field(default_factory=dict)
    X: np.ndarray | None = None
    Y: np.ndarray | None = None
    solver_report: dict = field(default_factory=dict)
    state_labels: tuple = ()
    initial_set: np.ndarray | None = None

    def __post_init__(self):
        gain = np.asarray(self.gain, dtype=float)
        if gain.ndim > 2 or (gain.ndim == 2 and gain.shape[0] != 1):
            raise ValueError(f"FastFeedbackDesign.gain must have shape (1, 2n) or (2n,), got "
                             f"{gain.shape}")
        gain = gain.reshape(1, -1)
        if self.quasi_steady_gain is None and (gain.size % 2 or not np.all(np.isfinite(gain))):
            raise ValueError(f"FastFeedbackDesign.gain must hold 2n finite numbers, got shape "
                             f"{np.shape(self.gain)}")
        if self.quasi_steady_gain is not None:
            qsg = np.asarray(self.quasi_steady_gain, dtype=float).ravel()
            if gain.size != 2 * qsg.size or not np.all(np.isfinite(gain)) \
                    or not np.all(np.isfinite(qsg)):
                raise ValueError(
                    f"FastFeedbackDesign.gain must hold 2n = {2 * qsg.size} finite numbers "
                    f"(n = len(quasi_steady_gain)), got shape {np.shape(self.gain)}")
            object.__setattr__(self, "quasi_steady_gain", qsg)
        if not self.voltage_limit > 0:
            raise ValueError(f"FastFeedbackDesign.voltage_limit must be > 0, got "
                             f"{self.voltage_limit!r}")
        object.__setattr__(self, "gain", gain)

    @property
    def n_modes(self) -> int:
        """Number of fast modes the law acts on."""
        return self.gain.shape[1] // 2

    @property
    def K_p(self):
        """Gain on z_f [V per unit z_f], shape (1, n)."""
        return self.gain[:, : self.n_modes]

    @property
    def K_d(self):
        """Gain on eps dz_f/dt [V per unit], shape (1, n)."""
        return self.gain[:, self.n_modes:]

    @property
    def P(self):
        """Lyapunov matrix ``X^-1`` of the invariant ellipsoid ``x' P x <= 1``."""
        return np.linalg.inv(self.X)

    def closed_loop(self, model):
        """The fast loop of ``model`` closed by this gain, as a ``control.StateSpace``
        (input ``tau_f``; outputs those of ``model.fast`` and ``v_pa``).

        Parameters
        ----------
        model : TwoTimeScaleModel
            The model the gain was designed for.
        """
        fast = model.fast
        b_v = np.asarray(fast.B, dtype=float)[:, [fast.find_input("v_pa")]]
        a = np.asarray(fast.A) - b_v @ self.gain
        idx = fast.find_input("tau_f")
        b = np.asarray(fast.B)[:, [idx]] if idx is not None else np.zeros((a.shape[0], 1))
        c = np.vstack([np.asarray(fast.C), -self.gain])
        return control.ss(a, b, c, np.zeros((c.shape[0], 1)), inputs=["tau_f"],
                          outputs=[*fast.output_labels, "v_pa"],
                          states=list(fast.state_labels), name="fast_closed_loop")

    def _require_quasi_steady(self):
        if self.quasi_steady_gain is None:
            raise ValueError("FastFeedbackDesign.quasi_steady_gain is not set: use "
                             "dataclasses.replace(law, quasi_steady_gain="
                             "model.quasi_steady_gain) to run the law")

    def raw_voltage(self, z, eps_dz, tau_s):
        """The PD law before the voltage limit [V]: ``-(K_p z_f + K_d eps dz/dt)`` with
        ``z_f = z - z_s(tau_s)``."""
        self._require_quasi_steady()
        z_f = np.asarray(z) - np.multiply.outer(np.asarray(tau_s), self.quasi_steady_gain)
        return -(z_f @ self.K_p[0] + np.asarray(eps_dz) @ self.K_d[0])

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

    def to_dict(self):
        """JSON-ready dict (``type`` 'FastFeedbackDesign'; :mod:`smartbeam._json`)."""
        return encode_result("FastFeedbackDesign", {
            "gain": self.gain, "quasi_steady_gain": self.quasi_steady_gain,
            "voltage_limit": self.voltage_limit, "closed_loop_poles": self.closed_loop_poles,
            "achieved": self.achieved, "requirements": self.requirements,
            "X": self.X, "Y": self.Y, "solver_report": self.solver_report,
            "state_labels": list(self.state_labels), "initial_set": self.initial_set,
        })

    @classmethod
    def from_dict(cls, data, *, source="data"):
        """Inverse of :meth:`to_dict` (also reads the version-1 layout, which did not
        record ``quasi_steady_gain`` and ``voltage_limit``).

        Raises
        ------
        smartbeam.FileFormatError
            If ``data`` is not a FastFeedbackDesign dict or lacks a field (named).
        """
        f = ResultFields(data, "FastFeedbackDesign", source)
        return cls(
            gain=f.array("gain"), quasi_steady_gain=f.array("quasi_steady_gain", optional=True),
            voltage_limit=f.number("voltage_limit", math.inf),
            closed_loop_poles=f.array("closed_loop_poles"),
            achieved=f.mapping("achieved"), requirements=f.mapping("requirements"),
            X=f.array("X"), Y=f.array("Y"), solver_report=f.mapping("solver_report"),
            state_labels=f.labels("state_labels"),
            initial_set=f.array("initial_set", optional=True),
        )


@dataclass(frozen=True)
class LoadCompensationDesign:
    """The filter through which the slow law reads the hub-load estimate.

    The slow observer's innovation times the inertia estimates ``w``, the hub torque
    other than the commanded one; its first-order low-pass at the sliding slope
    ``lambda`` is the estimate ``w_hat`` the quasi-steady deflection follows. The slow
    law reads ``w_hat`` through ``order - 1`` further first-order stages, stage ``j`` at
    ``b_j = bandwidth * STAGE_RATIO**j`` (distinct corners: a chain of equal ones is a
    defective eigenvalue of the loop, which no eigenvalue solver reports to better than a
    few digits), so that the compensation's filter from the innovation to the torque is
    ``Q(s) = lambda / (s + lambda) * prod_j b_j / (s + b_j)`` (unit DC gain: a constant
    load is cancelled exactly). The order keeps the first
    flexible mode's reaction torque, which the rigid observer model reads as a load,
    out of the torque: :func:`smartbeam.design.design_load_compensation` picks it from
    the arm.

    Parameters
    ----------
    bandwidth : float
        Corner frequency of the further stages [rad/s].
    order : int
        Stages from the innovation to the law (1: the law reads ``w_hat`` itself).
    first_flexible_frequency : float, optional
        omega_1 [rad/s] the order was chosen for (design report; NaN by hand).
    attenuation : float, optional
        ``|Q(j omega_1)|`` with the sliding slope the design was made for (design
        report; NaN by hand).

    Examples
    --------
    >>> comp = LoadCompensationDesign(bandwidth=6.0, order=2)
    >>> comp.stage_bandwidths()                                # b_1 = 1.3 * 6
    array([7.8])
    >>> round(float(comp.filter_gain(41.9, slope=6.0)), 4)   # |Q(j 41.9)|
    0.0259
    """

    bandwidth: float
    order: int = 2
    first_flexible_frequency: float = _NAN
    attenuation: float = _NAN

    #: Ratio of consecutive stages' corners.
    STAGE_RATIO = 1.3

    def __post_init__(self):
        _check_positive("LoadCompensationDesign", "bandwidth", self.bandwidth)
        if isinstance(self.order, bool) or not isinstance(self.order, (int, np.integer)) \
                or not 1 <= int(self.order) <= 8:
            raise ValueError(f"LoadCompensationDesign.order must be an integer in [1, 8], got "
                             f"{self.order!r}")
        object.__setattr__(self, "order", int(self.order))

    def stage_bandwidths(self):
        """The corners ``b_j`` [rad/s] of the further stages, ``j = 1 .. order - 1``."""
        return self.bandwidth * self.STAGE_RATIO ** np.arange(1, self.order)

    def filter_gain(self, omega, *, slope):
        """``|Q(j omega)|`` of the whole filter.

        Parameters
        ----------
        omega : float or array_like
            Frequency [rad/s] (vectorised).
        slope : float
            The sliding slope ``lambda`` [rad/s]: the corner of the estimate's own stage.

        Returns
        -------
        float or numpy.ndarray
            ``|lambda / (j omega + lambda)| prod_j |b_j / (j omega + b_j)|``, the shape of
            ``omega``.
        """
        omega = np.asarray(omega, dtype=float)
        gain = 1.0 / np.sqrt(1.0 + (omega / slope) ** 2)
        for b in self.stage_bandwidths():
            gain = gain / np.sqrt(1.0 + (omega / b) ** 2)
        return gain

    def to_dict(self):
        """JSON-ready dict (``type`` 'LoadCompensationDesign')."""
        return encode_result("LoadCompensationDesign", dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data, *, source="data"):
        """Inverse of :meth:`to_dict`.

        Parameters
        ----------
        data : dict
            The dict of :meth:`to_dict` (``type`` 'LoadCompensationDesign').
        source : str, optional
            Where ``data`` came from, for the error messages (default ``'data'``).

        Returns
        -------
        LoadCompensationDesign

        Raises
        ------
        smartbeam.FileFormatError
            If ``data`` is not a LoadCompensationDesign dict or a field is missing or bad.
        """
        f = ResultFields(data, "LoadCompensationDesign", source)
        order = f.number("order")
        if order != int(order):
            raise FileFormatError(f"{source}: LoadCompensationDesign.order is not an integer "
                                  f"({order!r})")
        return cls(bandwidth=f.number("bandwidth"), order=int(order),
                   first_flexible_frequency=f.number("first_flexible_frequency", _NAN),
                   attenuation=f.number("attenuation", _NAN))


@dataclass(frozen=True)
class CompositeController:
    """Slow sliding-mode torque plus (optionally) the fast PZT feedback.

    Parameters
    ----------
    slow : SlidingModeDesign
    fast : FastFeedbackDesign or None
        None for the motor-only case (PZT off, ``v_pa = 0``).
    """

    slow: SlidingModeDesign
    fast: FastFeedbackDesign | None = None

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


#: Old names of the law classes (deprecated aliases, kept for one release).
DEPRECATED_NAMES = {"FastFeedback": "FastFeedbackDesign",
                    "SlidingModeController": "SlidingModeDesign"}


def __getattr__(name):
    return deprecated_alias(__name__, name, DEPRECATED_NAMES, globals())
