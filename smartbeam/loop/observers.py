"""Sliding-mode observers of the slow and fast subsystems.

Both have the form (Walcott and Zak's sliding-mode observer, with a boundary
layer)::

    x_hat' = A x_hat + B u + L e + rho sat(e / delta),   e = y - C x_hat,

with ``L`` the linear output-injection gain (designed by LMIs, see
:mod:`smartbeam.design`), ``delta`` the boundary layer in output units and the
switching gains ``rho`` along ``P^-1 C'``, where P solves the Lyapunov
inequality ``(A - L C + alpha I)' P + P (A - L C + alpha I) < 0`` of the linear
error dynamics. With ``V = e' P e`` the switching term then adds
``-2 rho_s (C e) sat(C e / delta) <= 0`` to ``dV/dt``: in continuous time it
can only help, and the error keeps the decay rate alpha the linear design
promised, whatever the switching gain. Inside the boundary layer it is the
extra linear gain ``rho / delta``, whose faster poles
(:attr:`SlidingModeObserver.inner_error_poles`) a sampled implementation must
also resolve. The default scales rho so that, on the output channel, the
switching push at the edge of the boundary layer equals ``eta`` times the
linear one (``C rho = eta |C L| delta``).

* **Slow observer**: rigid model ``theta'' = tau / M_tt``, measured
  ``theta`` (encoder), states ``theta_hat``, ``theta_dot_hat``. The flexible
  coupling ``-(M_tq / M_tt) q''`` and disturbances are its unknown input.
* **Fast observer**: eq. (10) with ``tau_f = tau`` driven by the applied torque
  and voltage, measured ``v_ps``. For the linear arm eq. (10) with the full
  torque is exact in q, so its state is ``z = K_qq q`` itself and
  ``z_f = z - z_s`` follows from the quasi-steady map. Spillover of the plant's
  higher modes into ``v_ps`` is its unknown input.

Two slow observers can be compared (the loop's ``slow_observer`` argument takes
either): :class:`SlidingModeObserver` (:func:`slow_observer`, linear injection plus a
boundary-layer switching term, the default) and :class:`SuperTwistingObserver`
(:func:`super_twisting_observer`, the second-order sliding-mode observer of Davila,
Fridman and Levant, exact in finite time under a bounded unknown acceleration).

**No matched switching channel for the PZT sensor.** A switching term can reject an
unknown input only if that input enters the error dynamics through a channel the output
sees with relative degree one (the matching condition ``rank(C F) = rank(F)`` of
Edwards and Spurgeon for the unknown-input matrix ``F``). The sensor voltage reads the
modal positions only (``v_ps = C_z z``, no velocity term), while every force on the
modes -- the hub torque and the quasi-steady torque, the actuator voltage and the
reaction of the unmodelled modes (control spillover) -- enters the rate rows
``eps dz/dt``: ``C F = 0`` for all of them (:func:`fast_matching_ranks` computes it),
relative degree two. Observation spillover enters the measurement itself (relative
degree zero), not the state. So no observer on this sensor has a switching term acting
on a matched channel; the fast observer's switching term is a boundary-layer output
injection that keeps the linear decay (the module notes above), not an unknown-input
rejector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from .. import _validate
from .._lazy import control
from ..design.super_twisting import certified_super_twisting_gains, super_twisting_gains
from ..gains import super_twisting_injection
from .discretize import zoh

__all__ = [
    "HOLDS",
    "SlidingModeObserver",
    "SuperTwistingObserver",
    "acceleration_bound_of",
    "fast_matching_ranks",
    "fast_observer",
    "slow_observer",
    "super_twisting_observer",
    "switching_direction",
]

#: What a sampled :class:`SlidingModeObserver` holds over a sample (its ``hold``).
HOLDS = ("measurement", "innovation")


@dataclass(frozen=True)
class SlidingModeObserver:
    """Linear model plus linear and switching output injection.

    Parameters
    ----------
    A, B : array_like
        Model matrices (n x n, n x m).
    C : array_like, shape (n,)
        Measured-output row.
    gain : array_like, shape (n,)
        Linear injection L.
    switching : array_like, shape (n,)
        Switching gains rho.
    boundary : float
        Boundary layer delta, in output units, ``> 0``.
    input_labels, state_labels : list of str
        Names of the model inputs and of the estimated states.
    output_label : str
        Name of the measured output.
    D : array_like, shape (m,), optional
        Feedthrough of the model inputs to the measured output (the truncation
        correction of the PZT channel, ``model.fast.D``); the output error is
        ``e = y - C x_hat - D u``. A sampled observer uses the inputs held over the
        previous sample in ``D u`` (what the sensor saw at the sampling instant).
    hold : {'measurement', 'innovation'}, optional
        What a sampled observer holds over each sample (:meth:`discretize`):
        the measurement (default; the linear injection then acts continuously on the
        estimate) or the output error, with the model propagated exactly: an estimate
        that matches a motion the model explains (a hub turning at constant rate) then
        has no output error at the samples. The slow observer uses 'innovation'
        (:func:`slow_observer`).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    gain: np.ndarray
    switching: np.ndarray
    boundary: float
    input_labels: list = field(default_factory=list)
    state_labels: list = field(default_factory=list)
    output_label: str = "y"
    D: np.ndarray | None = None
    hold: str = "measurement"

    def __post_init__(self):
        if self.hold not in HOLDS:
            raise ValueError(f"SlidingModeObserver.hold must be one of {HOLDS}, got "
                             f"{self.hold!r}")
        a = np.atleast_2d(np.asarray(self.A, dtype=float))
        n = a.shape[0]
        b = np.asarray(self.B, dtype=float).reshape(n, -1)
        d = np.zeros(b.shape[1]) if self.D is None else np.asarray(self.D, dtype=float).ravel()
        if d.size != b.shape[1] or not np.all(np.isfinite(d)):
            raise ValueError(f"SlidingModeObserver.D must hold {b.shape[1]} finite numbers (one "
                             f"per model input), got shape {np.shape(self.D)}")
        object.__setattr__(self, "D", d)
        arrays = {"C": self.C, "gain": self.gain, "switching": self.switching}
        for name, value in arrays.items():
            value = np.asarray(value, dtype=float).ravel()
            if value.size != n or not np.all(np.isfinite(value)):
                raise ValueError(f"SlidingModeObserver.{name} must hold {n} finite numbers, "
                                 f"got shape {np.shape(arrays[name])}")
            object.__setattr__(self, name, value)
        if not (math.isfinite(self.boundary) and self.boundary > 0):
            raise ValueError(f"SlidingModeObserver.boundary must be > 0, got {self.boundary!r}")
        object.__setattr__(self, "A", a)
        object.__setattr__(self, "B", b)
        error_poles = np.linalg.eigvals(a - np.outer(self.gain, self.C))
        if np.max(error_poles.real) >= 0:
            raise ValueError(
                "SlidingModeObserver.gain does not stabilise the error dynamics A - L C "
                f"(eigenvalue with real part {np.max(error_poles.real):.3g}); design it with "
                "smartbeam.design_observer_gains"
            )
        if self.C @ self.switching < 0:
            raise ValueError(
                "SlidingModeObserver.switching pushes the estimate away from the measurement "
                f"(C @ switching = {self.C @ self.switching:.3g} < 0); it must satisfy "
                "C @ switching >= 0 (use smartbeam.loop.observers.switching_direction)"
            )
        inner = np.linalg.eigvals(a - np.outer(self.gain + self.switching / self.boundary,
                                               self.C))
        if np.max(inner.real) >= 0:
            raise ValueError(
                "SlidingModeObserver.switching / boundary destabilises the error dynamics inside "
                f"the boundary layer (eigenvalue with real part {np.max(inner.real):.3g}); "
                "lower the switching gain or widen the boundary layer"
            )

    @property
    def n_states(self) -> int:
        """Number of estimated states."""
        return self.A.shape[0]

    @property
    def error_poles(self):
        """Eigenvalues of the linear error dynamics A - L C [1/s] (outside the boundary layer)."""
        return np.linalg.eigvals(self.A - np.outer(self.gain, self.C))

    @property
    def inner_error_poles(self):
        """Eigenvalues inside the boundary layer, A - (L + rho / delta) C [1/s].

        The switching term acts as the extra linear gain rho / delta there; a
        sampled implementation must resolve these poles too.
        """
        return np.linalg.eigvals(
            self.A - np.outer(self.gain + self.switching / self.boundary, self.C))

    def derivative(self, x_hat, u, y):
        """Continuous-time right-hand side."""
        u = np.atleast_1d(u)
        e = y - self.C @ x_hat - self.D @ u
        return (self.A @ x_hat + self.B @ u + self.gain * e
                + self.switching * self.switching_value(e))

    def switching_value(self, error):
        """The switching term's value ``sat(error / boundary)`` for an output error."""
        return np.clip(np.asarray(error) / self.boundary, -1.0, 1.0)

    def discretize(self, dt):
        """Exact zero-order-hold discretisation (:func:`scipy.signal.cont2discrete`).

        The inputs ``[u, y, s]`` (model inputs, measurement less the feedthrough
        ``D u`` of the previous sample's inputs, switching value :meth:`switching_value`)
        are held over each sample; with ``hold='innovation'`` the output error
        ``y - C x_hat`` is held instead of ``y``: ``Phi = e^{A dt} - Gamma_L C`` with
        ``[Gamma_u, Gamma_L, Gamma_rho]`` the hold of ``[B, L, rho]`` through ``e^{A t}``.

        Returns
        -------
        Phi : ndarray, shape (n, n)
        Gamma : ndarray, shape (n, m + 2)
        """
        # kept per sample time: a study's loops share their observers, and each loop
        # discretises them again (keyed by the matrices' values too, should anyone change
        # them in place; copies out: the caller may change what it gets)
        cache = self.__dict__.setdefault("_discretized", {})
        key = (float(dt), self.hold, *(x.tobytes() for x in (self.A, self.B, self.C,
                                                              self.gain, self.switching)))
        if key not in cache:
            b_all = np.column_stack([self.B, self.gain, self.switching])
            if self.hold == "innovation":
                phi, gamma = zoh(self.A, b_all, dt)
                cache[key] = (phi - np.outer(gamma[:, self.B.shape[1]], self.C), gamma)
            else:
                a_error = self.A - np.outer(self.gain, self.C)
                cache[key] = zoh(a_error, b_all, dt)
        phi, gamma = cache[key]
        return phi.copy(), gamma.copy()

    def io_system(self, *, dt=0, name="observer", measured_label=None):
        """The observer as a ``control.NonlinearIOSystem``.

        Parameters
        ----------
        dt : float, optional
            0: continuous time (the equations above); a positive sample time:
            the exact ZOH discretisation of :meth:`discretize`.
        name : str, optional
        measured_label : str, optional
            Name of the measurement input (default ``output_label + '_m'``).

        Returns
        -------
        control.NonlinearIOSystem
            Inputs: the model inputs then the measurement; outputs: the estimates.
        """
        m = self.B.shape[1]
        measured = measured_label or f"{self.output_label}_m"
        n = self.n_states
        held = dt and bool(np.any(self.D != 0))
        if dt:
            phi, gamma = self.discretize(dt)

            def update(t, x, u, params):
                # with a feedthrough the states carry the previous sample's inputs
                x_hat, u_prev = (x[:n], x[n:]) if held else (x, np.zeros(m))
                y = u[m] - self.D @ u_prev
                s = self.switching_value(y - self.C @ x_hat)
                new = phi @ x_hat + gamma @ np.r_[u[:m], y, s]
                return np.r_[new, u[:m]] if held else new
        else:
            def update(t, x, u, params):
                return self.derivative(x, u[:m], u[m])

        states = [f"{s}_hat" for s in self.state_labels]
        if held:
            states += [f"{name}_prev" for name in self.input_labels]
            return control.nlsys(
                update, lambda t, x, u, params: x[:n],
                inputs=[*self.input_labels, measured],
                outputs=[f"{s}_hat" for s in self.state_labels], states=states, dt=dt,
                name=name,
            )
        return control.nlsys(
            update, lambda t, x, u, params: x,
            inputs=[*self.input_labels, measured],
            outputs=[f"{s}_hat" for s in self.state_labels],
            states=[f"{s}_hat" for s in self.state_labels], dt=dt, name=name,
        )


