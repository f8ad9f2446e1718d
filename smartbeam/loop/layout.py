"""The layout of one sample of every loop: the state and scalar order
(:class:`StepLayout`), the fast channel's block (:class:`FastChannel`), the names of
the signals, the timing options, and the memory check of a run's history
(:func:`check_history`). :mod:`smartbeam.loop.base` builds and steps them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ResourceLimitError

__all__ = ["COMPUTATION_DELAYS", "DEFAULT_PLANT_MODES", "DEFAULT_SAMPLE_RATE",
           "HISTORY_LIMIT_BYTES", "OBSERVER_FORMS", "FastChannel", "StepLayout",
           "check_history", "within_limits"]

#: Default rate of a sampled loop [Hz] (every ``sample_rate=`` of the loops, the studies
#: and the command line).
DEFAULT_SAMPLE_RATE = 10_000.0

#: Default mode count of a loop's validation plant (every ``plant_modes=``).
DEFAULT_PLANT_MODES = 10

#: Largest memory a simulation may allocate for its history [bytes] (2 GiB): a run that
#: would need more is refused before anything is allocated
#: (:class:`~smartbeam.exceptions.ResourceLimitError`), naming the steps, the memory and
#: the option to change.
HISTORY_LIMIT_BYTES = 2 * 1024**3

#: Steps of reference and noise generated at a time by a decimated run (``output_rate``).
BLOCK_STEPS = 65536

#: Bytes per step a run needs besides its kept history: the reference and noise samples
#: (arrays and the Python lists of the inlined step) and the output rows built from them.
_BYTES_PER_STEP = 8 * 6 + 32 * 5

#: Names of the nonlinear scalars of one sample, in the order of :attr:`StepLayout.B`
#: (``sw_s2``: the super-twisting observer's second switching value, zero otherwise).
SCALARS = ("tau", "d", "v_pa", "theta_m", "v_ps_m", "sw_s", "sw_f", "sw_s2")
#: The whole-sample ``delay_samples`` values of a loop [samples] (any fraction between
#: them is allowed too).
COMPUTATION_DELAYS = (0, 1)
#: Allowed ``observer_form`` of a loop.
OBSERVER_FORMS = ("predictor", "current")
#: Names of the signal rows :attr:`StepLayout.C`.
SIGNALS = ("theta", "v_ps", "theta_hat", "theta_dot_hat", "u_f", "v_ps_hat", "tip")
#: External inputs of the linearised loop and of :meth:`SampledLoop.interconnect`.
EXTERNAL_INPUTS = ("theta_d", "theta_d_dot", "theta_d_ddot", "d", "n_v")
#: Outputs of every loop's simulation (a loop may add its own after these).
BASE_OUTPUTS = ("theta", "theta_d", "theta_dot", "theta_dot_d", "theta_hat", "theta_dot_hat",
                "theta_m", "tip", "v_ps", "v_ps_m", "tau", "v_pa", "sigma", "disturbance")


@dataclass(frozen=True)
class FastChannel:
    """The discrete linear block of a loop that produces the PZT voltage.

    ``x_f[k+1] = A x_f[k] + B [tau, v_pa, v_ps_m, sw_f]`` and
    ``v_pa = sat(C x_f + tau_gain tau + measurement_gain v_ps_m, voltage_limit)``, with
    the switching value ``sw_f = sat((v_ps_m - output_row x_f) / boundary)`` (zero
    when ``boundary`` is infinite: no switching).

    Attributes
    ----------
    A : ndarray, shape (n_f, n_f)
    B : ndarray, shape (n_f, 4)
    C : ndarray, shape (n_f,)
    tau_gain, measurement_gain : float
    voltage_limit : float
        [V]; 0 when the PZT is off.
    output_row : ndarray, shape (n_f,)
        Predicted sensor voltage of a fast observer (zeros without one).
    boundary : float
        Fast observer's boundary layer [V] (``inf`` without one).
    poles : ndarray
        Continuous-time poles [1/s] the sample rate must resolve.
    state_labels : tuple of str
    estimates_fast_state : bool
        True if ``x_f`` is the fast observer's ``[z_hat, eps_dz_hat]``.
    held_gain : ndarray, shape (n_f, 2)
        Effect on ``x_f[k+1]`` of the previous sample's commands ``[tau, v_pa]`` (a fast
        observer subtracts the sensor's feedthrough ``D u[k-1]`` from the measurement).
    held_output : ndarray, shape (2,)
        Feedthrough of the previous commands ``[tau, v_pa]`` in the predicted sensor
        voltage.
    slow_coupling : ndarray, shape (n_f, 2)
        Effect on ``x_f[k+1]`` of the slow observer's output error ``e_s = theta_m -
        theta_hat`` and switching value ``sw_s``: with them the fast channel can follow
        the torque that acts on the hub (the slow observer's estimated acceleration
        times the inertia), not only the commanded one.
    rate_row : ndarray, shape (n_f,)
        Added to the slow observer's rate estimate where the slow law reads it: the law
        sees ``theta_dot_hat + rate_row x_f`` (a hub-load estimate in ``x_f`` fed to the
        slow law; zeros: none).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    tau_gain: float = 0.0
    measurement_gain: float = 0.0
    voltage_limit: float = 0.0
    output_row: np.ndarray | None = None
    boundary: float = math.inf
    poles: np.ndarray = field(default_factory=lambda: np.zeros(0))
    state_labels: tuple = ()
    estimates_fast_state: bool = False
    held_gain: np.ndarray | None = None
    held_output: np.ndarray | None = None
    slow_coupling: np.ndarray | None = None
    rate_row: np.ndarray | None = None

    def __post_init__(self):
        a = np.asarray(self.A, dtype=float).reshape(len(self.state_labels), -1) \
            if self.state_labels else np.asarray(self.A, dtype=float)
        n = a.shape[0]
        object.__setattr__(self, "A", a.reshape(n, n))
        object.__setattr__(self, "B", np.asarray(self.B, dtype=float).reshape(n, 4))
        object.__setattr__(self, "C", np.asarray(self.C, dtype=float).reshape(n))
        row = np.zeros(n) if self.output_row is None else self.output_row
        object.__setattr__(self, "output_row", np.asarray(row, dtype=float).reshape(n))
        object.__setattr__(self, "poles", np.asarray(self.poles, dtype=complex).ravel())
        held = np.zeros((n, 2)) if self.held_gain is None else self.held_gain
        object.__setattr__(self, "held_gain", np.asarray(held, dtype=float).reshape(n, 2))
        held = np.zeros(2) if self.held_output is None else self.held_output
        object.__setattr__(self, "held_output", np.asarray(held, dtype=float).reshape(2))
        coupling = np.zeros((n, 2)) if self.slow_coupling is None else self.slow_coupling
        object.__setattr__(self, "slow_coupling",
                           np.asarray(coupling, dtype=float).reshape(n, 2))
        rate = np.zeros(n) if self.rate_row is None else self.rate_row
        object.__setattr__(self, "rate_row", np.asarray(rate, dtype=float).reshape(n))

    @property
    def n_states(self) -> int:
        """Number of states of the block."""
        return self.A.shape[0]

    def predicted_sensor(self, x_f, previous):
        """The sensor voltage the block predicts [V]: ``output_row x_f + held_output
        [tau, v_pa]`` of the previous sample's commands (zero without a fast observer)."""
        return self.output_row @ np.asarray(x_f, dtype=float) \
            + self.held_output @ np.asarray(previous, dtype=float)

    def switching_value(self, error):
        """The fast observer's switching value ``sat(error / boundary)`` for the sensor
        error ``v_ps_m - predicted`` (zero without a fast observer: ``boundary = inf``;
        vectorised; NaN stays NaN)."""
        return np.clip(np.asarray(error, dtype=float) / self.boundary, -1.0, 1.0)

    def voltage(self, u_f, tau, v_ps_m):
        """The PZT voltage ``sat(u_f + tau_gain tau + measurement_gain v_ps_m,
        voltage_limit)`` [V] for the block's output ``u_f`` (``C x_f``, or the current
        estimate's), the torque and the measured sensor voltage (vectorised)."""
        v = np.asarray(u_f, dtype=float) + self.tau_gain * np.asarray(tau, dtype=float) \
            + self.measurement_gain * np.asarray(v_ps_m, dtype=float)
        return np.clip(v, -self.voltage_limit, self.voltage_limit)

    @classmethod
    def empty(cls):
        """No fast channel: ``v_pa = 0``."""
        return cls(A=np.zeros((0, 0)), B=np.zeros((0, 4)), C=np.zeros(0))


