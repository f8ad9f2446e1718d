"""The sampled-data loop every controller shares.

Every closed loop of smartbeam -- the paper's composite controller (sliding-mode
torque + PD on the PZT through the fast observer), the motor-only loop, an LQR gain
on the same observer, or a PPF / SRF compensator on the sensor voltage -- is a
:class:`SampledLoop`:

* **plant**: the validation arm (linear, modal damping; usually more modes than the
  design model), propagated exactly between samples (zero-order hold);
* **slow channel**: the sliding-mode law (:class:`~smartbeam.gains.SlidingModeDesign`)
  on the encoder angle and the slow observer's rate estimate;
* **fast channel** (:class:`FastChannel`): a discrete linear block that produces the
  PZT voltage, ``v_pa = sat(C x_f + tau_gain tau + measurement_gain v_ps_m)``, driven
  by ``[tau, v_pa, v_ps_m, sw_f]`` -- the fast observer with the PD law, a compensator,
  or nothing. A subclass says only what its fast channel is.

One sample is the same for all of them. Plant, observers and the fast channel are
stacked into one discrete linear system (:class:`StepLayout`)::

    X[k+1] = A X[k] + B n[k],     y[k] = C X[k],

``X = [x_plant, x_slow_observer, x_fast, x_delay, x_held]``, with the eight nonlinear
scalars ``n = [tau, d, v_pa, theta_m, v_ps_m, sw_s, sw_f, sw_s2]`` (saturated torque,
disturbance, saturated voltage, quantised encoder angle, noisy sensor voltage, the
observers' switching values; ``sw_s2`` only for the super-twisting slow observer)
and the signals ``y = [theta, v_ps, theta_hat, theta_dot_hat, u_f,
v_ps_hat, tip]`` they are computed from (``u_f = C x_f``). :meth:`SampledLoop.simulate`
evaluates only those scalars in Python; :func:`~smartbeam.loop.batch.simulate_batch`
evaluates them for many loops at once; :meth:`SampledLoop.linearized_system` replaces
them by their linear form inside every boundary layer, read from the law objects.

Timing (two loop options, :data:`COMPUTATION_DELAYS` and :data:`OBSERVER_FORMS`):

* ``delay_samples=0`` (default): the control computed from the sample at ``t_k`` is
  applied at ``t_k`` and held until ``t_{k+1}``; ``delay_samples=1``: it is applied
  at ``t_{k+1}`` (a controller that needs the whole sample to compute), held until
  ``t_{k+2}``; a fraction ``0 < f < 1``: it is applied at ``t_k + f dt``, the previous
  command acting until then (the plant's exact discretisation with the fractional
  delay, ``smartbeam.loop.assembly.delayed_zoh``). Two delay states (the pending
  ``[tau, v_pa]``) join ``X``, so the linearisation carries the delay; the observers'
  model inputs are the commands applied (for a fraction, ``f`` of the pending and
  ``1 - f`` of the new ones).
* ``observer_form='predictor'`` (default): the estimate used at ``t_k`` holds the
  measurements up to ``t_{k-1}`` (``x_hat[k]`` is the observer's prediction);
  ``'current'``: the law uses the current estimate
  ``x_bar[k] = x_hat[k] + M [e_k, s_k]`` with ``M = Phi_m^-1 Gamma_e``, where
  ``x_hat[k+1] = Phi_m x_hat[k] + Gamma_u u[k] + Gamma_e [e_k, s_k]`` is the observer's
  discrete update split into its model part ``Phi_m`` and its injection of the output
  error ``e_k`` and switching values ``s_k`` (so that
  ``x_hat[k+1] = Phi_m x_bar[k] + Gamma_u u[k]``, Franklin and Powell's current
  estimator with the same error dynamics). For a loop without a fast observer (a
  compensator, which already reads ``v_ps_m`` through its D) only the slow observer
  changes.
"""

from __future__ import annotations

import contextvars
import functools
import math
import warnings

import numpy as np

from .. import _validate
from .._pickle import PicklesSystems
from ..exceptions import InputTypeError
from ..trajectory import QuinticTrajectory
from . import interconnection, linearization, simulation
from .assembly import assemble_layout, current_correction, plant_data
from .layout import (
    BASE_OUTPUTS,
    COMPUTATION_DELAYS,
    DEFAULT_SAMPLE_RATE,
    OBSERVER_FORMS,
    SCALARS,
    FastChannel,
    StepLayout,
)
from .maneuver import check_maneuver
from .observers import SlidingModeObserver, SuperTwistingObserver