def switching_direction(a, c, gain, *, decay=None):
    """Direction ``P^-1 C'`` along which switching keeps the linear error decay.

    Parameters
    ----------
    a : array_like, shape (n, n)
    c : array_like, shape (n,)
    gain : array_like, shape (n,)
        Linear injection L (A - L C must be Hurwitz).
    decay : float, optional
        Decay rate alpha the Lyapunov matrix certifies (default 0.9 times the
        slowest decay of A - L C).

    Returns
    -------
    ndarray, shape (n,)
        ``P^-1 C'`` scaled so that ``C @ direction = 1``.
    """
    a = np.asarray(a, dtype=float)
    c = np.asarray(c, dtype=float).ravel()
    a_error = a - np.outer(np.asarray(gain, dtype=float).ravel(), c)
    slowest = np.min(-np.linalg.eigvals(a_error).real)
    alpha = 0.9 * slowest if decay is None else decay
    shifted = a_error + alpha * np.eye(a.shape[0])
    p = scipy.linalg.solve_continuous_lyapunov(shifted.T, -np.eye(a.shape[0]))
    direction = np.linalg.solve(p, c)
    return direction / (c @ direction)


def _default_switching(a, c, gain, boundary, eta):
    # |C L|: A - L C can be Hurwitz with C L < 0, and a signed scale would then
    # point the switching away from the measurement
    return eta * boundary * abs(float(np.asarray(c) @ np.asarray(gain))) * \
        switching_direction(a, c, gain)