@dataclass(frozen=True)
class StepLayout:
    """One sample of a loop as a discrete linear system in the nonlinear scalars.

    ``X[k+1] = A X[k] + B n[k]`` and the signals ``y[k] = C X[k]``, with
    ``n`` ordered as :data:`SCALARS` and ``y`` as :data:`SIGNALS`.

    Attributes
    ----------
    A : ndarray, shape (n_states, n_states)
    B : ndarray, shape (n_states, 7)
    C : ndarray, shape (7, n_states)
    n_plant : int
        Plant states, first in ``X``; the slow observer's two states follow, then the
        fast channel's.
    n_delay : int
        0, or 2 with ``delay_samples=1``: the pending commands ``[tau, v_pa]``,
        before the held inputs.
    n_held : int
        0, or 3 when the plant has a feedthrough (the truncation correction) or the fast
        channel uses the previous commands: the last states of ``X`` then hold the
        previous sample's ``[tau, d, v_pa]``, because a sample at ``t_k`` sees the
        inputs held over ``(t_{k-1}, t_k)``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    n_plant: int
    n_held: int = 0
    n_delay: int = 0

    scalars = SCALARS
    signals = SIGNALS

    @property
    def n_states(self) -> int:
        """Length of ``X``."""
        return self.A.shape[0]

    @property
    def plant(self) -> slice:
        """Plant states in ``X``."""
        return slice(0, self.n_plant)

    @property
    def slow_observer(self) -> slice:
        """Slow observer states ``[theta_hat, theta_dot_hat]`` in ``X``."""
        return slice(self.n_plant, self.n_plant + 2)

    @property
    def fast(self) -> slice:
        """Fast-channel states in ``X``."""
        return slice(self.n_plant + 2, self.n_states - self.n_held - self.n_delay)

    @property
    def delay(self) -> slice:
        """The pending commands ``[tau, v_pa]`` in ``X`` (empty without computation delay)."""
        stop = self.n_states - self.n_held
        return slice(stop - self.n_delay, stop)

    @property
    def held(self) -> slice:
        """The previous sample's ``[tau, d, v_pa]`` in ``X`` (empty without feedthrough)."""
        return slice(self.n_states - self.n_held, self.n_states)

    @property
    def step_matrix(self):
        """``[[A, B], [C A, C B]]``: the next state and its signals from ``[X, n]``."""
        return np.vstack([np.hstack([self.A, self.B]),
                          np.hstack([self.C @ self.A, self.C @ self.B])])