__all__ = ["SampledLoop"]

# the fast channel SampledLoop.replace hands to the loop it makes (see there)
_SHARED_CHANNEL = contextvars.ContextVar("smartbeam_shared_fast_channel", default=None)

#: Largest loop sample rate [Hz]: 10 MHz, far above any digital controller of a flexible
#: arm; above it the step matrices lose their meaning in floating point.
_MAX_SAMPLE_RATE = 1e7


#: Largest step of a super-twisting observer's velocity estimate per sample,
#: ``k2 / sample_rate`` [rad/s]: far above any hub velocity of a flexible arm.
_MAX_STO_JUMP = 10.0


def _check_rate_value(sample_rate):
    return _validate.real("sample_rate", sample_rate, low=0, low_open=True,
                          high=_MAX_SAMPLE_RATE, unit="[Hz]")


class SampledLoop(PicklesSystems):
    """Base of every sampled-data closed loop (see the module notes).

    Subclasses provide :meth:`_fast_channel`, :meth:`_init_args` and :meth:`with_slow_law`
    (and optionally :meth:`extra_outputs`); everything else is shared, one module per
    job: the step's assembly (:mod:`~smartbeam.loop.assembly`, done once in the
    constructor), the simulation (:mod:`~smartbeam.loop.simulation`), the linearisation
    (:mod:`~smartbeam.loop.linearization`) and the python-control interconnection
    (:mod:`~smartbeam.loop.interconnection`).

    Parameters
    ----------
    plant : FlexibleArm
        Validation plant.
    model : TwoTimeScaleModel
        Design model of the laws and observers.
    slow_law : SlidingModeDesign
    slow_observer : SlidingModeObserver
    sample_rate : float, optional
        Control and observer rate [Hz] (default 10 kHz).
    delay_samples : float, optional
        Samples between a measurement and the command computed from it being applied,
        from 0 to 1 (module notes): a computation delay of ``d`` seconds (the
        :class:`~smartbeam.DesignRequirements` field ``computation_delay``) is
        ``d * sample_rate`` samples.
    observer_form : {'predictor', 'current'}, optional
        Whether the laws use the observers' prediction or their current estimate
        (module notes).
    computation_delay : float, optional
        Deprecated alias of ``delay_samples`` (a number of samples, unlike the
        requirements' ``computation_delay`` in seconds); it warns.
    """

    #: Name of the loop kind (``TimeResponseData.sysname`` of its runs).
    kind = "sampled_loop"

    #: The loop's :class:`~smartbeam.loop.LoopCertificate` when
    #: :func:`~smartbeam.loop.build_loop` certified it (``None`` otherwise, and with
    #: ``certify='off'``).
    certificate = None

    def __init__(self, plant, model, slow_law, slow_observer, *, sample_rate=DEFAULT_SAMPLE_RATE,
                 delay_samples=0, observer_form="predictor", computation_delay=None):
        self.sample_rate = _check_rate_value(sample_rate)
        name = "delay_samples"
        if computation_delay is not None:
            if delay_samples != 0:
                raise ValueError("give delay_samples [samples] only (computation_delay is its "
                                 "deprecated alias), not both")
            warnings.warn("the loop keyword computation_delay [samples] is deprecated: use "
                          "delay_samples (computation_delay [s] is the DesignRequirements "
                          "field, delay_samples = computation_delay * sample_rate)",
                          DeprecationWarning, stacklevel=3)
            name, delay_samples = "computation_delay", computation_delay
        delay = _validate.real(name, delay_samples, low=0.0,
                               high=float(COMPUTATION_DELAYS[-1]), unit="[samples]")
        if observer_form not in OBSERVER_FORMS:
            raise ValueError(f"observer_form must be one of {OBSERVER_FORMS}, got "
                             f"{observer_form!r}")
        if not isinstance(slow_observer, (SlidingModeObserver, SuperTwistingObserver)):
            raise InputTypeError(f"slow_observer must be a SlidingModeObserver or a "
                                 f"SuperTwistingObserver, got {type(slow_observer).__name__}")
        if isinstance(slow_observer, SuperTwistingObserver):
            jump = slow_observer.k2 / self.sample_rate
            if jump > _MAX_STO_JUMP:
                raise ValueError(
                    f"SuperTwistingObserver.k2 = {slow_observer.k2:.4g} rad/s^2 at "
                    f"{self.sample_rate:g} Hz moves the velocity estimate by up to {jump:.3g} "
                    f"rad/s per sample, above {_MAX_STO_JUMP:g} rad/s (a chattering estimate, "
                    "not a velocity): lower k2 (super_twisting_gains(L) gives 1.1 L for an "
                    "acceleration bound L) or raise the sample rate")
        # 0 and 1 stay integers (the files and the exports name them so)
        self.delay_samples = int(delay) if delay in COMPUTATION_DELAYS else float(delay)
        self.observer_form = observer_form
        if plant.normalization != model.arm.normalization:
            raise ValueError("plant and design model must use the same mode normalisation")
        if plant.n_modes < model.n_modes:
            raise ValueError(f"the plant needs at least the design model's {model.n_modes} "
                             f"modes, got {plant.n_modes}")
        self.plant = plant
        self.model = model
        self.slow_law = slow_law
        self.slow_observer = slow_observer
        self.dt = 1.0 / self.sample_rate
        shared = _SHARED_CHANNEL.get()
        if shared is not None:  # replace() of a loop whose channel this plant leaves as it is
            _SHARED_CHANNEL.set(None)
            self.fast_channel = shared  # and whose rate was checked against it
        else:
            self.fast_channel = self._fast_channel()
            self._check_rate()
        self._plant_data = plant_data(plant)

    @functools.cached_property
    def step_layout(self) -> StepLayout:
        """The loop's sample as one discrete linear system in the nonlinear scalars
        (``smartbeam.loop.assembly.assemble_layout``; assembled at its first use)."""
        return assemble_layout(self._plant_data, self.slow_observer, self.fast_channel,
                               self.dt, self.delay_samples)

    @functools.cached_property
    def controller_layout(self) -> StepLayout:
        """:attr:`step_layout` without the plant's propagation (its plant block of ``A`` and
        ``B`` zero; every other entry the same): what an engine that propagates the plant
        itself reads (the batched kernel's modal plant), without the plant's zero-order
        hold."""
        return assemble_layout(self._plant_data, self.slow_observer, self.fast_channel,
                               self.dt, self.delay_samples, plant_step=False)

    # ----------------------------------------------------------- subclass hooks
    def _fast_channel(self) -> FastChannel:  # pragma: no cover - abstract
        raise NotImplementedError

    def _channel_plant_values(self, plant):
        """What :meth:`_fast_channel` reads of ``plant`` (a value to compare), or None if it
        reads more than that: a :meth:`replace` of only the plant by one with the same
        values keeps the loop's fast channel. By default None (always built afresh)."""
        return None

    def _init_args(self) -> dict:  # pragma: no cover - abstract
        raise NotImplementedError

    def with_slow_law(self, law):  # pragma: no cover - abstract
        """The same loop with another slow sliding-mode law (a
        :class:`~smartbeam.gains.SlidingModeDesign`)."""
        raise NotImplementedError

    def extra_outputs(self, hist, tau):
        """Labels and rows of outputs a loop adds to :data:`BASE_OUTPUTS` in its simulation.

        Parameters
        ----------
        hist : ndarray, shape (samples, n_states + 8)
            The run's history: the states ``X`` and the scalars of every kept sample.
        tau : ndarray
            The commanded torque of every kept sample [N m].

        Returns
        -------
        labels : list of str
        rows : list of ndarray
            Arrays of shape (samples,) or (k, samples), in the order of ``labels``.
        """
        return [], []

    @property
    def slow_observer_kind(self) -> str:
        """``'linear'`` (:class:`~smartbeam.loop.SlidingModeObserver`, linear injection
        plus boundary layer) or ``'super_twisting'``
        (:class:`~smartbeam.loop.SuperTwistingObserver`)."""
        return "super_twisting" if isinstance(self.slow_observer, SuperTwistingObserver) \
            else "linear"

    def _timing_args(self):
        return {"delay_samples": self.delay_samples, "observer_form": self.observer_form}

    @property
    def computation_delay(self):
        """Deprecated alias of :attr:`delay_samples` [samples] (it warns); the delay in
        seconds is ``delay_samples / sample_rate``."""
        warnings.warn("SampledLoop.computation_delay [samples] is deprecated: use "
                      "delay_samples (the delay in seconds is delay_samples / sample_rate)",
                      DeprecationWarning, stacklevel=2)
        return self.delay_samples

    def require_default_options(self, what, *, computation_delay=False):
        """Raise a ValueError naming the loop options ``what`` does not support.

        ``what`` (e.g. ``'interconnect'``) supports only the linear slow observer,
        ``delay_samples=0`` (unless ``computation_delay=True``: it supports any delay) and
        ``observer_form='predictor'``.
        """
        if self.slow_observer_kind != "linear":
            raise ValueError(f"{what} does not support the super-twisting slow observer "
                             f"(slow_observer=SuperTwistingObserver): use the single-run "
                             f"loop.simulate, or the linear SlidingModeObserver")
        if self.delay_samples != 0 and not computation_delay:
            raise ValueError(f"{what} does not support delay_samples="
                             f"{self.delay_samples}: use loop.simulate, or "
                             f"delay_samples=0")
        if self.observer_form != "predictor":
            raise ValueError(f"{what} does not support observer_form={self.observer_form!r}: "
                             f"use loop.simulate, or observer_form='predictor'")

    # ---------------------------------------------------------------- public
    def replace(self, **changes):
        """A loop of the same kind with some constructor arguments changed.

        Examples
        --------
        >>> from smartbeam import FlexibleArm, paper_loop
        >>> loop = paper_loop(plant_modes=4, sample_rate=2000.0)
        >>> heavier = loop.replace(plant=FlexibleArm(loop.plant.params.replace(
        ...     tip_mass=0.1), 4))
        >>> type(heavier).__name__, heavier.plant.params.tip_mass
        ('CompositeLoop', 0.1)
        """
        args = {**self._init_args(), **changes}
        if set(changes) == {"plant"}:
            mine = self._channel_plant_values(self.plant)
            if mine is not None and mine == self._channel_plant_values(changes["plant"]):
                # a study's runs: the same design on another plant share the fast channel
                # (and its rate check): the same numbers, built once
                token = _SHARED_CHANNEL.set(self.fast_channel)
                try:
                    return type(self)(**args)
                finally:
                    _SHARED_CHANNEL.reset(token)
        return type(self)(**args)

    @property
    def torque_limit(self) -> float:
        """Hub torque saturation [N m]: the law's and the plant's, whichever is lower."""
        return min(self.slow_law.torque_limit, self.plant.params.torque_limit)

    @property
    def voltage_limit(self) -> float:
        """PZT voltage saturation [V] (0 when the PZT is off)."""
        return self.fast_channel.voltage_limit

    @property
    def pzt_on(self) -> bool:
        """Whether the loop drives the PZT actuator."""
        return self.fast_channel.voltage_limit > 0

    def closed_loop_poles(self):
        """Continuous poles the sampled loop must realise [1/s]: the slow observer's error
        dynamics outside and inside its boundary layer and the fast channel's poles."""
        so = self.slow_observer
        return np.concatenate([so.error_poles, so.inner_error_poles, self.fast_channel.poles])

    def _check_rate(self):
        # Only the controller's own poles limit the rate: the plant is propagated by an
        # exact zero-order hold, so modes above the Nyquist frequency are in the discrete
        # loop as their aliases, and whether the loop they form is stable is the
        # certificate's question (certify_loop), not this check's.
        f_loop = float(np.max(np.abs(self.closed_loop_poles()))) / (2 * math.pi)
        needed = 10.0 * f_loop
        if self.sample_rate < needed:
            raise ValueError(
                f"sample_rate {self.sample_rate:g} Hz is too slow: it must be >= {needed:.4g} Hz "
                f"(ten times the fastest observer or fast-loop pole, {f_loop:.4g} Hz, so that "
                "the discrete laws realise the designed dynamics); raise the rate or slow down "
                "the gains"
            )

    # ------------------------------------------------------------ the layout
    def plant_system(self):
        """The validation plant's linear model with inputs ``[tau, v_pa]`` (a zero
        ``v_pa`` column for a plant without actuator), a ``control.StateSpace`` (built
        at the first call from :meth:`plant_data`, then the same object)."""
        return self._plant_data.system()

    def plant_data(self):
        """:meth:`plant_system`'s matrices and names without python-control
        (``smartbeam.loop.assembly.plant_data``, made once with the loop): what the
        engines read."""
        return self._plant_data

    def current_correction(self):
        """Coefficients of the current estimate (``observer_form='current'``; zeros for
        ``'predictor'``): ``smartbeam.loop.assembly.current_correction`` of the loop's
        observers.

        Returns
        -------
        slow : ndarray, shape (2, 3)
            ``x_bar_s - x_hat_s = slow @ [e_s, sw_s, sw_s2]``, ``e_s = theta_m - theta_hat``.
        fast : ndarray, shape (4,)
            ``C (x_bar_f - x_f) = fast @ [e_f, sw_f, e_s, sw_s]`` (the change of the fast
            channel's ``u_f``), ``e_f = v_ps_m - v_ps_hat``; zeros without a fast observer.
        """
        return current_correction(self.slow_observer, self.fast_channel, self.dt,
                                  self.observer_form)

    # ------------------------------------------------------------ simulation
    def simulate(self, trajectory: QuinticTrajectory, t_end=None, *, disturbances=None,
                 initial_state=None, divergence_angle=100.0, output_rate=None,
                 engine="auto"):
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
    output_rate : float, optional
        Rate of the returned samples [Hz] (default: every sample, ``sample_rate``):
        every ``round(sample_rate / output_rate)``-th sample is kept, so a long run
        needs less memory (see :func:`check_history`); the run itself is the same.
    engine : {'auto', 'numpy', 'compiled'}, optional
        What steps the run (:mod:`smartbeam.loop.simulation`): 'auto' (default) the
        compiled engine when numba is installed, else numpy. Every loop kind and
        option runs on both; they agree to round-off.

    Returns
    -------
    control.TimeResponseData
        Outputs (:attr:`output_labels`, index them by name:
        ``response.outputs["tip"]``) and the plant states, on the sample grid;
        ``response.engine`` names the engine that ran (:mod:`smartbeam.loop.engine`).

    Raises
    ------
    SimulationDivergedError
        If the state becomes non-finite, |theta| exceeds ``divergence_angle`` or
        the tip deflection exceeds the beam length (far outside the linear model).
    smartbeam.exceptions.ResourceLimitError
        If the run's history would exceed :data:`HISTORY_LIMIT_BYTES` (checked before
        anything is allocated: lower ``t_end`` or ``sample_rate``, or pass
        ``output_rate``).

    See Also
    --------
    smartbeam.loop.check_maneuver : whether the maneuver is within the one the design
        was sized for (this method calls it: a maneuver beyond the design issues a
        :class:`~smartbeam.exceptions.ManeuverWarning`).
    """
        if isinstance(trajectory, QuinticTrajectory):  # a maneuver beyond the design warns
            check_maneuver(self, trajectory, stacklevel=3)
        return simulation.simulate_loop(
            self, trajectory, t_end, disturbances=disturbances, initial_state=initial_state,
            divergence_angle=divergence_angle, output_rate=output_rate, engine=engine)

    @property
    def output_labels(self):
        """Names of the simulation outputs."""
        hist = np.zeros((1, self.step_layout.n_states + len(SCALARS)))
        labels, _ = self.extra_outputs(hist, np.zeros(1))
        return list(BASE_OUTPUTS) + list(labels)

    # --------------------------------------------------------- linearisation
    def linearized_system(self, *, name=None):
        """The sampled closed loop linearised inside every boundary layer.

    With no saturation active (``|sigma| < alpha``, observer errors inside their
    boundary layers, torque and voltage below their limits, no encoder
    quantisation) the loop is exactly this discrete linear system.

    Parameters
    ----------
    name : str, optional
        Default ``kind + '_lin'``.

    Returns
    -------
    control.StateSpace
        Discrete time (``dt`` = the sample time); inputs ``theta_d``,
        ``theta_d_dot``, ``theta_d_ddot``, ``d``, ``n_v`` (as :meth:`interconnect`);
        outputs ``theta``, ``tip``, ``v_ps``, ``tau``, ``v_pa``.
    """
        return linearization.linearized_system(self, name=name)

    def linearized_poles(self):
        """Continuous-time equivalents of the :meth:`linearized_system` poles [1/s].

    ``log(z) / dt``, sorted by magnitude: whether the design is stable on this
    plant, spillover of the modes the design model leaves out included.
    """
        return linearization.linearized_poles(self)

    # --------------------------------------------------- python-control form
    def interconnect(self, *, encoder_resolution=0.0, name=None):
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
        return interconnection.interconnect(self, encoder_resolution=encoder_resolution,
                                            name=name)