def slow_observer(model, gain, *, boundary=1e-4, eta=1.0, switching=None,
                  hold="innovation"):
    """Sliding-mode observer of theta_dot from the encoder angle and the torque.

    Parameters
    ----------
    model : TwoTimeScaleModel
        Supplies the slow model (``model.slow``).
    gain : array_like, shape (2,)
        Linear injection [1/s, 1/s^2].
    boundary : float, optional
        Boundary layer [rad] (default 1e-4 rad, a quarter count of a 4096-line
        quadrature encoder: with quantisation simulated, widen it to a few
        counts, or the switching term chatters on the quantisation noise).
    eta : float, optional
        Strength of the switching term relative to the linear injection at the
        edge of the boundary layer (see the module notes); ignored if
        ``switching`` is given.
    switching : array_like, optional
        Explicit switching gains rho [rad/s, rad/s^2].
    hold : {'innovation', 'measurement'}, optional
        What the sampled observer holds over a sample (:class:`SlidingModeObserver`):
        the output error (default: its rigid model propagates a hub turning at
        constant rate exactly, so the output error, and the hub-load estimate made from
        it, carry no sampling artefact) or the measured angle (at 2 kHz on the paper
        maneuver that leaves an output error of about ``theta_dot dt / 2``, above the
        boundary layer).

    Returns
    -------
    SlidingModeObserver

    Notes
    -----
    The time-scale rule for its error poles is checked (and warned about) where its
    gain is designed, :func:`smartbeam.design.design_slow_observer`; building the
    observer from given gains does not warn again.
    """
    gain = np.asarray(gain, dtype=float).ravel()
    slow = model.slow_data
    rho = _default_switching(slow.A, slow.C[0], gain, boundary, eta) \
        if switching is None else switching
    observer = SlidingModeObserver(
        A=slow.A, B=slow.B, C=slow.C[0], gain=gain, switching=rho, boundary=boundary,
        input_labels=["tau"], state_labels=["theta", "theta_dot"], output_label="theta",
        hold=hold,
    )
    return observer