def within_limits(theta, tip, angle_limit, tip_limit):
    """Whether a sample is inside the valid range: ``|theta| < angle_limit`` and
    ``|tip| < tip_limit`` (False for NaN; vectorised).

    The divergence test of every simulation (:meth:`SampledLoop.simulate
    <smartbeam.loop.SampledLoop.simulate>` and :func:`~smartbeam.loop.simulate_batch`, where a
    non-finite command fails it too); the tests run each engine's inlined copy against it.

    Parameters
    ----------
    theta : float or array_like
        Hub angle [rad].
    tip : float or array_like
        Tip deflection [m].
    angle_limit : float or array_like
        The divergence angle [rad].
    tip_limit : float or array_like
        The largest tip deflection [m] (the beam length).

    Returns
    -------
    bool or ndarray of bool

    Examples
    --------
    >>> bool(within_limits(1.0, 0.01, 100.0, 0.5)), bool(within_limits(float("nan"), 0.0, 1.0, 1.0))
    (True, False)
    """
    theta, tip = np.asarray(theta), np.asarray(tip)
    return (-angle_limit < theta) & (theta < angle_limit) & (-tip_limit < tip) \
        & (tip < tip_limit)


def check_history(n_steps, width, *, every=1, what="simulate", n_runs=1,
                  limit=HISTORY_LIMIT_BYTES,
                  hint="lower t_end or sample_rate, or keep fewer samples with output_rate=",
                  per_step=None):
    """Refuse a simulation whose history would not fit :data:`HISTORY_LIMIT_BYTES`.

    Parameters
    ----------
    n_steps : int
        Time steps of the run (``t_end * sample_rate``).
    width : int
        Values kept per kept sample (states and signals).
    every : int, optional
        Keep every ``every``-th sample (``output_rate``).
    what : str, optional
        The function, for the message.
    n_runs : int, optional
        Runs held at once (a batch).
    limit : float, optional
        The limit [bytes].
    hint : str, optional
        What to change, for the message.
    per_step : float, optional
        Bytes per step held besides the kept samples (default: the reference and noise
        of :meth:`SampledLoop.simulate`, generated whole, or block-wise if ``every > 1``).

    Returns
    -------
    float
        The bytes the run needs.

    Raises
    ------
    smartbeam.exceptions.ResourceLimitError
        Naming the steps, the memory needed and what to change.

    Examples
    --------
    >>> check_history(50_000, 30) < 100e6
    True
    >>> check_history(10**10, 30)
    Traceback (most recent call last):
    ...
    smartbeam.exceptions.ResourceLimitError: simulate: 10000000001 steps (t_end * sample_rate) would need 6.4e+03 GiB of memory, above the limit of 2 GiB (smartbeam.loop.base.HISTORY_LIMIT_BYTES); lower t_end or sample_rate, or keep fewer samples with output_rate=
    """  # noqa: E501
    n = float(n_steps) + 1  # a float: t_end * sample_rate may be beyond any integer
    kept = n_runs * (n / max(float(every), 1.0) + 1) * width * 8.0 * 2  # history, outputs
    if per_step is not None:
        needed = kept + n * float(per_step)
    else:
        needed = kept + (n * _BYTES_PER_STEP if every == 1 else BLOCK_STEPS * _BYTES_PER_STEP)
    if needed > limit:
        raise ResourceLimitError(
            f"{what}: {n:.0f} steps (t_end * sample_rate) would need {needed / 1024**3:.2g} GiB "
            f"of memory, above the limit of {limit / 1024**3:g} GiB "
            f"(smartbeam.loop.base.HISTORY_LIMIT_BYTES); {hint}", needed=needed, limit=limit)
    return needed
