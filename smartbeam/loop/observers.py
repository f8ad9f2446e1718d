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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg

from .discretize import zoh

__all__ = ["SlidingModeObserver", "fast_observer", "slow_observer", "switching_direction"]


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

    def __post_init__(self):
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
        are held over each sample.

        Returns
        -------
        Phi : ndarray, shape (n, n)
        Gamma : ndarray, shape (n, m + 2)
        """
        a_error = self.A - np.outer(self.gain, self.C)
        b_all = np.column_stack([self.B, self.gain, self.switching])
        return zoh(a_error, b_all, dt)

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


def slow_observer(model, gain, *, boundary=1e-4, eta=1.0, switching=None):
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

    Returns
    -------
    SlidingModeObserver
    """
    gain = np.asarray(gain, dtype=float).ravel()
    slow = model.slow
    rho = _default_switching(slow.A, slow.C[0], gain, boundary, eta) \
        if switching is None else switching
    return SlidingModeObserver(
        A=slow.A, B=slow.B, C=slow.C[0], gain=gain, switching=rho, boundary=boundary,
        input_labels=["tau"], state_labels=["theta", "theta_dot"], output_label="theta",
    )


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
    fast = model.fast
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