def fast_observer(model, gain, *, boundary=0.05, eta=1.0, switching=None):
    """Sliding-mode observer of z and eps dz/dt from the sensor voltage.

    Parameters
    ----------
    model : TwoTimeScaleModel
        Supplies the fast model (``model.fast``, real time).
    gain : array_like, shape (2n,)
        Linear injection [per V].
    boundary : float, optional
        Boundary layer [V] (default 50 mV, a few times typical sensor noise).
    eta : float, optional
        Strength of the switching term relative to the linear injection at the
        edge of the boundary layer; ignored if ``switching`` is given.
    switching : array_like, optional
        Explicit switching gains.

    Returns
    -------
    SlidingModeObserver
        Model inputs ``v_pa`` (if present) and ``tau``; states ``z1..n``,
        ``eps_dz1..n``.
    """
    fast = model.fast_data
    if "v_ps" not in fast.output_labels:
        raise ValueError("the fast observer needs the sensor voltage: the arm has no sensor")
    gain = np.asarray(gain, dtype=float).ravel()
    rho = _default_switching(fast.A, fast.C[0], gain, boundary, eta) \
        if switching is None else switching
    n = model.n_modes
    inputs = ["v_pa", "tau"] if "v_pa" in fast.input_labels else ["tau"]
    row = fast.find_output("v_ps")
    return SlidingModeObserver(
        A=fast.A, B=fast.B, C=fast.C[row], gain=gain, switching=rho, boundary=boundary,
        input_labels=inputs,
        state_labels=[f"z{j + 1}" for j in range(n)] + [f"eps_dz{j + 1}" for j in range(n)],
        output_label="v_ps", D=np.asarray(fast.D, dtype=float)[row],
    )


@dataclass(frozen=True)
class SuperTwistingObserver:
    """Super-twisting (second-order sliding-mode) observer of the slow subsystem.

    On the rigid model ``theta'' = tau / inertia + f(t)``, with ``f`` the unknown part of
    the hub acceleration (flexible reaction, disturbance, inertia error) and
    ``e = theta_m - theta_hat``::

        theta_hat'     = theta_dot_hat + k1 sqrt(|e|) sign(e)
        theta_dot_hat' = tau / inertia + k2 sign(e)

    (Davila, Fridman and Levant 2005). With ``|f| <= L``, ``k2 > L`` and ``k1`` large
    enough (:func:`super_twisting_gains`) the estimate of ``theta`` *and* of
    ``theta_dot`` becomes exact in finite time: a second-order sliding mode on
    ``e = e' = 0``, where the averaged ``k2 sign(e)`` equals ``f``. A linear observer
    keeps an error proportional to ``f`` instead (``l1 f / l2`` on the rate for a
    constant ``f``).

    Sampled at the loop's rate, the switching values
    (:func:`~smartbeam.gains.super_twisting_injection`) are evaluated at each sample
    and held over it (explicit discretisation; :meth:`discretize`): the sliding mode is
    then real, not ideal, with Levant's accuracy ``|e| = O(L dt^2)`` and
    ``|e'| = O(L dt)``, and the rate estimate chatters by about ``k2 dt`` per sample; on a
    quantised encoder ``sign(e)`` switches on the quantisation noise.

    The observer has no linear error dynamics: :attr:`error_poles` is empty, the loop's
    linearisation, its python-control interconnection, the batched kernel and the
    export refuse it (a linearisation of ``sign(e)`` at ``e = 0`` is an infinite gain: in
    the sliding regime it is not meaningful).

    Parameters
    ----------
    inertia : float
        Model inertia M_tt [kg m^2].
    k1 : float
        Gain on ``sqrt(|e|) sign(e)`` [rad^(1/2)/s], ``> 0``.
    k2 : float
        Gain on ``sign(e)`` [rad/s^2], ``> 0``.
    acceleration_bound : float, optional
        L [rad/s^2] the gains were chosen for (NaN if unknown).
    input_labels, state_labels : tuple of str, optional
        Names of the observer's input (the torque) and states.
    output_label : str, optional
        Name of the measured output (``'theta'``).
    """

    inertia: float
    k1: float
    k2: float
    acceleration_bound: float = math.nan
    input_labels: tuple = ("tau",)
    state_labels: tuple = ("theta", "theta_dot")
    output_label: str = "theta"

    def __post_init__(self):
        for name in ("inertia", "k1", "k2"):
            _validate.real(f"SuperTwistingObserver.{name}", getattr(self, name),
                           low=0, low_open=True)
        bound = self.acceleration_bound
        if math.isfinite(bound) and not self.k2 > bound:
            raise ValueError(f"SuperTwistingObserver.k2 must exceed the acceleration bound "
                             f"L = {bound:g} rad/s^2 (finite-time convergence needs k2 > L), "
                             f"got {self.k2!r}")

    #: The observer's model (``theta'' = tau / inertia``), output row and feedthrough.
    @property
    def A(self):
        """Model matrix ``[[0, 1], [0, 0]]``."""
        return np.array([[0.0, 1.0], [0.0, 0.0]])

    @property
    def B(self):
        """Input matrix ``[[0], [1 / inertia]]``."""
        return np.array([[0.0], [1.0 / self.inertia]])

    @property
    def C(self):
        """Measured-output row ``[1, 0]``."""
        return np.array([1.0, 0.0])

    @property
    def D(self):
        """No feedthrough."""
        return np.zeros(1)

    @property
    def n_states(self) -> int:
        """Number of estimated states (2)."""
        return 2

    @property
    def error_poles(self):
        """Empty: the error dynamics are not linear."""
        return np.zeros(0, dtype=complex)

    inner_error_poles = error_poles

    def switching_values(self, error):
        """``(sqrt(|e|) sign(e), sign(e))``: :func:`~smartbeam.gains.super_twisting_injection`."""
        return super_twisting_injection(error)

    def derivative(self, x_hat, u, y):
        """Continuous-time right-hand side."""
        root, sign = self.switching_values(y - x_hat[0])
        return np.array([x_hat[1] + self.k1 * root,
                         float(np.atleast_1d(u)[0]) / self.inertia + self.k2 * sign])

    def discretize(self, dt):
        """Explicit discretisation: the model exactly (ZOH of the torque), the two switching
        values evaluated at the sample and held over it.

        Returns
        -------
        Phi : ndarray, shape (2, 2)
        Gamma : ndarray, shape (2, 4)
            Columns for ``[tau, theta_m, s1, s2]`` (``s1 = sqrt(|e|) sign(e)``,
            ``s2 = sign(e)``); the ``theta_m`` column is zero (no linear injection).
        """
        b_all = np.column_stack([self.B[:, 0], np.zeros(2), [self.k1, 0.0], [0.0, self.k2]])
        return zoh(self.A, b_all, dt)


def super_twisting_observer(model, acceleration_bound=None, *, sliding_mode=None,
                            gains="levant"):
    """The super-twisting slow observer with Levant's or certified gains for a bound.

    Parameters
    ----------
    model : TwoTimeScaleModel
        Supplies the model inertia (``model.slow_inertia``).
    acceleration_bound : float, optional
        L [rad/s^2]. Default: from the sliding-mode design's own bounds,
        ``L = (D + delta tau_peak) / ((1 - delta) M)`` (disturbance bound ``D``, inertia
        uncertainty ``delta``, peak-torque bound ``tau_peak``): the largest unknown
        acceleration the slow model's uncertainty allows.
    sliding_mode : SlidingModeDesign, optional
        The design those bounds come from (needed without ``acceleration_bound``).
    gains : {'levant', 'certified'} or (float, float), optional
        ``'levant'`` (default): :func:`super_twisting_gains`; ``'certified'``: the gains
        of :func:`smartbeam.design.certified_super_twisting_gains`, for which Moreno and
        Osorio's Lyapunov inequality holds (``k1 = 2.2 sqrt(L)``); or ``(k1, k2)``.

    Returns
    -------
    SuperTwistingObserver
    """
    inertia = float(model.slow_inertia)
    if acceleration_bound is None:
        if sliding_mode is None:
            raise ValueError("super_twisting_observer needs acceleration_bound [rad/s^2] or "
                             "sliding_mode (a designed SlidingModeDesign with its bounds)")
        acceleration_bound = acceleration_bound_of(sliding_mode)
    if isinstance(gains, str) and gains == "levant":
        k1, k2 = super_twisting_gains(acceleration_bound)
    elif isinstance(gains, str) and gains == "certified":
        k1, k2 = certified_super_twisting_gains(acceleration_bound)
    elif not isinstance(gains, str) and np.shape(gains) == (2,):
        k1, k2 = (float(g) for g in gains)
    else:
        raise ValueError(f"gains must be 'levant', 'certified' or a pair (k1, k2), got "
                         f"{gains!r}")
    return SuperTwistingObserver(inertia=inertia, k1=k1, k2=k2,
                                 acceleration_bound=float(acceleration_bound))


def acceleration_bound_of(sliding_mode):
    """``(D + delta tau_peak) / ((1 - delta) M)`` [rad/s^2] of a sliding-mode design.

    Parameters
    ----------
    sliding_mode : SlidingModeDesign
        A designed sliding surface (its ``disturbance_bound``,
        ``inertia_uncertainty``, ``peak_torque_bound`` and ``inertia``).
    """
    d = sliding_mode.disturbance_bound
    delta = sliding_mode.inertia_uncertainty
    peak = sliding_mode.peak_torque_bound
    if not all(math.isfinite(x) for x in (d, delta, peak)) or not 0 <= delta < 1:
        raise ValueError("sliding_mode must carry its design bounds (disturbance_bound, "
                         "inertia_uncertainty in [0, 1), peak_torque_bound): use "
                         "smartbeam.design_sliding_surface, or pass acceleration_bound")
    bound = (d + delta * peak) / ((1.0 - delta) * sliding_mode.inertia)
    if not bound > 0:
        raise ValueError("the sliding-mode design bounds no unknown acceleration "
                         "(disturbance_bound = inertia_uncertainty = 0): pass "
                         "acceleration_bound [rad/s^2]")
    return bound


def fast_matching_ranks(model):
    """Ranks of ``C F`` of the PZT sensor for the unknown inputs of the fast observer.

    The matching condition for a switching term to reject an unknown input ``F w``:
    ``rank(C F) = rank(F)`` (relative degree one from ``w`` to the output). Computed for
    the fast model's own inputs (``tau``, ``v_pa``) and for a generalised force on each
    design mode (``F = [0; I]`` in the rate rows: how the quasi-steady torque mismatch and
    control spillover enter).

    Parameters
    ----------
    model : TwoTimeScaleModel

    Returns
    -------
    dict
        ``{name: (rank(C F), rank(F))}`` for ``'tau'``, ``'v_pa'`` (if present) and
        ``'modal_force'``; ``'C_rate_part'``: the largest ``|C|`` entry on the rate states
        (zero: the sensor reads positions only).
    """
    fast = model.fast_data
    row = fast.find_output("v_ps")
    if row is None:
        raise ValueError("the arm has no sensor: no v_ps output")
    c = np.asarray(fast.C, dtype=float)[[row]]
    b = np.asarray(fast.B, dtype=float)
    n = model.n_modes
    scale = max(1.0, float(np.max(np.abs(c))) * float(np.max(np.abs(b))))

    def ranks(f):
        cf = c @ f
        return (int(np.linalg.matrix_rank(cf, tol=1e-10 * scale)),
                int(np.linalg.matrix_rank(f)))

    out = {name: ranks(b[:, [fast.find_input(name)]]) for name in fast.input_labels}
    out["modal_force"] = ranks(np.vstack([np.zeros((n, n)), np.eye(n)]))
    out["C_rate_part"] = float(np.max(np.abs(c[0, n:])))
    return out
